//! Uniform gravity: V = −Σ m g·x over every mass point (linear in q).

use super::spring::QuadraticPotential;
use crate::math::quadratic::Quadratic;

/// Gravity potential V = −Σ_i m_i g·x_i for mass points x_i (affine in q).
pub fn gravity<'a>(
    g: &[f64],
    masses: impl IntoIterator<Item = (f64, &'a [Quadratic])>,
) -> QuadraticPotential {
    let mut energy = Quadratic::default();
    for (m, x) in masses {
        for (xi, gi) in x.iter().zip(g) {
            energy = energy.plus(&xi.clone().scaled(-m * gi));
        }
    }
    QuadraticPotential {
        name: "gravity".to_string(),
        energy,
    }
}
