//! Constraints made of at most quadratic functions of the coordinates.
//!
//! The internal orthonormality constraints of a body (eq. 22) and the revolute joints are of
//! this kind. For them the mid-point Jacobian is the exact discrete Jacobian (Sec. 3.2):
//! G(q_n, q_{n+1}) = G(q_{n+1/2}).

use crate::math::linalg::Sink;
use crate::math::quadratic::{Mid, Quadratic};
use crate::model::Constraint;

/// A vector of quadratic constraint functions Φ_k(q) = 0.
#[derive(Debug, Clone)]
pub struct QuadraticConstraint {
    /// Name used in messages and output.
    pub name: String,
    /// The functions Φ_k, each at most quadratic.
    pub functions: Vec<Quadratic>,
}

impl Constraint for QuadraticConstraint {
    fn name(&self) -> &str {
        &self.name
    }

    fn rows(&self) -> usize {
        self.functions.len()
    }

    /// The step residual evaluates these rows from the stepper's packed bank, so the
    /// default [`Constraint::add_step_residual`] is not overridden here.
    fn quadratic_functions(&self) -> Option<&[Quadratic]> {
        Some(&self.functions)
    }

    fn value(&self, q: &[f64], out: &mut [f64]) {
        for (o, f) in out.iter_mut().zip(&self.functions) {
            *o = f.value(q);
        }
    }

    fn jacobian(&self, q: &[f64], sink: &mut dyn Sink) {
        for (row, f) in self.functions.iter().enumerate() {
            f.add_gradient_row(q, 1.0, row, sink);
        }
    }

    fn discrete_jacobian(&self, q0: &[f64], q1: &[f64], sink: &mut dyn Sink) {
        for (row, f) in self.functions.iter().enumerate() {
            f.add_gradient_row(&Mid(q0, q1), 1.0, row, sink);
        }
    }

    /// ∂/∂q_{n+1} [∇Φ(q_{n+1/2})ᵀ λ] = ½ Σ_k λ_k ∇²Φ_k.
    fn discrete_jacobian_transpose_derivative(
        &self,
        _q0: &[f64],
        _q1: &[f64],
        lambda: &[f64],
        sink: &mut dyn Sink,
    ) {
        for (f, &l) in self.functions.iter().zip(lambda) {
            f.add_hessian(0.5 * l, sink);
        }
    }
}
