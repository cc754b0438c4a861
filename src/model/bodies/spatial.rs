//! Spatial rigid body in the rotationless (director) formulation (paper Sec. 3.3, eqs. 20-24).
//!
//! Coordinates q = [φ, d1, d2, d3] ∈ ℝ¹² (eq. 21): centre of mass and three orthonormal
//! directors. A body-fixed point X is at x = φ + X_i d_i (eq. 20). The mass matrix is the
//! constant diag(M I, E1 I, E2 I, E3 I) (eq. 24), with E_i = ∫ρ X_i² dV; the principal moments
//! of inertia are J1 = E2 + E3, J2 = E1 + E3, J3 = E1 + E2. The six internal constraints
//! (eq. 22) are quadratic, so their mid-point Jacobian (eq. 23 at q_{n+1/2}) is exact.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::math::quadratic::Quadratic;
use crate::model::holonomic::QuadraticConstraint;

/// A spatial rigid body occupying coordinates `offset..offset + 12`.
#[derive(Debug, Clone)]
pub struct SpatialBody {
    /// Name used in messages and output.
    pub name: String,
    /// Index of φ_x, the first of the body's twelve coordinates.
    pub offset: usize,
    /// M \[kg\].
    pub mass: f64,
    /// Euler tensor values E1, E2, E3 [kg m²].
    pub euler: [f64; 3],
    /// How the orthonormality of the directors is written as six constraint functions.
    pub orthonormality: Orthonormality,
}

/// Two equivalent ways to state that D = [d1 d2 d3] is orthogonal with six quadratic
/// functions. They define the same constraint manifold and the same continuous motion, but the
/// mid-point Jacobian conserves a momentum only for the rotations that leave each function
/// invariant: DᵀD rotates with the body frame, DDᵀ with space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Orthonormality {
    /// d_i·d_j = δ_ij (DᵀD = I, eq. 22): invariant under every rotation in space, so the
    /// scheme conserves the spatial angular momentum components of the symmetries of the
    /// model (e.g. the vertical one under gravity) to round-off.
    #[default]
    Columns,
    /// The rows of D orthonormal (DDᵀ = Σ d_i ⊗ d_i = I): invariant under every rotation of
    /// the body frame, so for a body with E1 = E2 the momentum about d3, E1 (d2·ḋ1 − d1·ḋ2),
    /// is conserved to round-off, while spatial components are kept only to O(Δt²).
    Rows,
}

/// Position, orientation and velocities of a spatial body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialPose {
    /// Centre of mass \[m\].
    pub position: Vector3<f64>,
    /// The directors d_i are the columns of this rotation.
    pub rotation: Rotation3<f64>,
    /// Velocity of the centre of mass [m/s].
    pub velocity: Vector3<f64>,
    /// Angular velocity in world components [rad/s].
    pub omega: Vector3<f64>,
}

/// Euler tensor values from principal moments of inertia: E1 = (J2 + J3 − J1)/2, etc.
pub fn euler_from_inertia(j: [f64; 3]) -> [f64; 3] {
    [
        0.5 * (j[1] + j[2] - j[0]),
        0.5 * (j[0] + j[2] - j[1]),
        0.5 * (j[0] + j[1] - j[2]),
    ]
}

impl SpatialBody {
    /// Coordinates per spatial body: φ, d1, d2, d3 (eq. 21).
    pub const COORDINATES: usize = 12;

    /// Diagonal of the body's block of the mass matrix (eq. 24).
    pub fn masses(&self) -> [f64; 12] {
        let [e1, e2, e3] = self.euler;
        let m = self.mass;
        [m, m, m, e1, e1, e1, e2, e2, e2, e3, e3, e3]
    }

    /// `NAME.x`, …, `NAME.d3z` for the twelve coordinates.
    pub fn coordinate_names(&self) -> Vec<String> {
        let mut out = Vec::new();
        for part in ["", "d1", "d2", "d3"] {
            for axis in ["x", "y", "z"] {
                out.push(format!("{}.{part}{axis}", self.name));
            }
        }
        out
    }

    fn coord(&self, k: usize) -> Quadratic {
        Quadratic::coordinate(self.offset + k, 1.0)
    }

    fn director(&self, i: usize) -> [Quadratic; 3] {
        [0, 1, 2].map(|c| self.coord(3 + 3 * i + c))
    }

    /// The body-fixed vector u_i d_i as affine functions of q.
    pub fn vector(&self, u: [f64; 3]) -> [Quadratic; 3] {
        [0, 1, 2].map(|c| {
            (0..3).fold(Quadratic::default(), |acc, i| {
                acc.plus(&self.coord(3 + 3 * i + c).scaled(u[i]))
            })
        })
    }

    /// The body-fixed point X: x = φ + X_i d_i (eq. 20).
    pub fn point(&self, x: [f64; 3]) -> [Quadratic; 3] {
        let v = self.vector(x);
        [0, 1, 2].map(|c| self.coord(c).plus(&v[c]))
    }

    /// The six orthonormality constraints: eq. (22) on the directors, or the same conditions
    /// on the rows of D ([`Orthonormality`]).
    pub fn internal_constraints(&self) -> QuadraticConstraint {
        let columns: Vec<[Quadratic; 3]> = (0..3).map(|i| self.director(i)).collect();
        let d: Vec<[Quadratic; 3]> = match self.orthonormality {
            Orthonormality::Columns => columns,
            Orthonormality::Rows => (0..3)
                .map(|c| [0, 1, 2].map(|i| columns[i][c].clone()))
                .collect(),
        };
        let half_norm = |a: &[Quadratic]| {
            Quadratic::dot(a, a)
                .scaled(0.5)
                .plus(&Quadratic::constant(-0.5))
        };
        QuadraticConstraint {
            name: format!("{} (rigidity)", self.name),
            functions: vec![
                half_norm(&d[0]),
                half_norm(&d[1]),
                half_norm(&d[2]),
                Quadratic::dot(&d[0], &d[1]),
                Quadratic::dot(&d[0], &d[2]),
                Quadratic::dot(&d[1], &d[2]),
            ],
        }
    }

    /// Coordinates and velocities in a pose: d_i = R e_i, ḋ_i = ω × d_i.
    pub fn state(&self, pose: &SpatialPose) -> ([f64; 12], [f64; 12]) {
        let r: Matrix3<f64> = *pose.rotation.matrix();
        let (mut q, mut v) = ([0.0; 12], [0.0; 12]);
        for c in 0..3 {
            q[c] = pose.position[c];
            v[c] = pose.velocity[c];
        }
        for i in 0..3 {
            let d = r.column(i).into_owned();
            let dd = pose.omega.cross(&d);
            for c in 0..3 {
                q[3 + 3 * i + c] = d[c];
                v[3 + 3 * i + c] = dd[c];
            }
        }
        (q, v)
    }

    /// Centre of mass φ.
    pub fn centre(&self, q: &[f64]) -> Vector3<f64> {
        Vector3::new(q[self.offset], q[self.offset + 1], q[self.offset + 2])
    }

    fn slot(&self, q: &[f64], k: usize) -> Vector3<f64> {
        let o = self.offset + k;
        Vector3::new(q[o], q[o + 1], q[o + 2])
    }

    /// World position of the body-fixed point X.
    pub fn point_position(&self, q: &[f64], x: [f64; 3]) -> Vector3<f64> {
        (0..3).fold(self.centre(q), |p, i| p + self.slot(q, 3 + 3 * i) * x[i])
    }

    /// Director d_i (i = 0, 1, 2) in the configuration q.
    pub fn director_value(&self, q: &[f64], i: usize) -> Vector3<f64> {
        self.slot(q, 3 + 3 * i)
    }

    /// Linear momentum M φ̇.
    pub fn linear_momentum(&self, v: &[f64]) -> Vector3<f64> {
        self.centre(v) * self.mass
    }

    /// Angular momentum about the origin: M φ × φ̇ + Σ E_i d_i × ḋ_i.
    pub fn angular_momentum(&self, q: &[f64], v: &[f64]) -> Vector3<f64> {
        let mut l = self.centre(q).cross(&self.centre(v)) * self.mass;
        for i in 0..3 {
            l += self.slot(q, 3 + 3 * i).cross(&self.slot(v, 3 + 3 * i)) * self.euler[i];
        }
        l
    }
}
