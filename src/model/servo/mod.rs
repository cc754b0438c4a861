//! Servo (control) constraints and the actuators that realise them (paper Sec. 4.1,
//! eqs. 28-30, 42-44).
//!
//! A servo constraint prescribes an output of the mechanism, Φ_C(q, t) = y(q) − s(t) = 0,
//! enforced at t_{n+1} in each step (eq. 30). It has no reaction force of its own: it is
//! realised by the actuators, generalised forces B^T μ on chosen coordinates (the augmented
//! joint angles, eq. 44), whose magnitudes μ are extra unknowns of the step. There must be as
//! many actuators as servo equations.

use crate::math::linalg::Sink;
pub mod actuator;
pub mod path;

pub use actuator::{Actuator, Envelope};

use crate::math::quadratic::Quadratic;
use path::{Path, PathSample};

/// A rheonomic constraint Φ_C(q, t) = y(q) − s(t).
pub trait Servo: Send + Sync {
    /// Name used in messages and output.
    fn name(&self) -> &str;
    /// Number of servo equations.
    fn rows(&self) -> usize;
    /// The controlled output y(q).
    fn output(&self, q: &[f64]) -> Vec<f64>;
    /// The prescribed s(t) with its derivatives.
    fn target(&self, t: f64) -> PathSample;
    /// ∂Φ_C/∂q = ∂y/∂q, rows `0..rows`.
    fn jacobian(&self, q: &[f64], sink: &mut dyn Sink);
    /// Weight w of this servo's equations in the torque-limited step, which minimises
    /// Σ w² |Φ_C|² when the actuators cannot meet the path (1 by default).
    fn weight(&self) -> f64 {
        1.0
    }
    /// The names of the target's components in tables (`target_x`, `target_y`, …).
    fn target_columns(&self) -> Vec<String> {
        point_columns(self.rows())
    }
    /// Φ_C(q, t).
    fn value(&self, q: &[f64], t: f64, out: &mut [f64]) {
        let s = self.target(t).value;
        for (i, y) in self.output(q).into_iter().enumerate() {
            out[i] = y - s[i];
        }
    }
}

/// The target columns of a point's components: `target_x`, `target_y`, `target_z`.
pub fn point_columns(rows: usize) -> Vec<String> {
    ["target_x", "target_y", "target_z"]
        .iter()
        .take(rows)
        .map(|s| s.to_string())
        .collect()
}

/// A body point, a particle or a joint coordinate following a path: y(q) = x_P(q), affine in
/// q (eq. 42).
#[derive(Debug, Clone)]
pub struct PointServo {
    /// Name used in messages and output.
    pub name: String,
    /// The controlled point x_P(q), affine in q.
    pub point: Vec<Quadratic>,
    /// The prescribed s(t).
    pub path: Path,
    /// Weight of its equations in the torque-limited step.
    pub weight: f64,
    /// A single coordinate (a joint's angle or slide) rather than a point: its target is
    /// one column, `target`.
    pub scalar: bool,
}

impl Servo for PointServo {
    fn name(&self) -> &str {
        &self.name
    }

    fn rows(&self) -> usize {
        self.point.len()
    }

    fn output(&self, q: &[f64]) -> Vec<f64> {
        self.point.iter().map(|x| x.value(q)).collect()
    }

    fn target(&self, t: f64) -> PathSample {
        self.path.sample(t)
    }

    fn weight(&self) -> f64 {
        self.weight
    }

    fn target_columns(&self) -> Vec<String> {
        if self.scalar {
            vec!["target".into()]
        } else {
            point_columns(self.rows())
        }
    }

    fn jacobian(&self, q: &[f64], sink: &mut dyn Sink) {
        for (row, x) in self.point.iter().enumerate() {
            x.add_gradient_row(q, 1.0, row, sink);
        }
    }
}
