//! Viscous dampers: the oscillator's dashpot and viscous joint friction (eqs. 12-13, 26-27).
//!
//! The damper acts on one or more relative coordinates u_j = Σ c_jk q_k (a coordinate, the
//! difference of two points' positions, or an augmented joint angle Θ). Its step force is
//! −d u̇_{n+1/2} with the mid-point rate u̇_{n+1/2} = (u_{n+1} − u_n)/Δt, so the energy
//! dissipated over the step is ΔD = d Σ_j (Δu_j)²/Δt ≥ 0 exactly.

use crate::math::linalg::Sink;
use crate::model::Dissipative;

/// Linear viscous damper with coefficient `d` on the components u_j = Σ c_jk q_k.
#[derive(Debug, Clone)]
pub struct ViscousDamper {
    /// Name used in messages and output.
    pub name: String,
    /// The relative coordinates u_j = Σ c_jk q_k as (k, c_jk) lists.
    pub components: Vec<Vec<(usize, f64)>>,
    /// Damping coefficient d (N s/m, or N m s/rad on a joint angle).
    pub d: f64,
}

fn increment(terms: &[(usize, f64)], q0: &[f64], q1: &[f64]) -> f64 {
    terms.iter().map(|&(k, c)| c * (q1[k] - q0[k])).sum()
}

impl Dissipative for ViscousDamper {
    fn name(&self) -> &str {
        &self.name
    }

    fn coordinates(&self) -> Option<Vec<usize>> {
        Some(self.components.iter().flatten().map(|t| t.0).collect())
    }

    fn add_force(&self, q0: &[f64], q1: &[f64], dt: f64, out: &mut [f64]) {
        for terms in &self.components {
            let f = -self.d * increment(terms, q0, q1) / dt;
            for &(k, c) in terms {
                out[k] += c * f;
            }
        }
    }

    fn add_force_derivative(&self, _q0: &[f64], _q1: &[f64], dt: f64, sink: &mut dyn Sink) {
        for terms in &self.components {
            for &(k, ck) in terms {
                for &(l, cl) in terms {
                    sink.add(k, l, -self.d * ck * cl / dt);
                }
            }
        }
    }

    fn dissipation(&self, q0: &[f64], q1: &[f64], dt: f64) -> f64 {
        self.components
            .iter()
            .map(|terms| increment(terms, q0, q1).powi(2))
            .sum::<f64>()
            * self.d
            / dt
    }
}
