//! Point mass with 1, 2 or 3 Cartesian coordinates; mass matrix m I.

use crate::quadratic::Quadratic;

/// A particle occupying coordinates `offset..offset + dim`.
#[derive(Debug, Clone)]
pub struct Particle {
    pub name: String,
    pub offset: usize,
    pub dim: usize,
    pub mass: f64,
}

impl Particle {
    pub fn masses(&self) -> Vec<f64> {
        vec![self.mass; self.dim]
    }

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
