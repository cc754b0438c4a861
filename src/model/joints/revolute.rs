//! Revolute joint in the plane: two points coincide, x_A(q) − x_B(q) = 0.
//!
//! With the points body-fixed (x = φ + X_I d_I) or fixed in the ground, the two constraints are
//! linear in q, so the Jacobian is constant and is its own discrete Jacobian.

use crate::math::quadratic::Quadratic;
use crate::model::holonomic::QuadraticConstraint;

/// Revolute joint between two points given as affine functions of q (a body point, a particle,
/// or a constant ground point).
pub fn revolute(name: &str, a: &[Quadratic], b: &[Quadratic]) -> QuadraticConstraint {
    QuadraticConstraint {
        name: format!("{name} (revolute)"),
        functions: a
            .iter()
            .zip(b)
            .map(|(x, y)| x.clone().plus(&y.clone().scaled(-1.0)))
            .collect(),
    }
}
