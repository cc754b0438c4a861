//! Augmented joint angle (coordinate augmentation, paper Secs. 3.4 and 4.3, eqs. 33-41).
//!
//! The joint angle Θ is an extra coordinate, tied to the directors by one constraint of product
//! form Φ = a(q) sin Θ − b(q) cos Θ, with a = u_A·u_B and b = u_A × u_B for a reference vector
//! u_A on the first body (or fixed in the ground) and u_B on the second body. Since
//! a = |u_A||u_B| cos α and b = |u_A||u_B| sin α with α the angle from u_A to u_B,
//! Φ = |u_A||u_B| sin(Θ − α): Θ is the angle from u_A to u_B, counter-clockwise, up to π; the
//! initial value picks the branch.
//!
//! The discrete Jacobian follows from the exact product rule with averages (NOTES.md on
//! eq. 41): Φ₁ − Φ₀ = ā Δs + s̄ Δa − b̄ Δc − c̄ Δb with s = sin Θ, c = cos Θ,
//! Δa = ∇a(q_{n+1/2})·Δq (a is at most quadratic), Δs = cos Θ_m sinc(h) ΔΘ and
//! Δc = −sin Θ_m sinc(h) ΔΘ, where Θ_m is the mid-point angle and h = ΔΘ/2. Writing the
//! difference quotients through sinc(h) = sin h / h avoids dividing tiny differences.

use crate::math::linalg::Sink;
use crate::math::quadratic::{Mid, Quadratic};
use crate::model::Constraint;

/// sin h / h, with its limit 1 at h = 0.
pub fn sinc(h: f64) -> f64 {
    sinc_of(h, h.sin())
}

/// [`sinc`] from h and its sine, where the sine is at hand.
fn sinc_of(h: f64, sin_h: f64) -> f64 {
    if h.abs() < 1e-6 {
        1.0 - h * h / 6.0
    } else {
        sin_h / h
    }
}

/// d/dh (sin h / h), by its series where the closed form cancels.
pub fn sinc_derivative(h: f64) -> f64 {
    if h.abs() < 0.1 {
        let h2 = h * h;
        h * (-1.0 / 3.0 + h2 * (1.0 / 30.0 + h2 * (-1.0 / 840.0 + h2 / 45360.0)))
    } else {
        (h * h.cos() - h.sin()) / (h * h)
    }
}

/// The parts of Φ = a(q) sin Θ − b(q) cos Θ, for [`Constraint::product_form`].
#[derive(Debug, Clone, Copy)]
pub struct ProductForm<'a> {
    /// Index of Θ in q.
    pub theta: usize,
    /// a(q).
    pub a: &'a Quadratic,
    /// b(q).
    pub b: &'a Quadratic,
}

/// The step residual of Φ = a sin Θ − b cos Θ (eq. 41 with averages, see the module notes):
/// λ times the discrete Jacobian's row added into `forces`, Φ(q_{n+1}) returned. `a` and `b`
/// are called with a weight w and `forces`, add w ∇a(q_{n+1/2}) (resp. ∇b) and return the
/// function at q_n and q_{n+1}, so that the terms may come from a [`Quadratic`] or from the
/// packed bank.
pub fn product_step_residual(
    theta: usize,
    q0: &[f64],
    q1: &[f64],
    lambda: f64,
    forces: &mut [f64],
    a: impl FnOnce(f64, &mut [f64]) -> (f64, f64),
    b: impl FnOnce(f64, &mut [f64]) -> (f64, f64),
) -> f64 {
    let (t0, t1) = (q0[theta], q1[theta]);
    let h = 0.5 * (t1 - t0);
    let ((s0, c0), (sh, ch)) = (t0.sin_cos(), h.sin_cos());
    // Θ_m = Θ_n + h and Θ_{n+1} = Θ_m + h by the angle sums: two sines and cosines, not four
    // (the residual is evaluated at every iteration).
    let (sm, cm) = (s0 * ch + c0 * sh, c0 * ch - s0 * sh);
    let (s1, c1) = (sm * ch + cm * sh, cm * ch - sm * sh);
    let (s_bar, c_bar) = (0.5 * (s0 + s1), 0.5 * (c0 + c1));
    let (a0, a1) = a(lambda * s_bar, forces);
    let (b0, b1) = b(-lambda * c_bar, forces);
    let (a_bar, b_bar) = (0.5 * (a0 + a1), 0.5 * (b0 + b1));
    let sc = sinc_of(h, sh);
    forces[theta] += lambda * (a_bar * cm + b_bar * sm) * sc;
    a1 * s1 - b1 * c1
}

/// The constraint Φ = a(q) sin Θ − b(q) cos Θ on the augmented coordinate `theta`.
#[derive(Debug, Clone)]
pub struct AugmentedAngle {
    /// Name used in messages and output.
    pub name: String,
    /// Index of Θ in q.
    pub theta: usize,
    /// a = u_A·u_B.
    pub a: Quadratic,
    /// b = u_A × u_B.
    pub b: Quadratic,
}

impl AugmentedAngle {
    /// Θ measured from the vector `ua` to the vector `ub` (affine functions of q).
    pub fn between(name: &str, theta: usize, ua: &[Quadratic], ub: &[Quadratic]) -> Self {
        Self {
            name: format!("{name} (angle)"),
            theta,
            a: Quadratic::dot(ua, ub),
            b: Quadratic::cross2(ua, ub),
        }
    }

    /// The angle α from u_A to u_B in the configuration q, in (−π, π].
    pub fn geometric_angle(&self, q: &[f64]) -> f64 {
        self.b.value(q).atan2(self.a.value(q))
    }
}

impl Constraint for AugmentedAngle {
    fn name(&self) -> &str {
        &self.name
    }

    fn rows(&self) -> usize {
        1
    }

    fn value(&self, q: &[f64], out: &mut [f64]) {
        let t = q[self.theta];
        out[0] = self.a.value(q) * t.sin() - self.b.value(q) * t.cos();
    }

    fn jacobian(&self, q: &[f64], sink: &mut dyn Sink) {
        let (s, c) = q[self.theta].sin_cos();
        self.a.add_gradient_row(q, s, 0, sink);
        self.b.add_gradient_row(q, -c, 0, sink);
        sink.add(0, self.theta, self.a.value(q) * c + self.b.value(q) * s);
    }

    fn discrete_jacobian(&self, q0: &[f64], q1: &[f64], sink: &mut dyn Sink) {
        let qm = Mid(q0, q1);
        let (t0, t1) = (q0[self.theta], q1[self.theta]);
        let (s_bar, c_bar) = (0.5 * (t0.sin() + t1.sin()), 0.5 * (t0.cos() + t1.cos()));
        let a_bar = 0.5 * (self.a.value(q0) + self.a.value(q1));
        let b_bar = 0.5 * (self.b.value(q0) + self.b.value(q1));
        let (sm, cm) = (0.5 * (t0 + t1)).sin_cos();
        let sc = sinc(0.5 * (t1 - t0));
        self.a.add_gradient_row(&qm, s_bar, 0, sink);
        self.b.add_gradient_row(&qm, -c_bar, 0, sink);
        // a and b do not depend on Θ: the Θ column carries only ā Δs/ΔΘ − b̄ Δc/ΔΘ.
        sink.add(0, self.theta, (a_bar * cm + b_bar * sm) * sc);
    }

    /// The discrete Jacobian's row times λ and Φ(q_{n+1}) from one evaluation of a, b and
    /// the sines (the residual evaluates this for every joint in every Newton iteration).
    fn add_step_residual(
        &self,
        q0: &[f64],
        q1: &[f64],
        lambda: &[f64],
        forces: &mut [f64],
        values: &mut [f64],
    ) {
        values[0] = product_step_residual(
            self.theta,
            q0,
            q1,
            lambda[0],
            forces,
            |w, out| self.a.values_and_add_mid_gradient(q0, q1, w, out),
            |w, out| self.b.values_and_add_mid_gradient(q0, q1, w, out),
        );
    }

    fn product_form(&self) -> Option<ProductForm<'_>> {
        Some(ProductForm {
            theta: self.theta,
            a: &self.a,
            b: &self.b,
        })
    }

    fn discrete_jacobian_transpose_derivative(
        &self,
        q0: &[f64],
        q1: &[f64],
        lambda: &[f64],
        sink: &mut dyn Sink,
    ) {
        let l = lambda[0];
        let qm = Mid(q0, q1);
        let th = self.theta;
        let (t0, t1) = (q0[th], q1[th]);
        let (s1, c1) = t1.sin_cos();
        let (s_bar, c_bar) = (0.5 * (t0.sin() + s1), 0.5 * (t0.cos() + c1));
        let a_bar = 0.5 * (self.a.value(q0) + self.a.value(q1));
        let b_bar = 0.5 * (self.b.value(q0) + self.b.value(q1));
        let (sm, cm) = (0.5 * (t0 + t1)).sin_cos();
        let h = 0.5 * (t1 - t0);
        let (sc, dsc) = (sinc(h), sinc_derivative(h));

        // q-rows: λ (s̄ ∇a(q_m) − c̄ ∇b(q_m))
        self.a.add_hessian(0.5 * l * s_bar, sink);
        self.b.add_hessian(-0.5 * l * c_bar, sink);
        self.a.add_gradient_col(&qm, 0.5 * l * c1, th, sink);
        self.b.add_gradient_col(&qm, 0.5 * l * s1, th, sink);

        // Θ-row: λ (ā cos Θ_m + b̄ sin Θ_m) sinc(h)
        self.a.add_gradient_row(q1, 0.5 * l * cm * sc, th, sink);
        self.b.add_gradient_row(q1, 0.5 * l * sm * sc, th, sink);
        let d_theta = 0.5 * (b_bar * cm - a_bar * sm) * sc + 0.5 * (a_bar * cm + b_bar * sm) * dsc;
        sink.add(th, th, l * d_theta);
    }
}
