//! Joint friction laws on a relative coordinate, usually an augmented joint angle Θ.
//!
//! Every law is a torque τ(ω) of the step rate ω = (Θ_{n+1} − Θ_n)/Δt (paper eqs. 26-27 for
//! the viscous law), odd in ω with τ(ω)·ω ≥ 0. The step force is −τ(ω), so the energy
//! dissipated over the step is ΔD = τ(ω)·ΔΘ = τ(ω) ω Δt ≥ 0 by construction, exactly, for
//! every law and every step size.
//!
//! The sign function of dry friction is regularised as s_ε(ω) = ω/√(ω² + ε²), with the
//! smoothing rate ε [rad/s]: |s_ε| < 1, s_ε(ω) → sign ω as ε → 0, and near ω = 0 the law is
//! viscous with coefficient τ_C/ε.

use crate::math::linalg::Sink;
use crate::model::Dissipative;

/// One friction law τ(ω).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionLaw {
    /// τ = d ω.
    Viscous {
        /// Viscous coefficient d [N m s/rad].
        d: f64,
    },
    /// τ = τ_C s_ε(ω).
    Coulomb {
        /// Coulomb level τ_C [N m].
        coulomb: f64,
        /// Smoothing rate ε of the regularised sign [rad/s].
        smoothing: f64,
    },
    /// τ = [τ_C + (τ_S − τ_C) exp(−(ω/ω_S)²)] s_ε(ω) + d ω: dry friction with a static peak
    /// τ_S falling to the Coulomb level τ_C over the Stribeck rate ω_S, plus viscous friction.
    Stribeck {
        /// Coulomb level τ_C [N m].
        coulomb: f64,
        /// Static peak τ_S ≥ τ_C [N m].
        static_peak: f64,
        /// Stribeck rate ω_S [rad/s].
        stribeck_rate: f64,
        /// Viscous coefficient d [N m s/rad].
        d: f64,
        /// Smoothing rate ε of the regularised sign [rad/s].
        smoothing: f64,
    },
}

/// s_ε(ω) = ω/√(ω² + ε²) and its derivative ε²/(ω² + ε²)^{3/2}.
fn smooth_sign(omega: f64, eps: f64) -> (f64, f64) {
    let r = (omega * omega + eps * eps).sqrt();
    (omega / r, eps * eps / (r * r * r))
}

impl FrictionLaw {
    /// τ(ω) and dτ/dω.
    pub fn torque(&self, omega: f64) -> (f64, f64) {
        match *self {
            FrictionLaw::Viscous { d } => (d * omega, d),
            FrictionLaw::Coulomb { coulomb, smoothing } => {
                let (s, ds) = smooth_sign(omega, smoothing);
                (coulomb * s, coulomb * ds)
            }
            FrictionLaw::Stribeck {
                coulomb,
                static_peak,
                stribeck_rate,
                d,
                smoothing,
            } => {
                let (s, ds) = smooth_sign(omega, smoothing);
                let x = omega / stribeck_rate;
                let g = (-x * x).exp();
                let level = coulomb + (static_peak - coulomb) * g;
                let dlevel = (static_peak - coulomb) * g * (-2.0 * x / stribeck_rate);
                (level * s + d * omega, dlevel * s + level * ds + d)
            }
        }
    }
}

/// Friction on u = Σ c_k q_k (a joint angle: one term) with the sum of several laws.
#[derive(Debug, Clone)]
pub struct JointFriction {
    /// Name used in messages and output.
    pub name: String,
    /// u = Σ c_k q_k as (k, c_k); one term (Θ, 1) for a joint angle.
    pub terms: Vec<(usize, f64)>,
    /// The laws whose torques are summed.
    pub laws: Vec<FrictionLaw>,
}

impl JointFriction {
    fn rate(&self, q0: &[f64], q1: &[f64], dt: f64) -> f64 {
        self.terms
            .iter()
            .map(|&(k, c)| c * (q1[k] - q0[k]))
            .sum::<f64>()
            / dt
    }

    /// Σ τ(ω) and Σ dτ/dω over the laws.
    pub fn torque(&self, omega: f64) -> (f64, f64) {
        self.laws.iter().fold((0.0, 0.0), |(t, dt), law| {
            let (a, b) = law.torque(omega);
            (t + a, dt + b)
        })
    }
}

impl Dissipative for JointFriction {
    fn name(&self) -> &str {
        &self.name
    }

    fn coordinates(&self) -> Option<Vec<usize>> {
        Some(self.terms.iter().map(|t| t.0).collect())
    }

    fn add_force(&self, q0: &[f64], q1: &[f64], dt: f64, out: &mut [f64]) {
        let (tau, _) = self.torque(self.rate(q0, q1, dt));
        for &(k, c) in &self.terms {
            out[k] -= c * tau;
        }
    }

    fn add_force_derivative(&self, q0: &[f64], q1: &[f64], dt: f64, sink: &mut dyn Sink) {
        let (_, dtau) = self.torque(self.rate(q0, q1, dt));
        for &(k, ck) in &self.terms {
            for &(l, cl) in &self.terms {
                sink.add(k, l, -ck * cl * dtau / dt);
            }
        }
    }

    /// ΔD = τ(ω) ω Δt.
    fn dissipation(&self, q0: &[f64], q1: &[f64], dt: f64) -> f64 {
        let omega = self.rate(q0, q1, dt);
        self.torque(omega).0 * omega * dt
    }
}
