//! Point mass with 1, 2 or 3 Cartesian coordinates; mass matrix m I.

use crate::math::quadratic::Quadratic;

/// A particle occupying coordinates `offset..offset + dim`.
#[derive(Debug, Clone)]
pub struct Particle {
    /// Name used in messages and output.
    pub name: String,
    /// Index of its first coordinate.
    pub offset: usize,
    /// Number of coordinates (1, 2 or 3).
    pub dim: usize,
    /// m \[kg\].
    pub mass: f64,
}

impl Particle {
    /// Diagonal of its block of the mass matrix, m I.
    pub fn masses(&self) -> Vec<f64> {
        vec![self.mass; self.dim]
    }

    /// `NAME.x` (`.y`, `.z`).
    pub fn coordinate_names(&self) -> Vec<String> {
        ["x", "y", "z"][..self.dim]
            .iter()
            .map(|c| format!("{}.{c}", self.name))
            .collect()
    }

    /// The particle's position as affine functions of q.
    pub fn point(&self) -> Vec<Quadratic> {
        (0..self.dim)
            .map(|i| Quadratic::coordinate(self.offset + i, 1.0))
            .collect()
    }
}
