//! Prescribed generalised forces, e.g. a joint torque on an augmented angle.
//!
//! The force enters the momentum balance of the step like the load Q of eq. (19), evaluated at
//! the mid-point time; its work over the step is ΔW = F·(q_{n+1} − q_n).

use crate::model::Input;

/// A prescribed time function.
#[derive(Debug, Clone, PartialEq)]
pub enum TimeFunction {
    /// The same value at all times.
    Constant(f64),
    /// One value per time step n, applied over [t_n, t_{n+1}] (piecewise constant).
    PerStep {
        /// t_0 of the grid \[s\].
        t0: f64,
        /// Δt of the grid \[s\].
        dt: f64,
        /// The value of step n at index n; the last one holds after the end.
        values: Vec<f64>,
    },
}

impl TimeFunction {
    /// The value at time t.
    pub fn value(&self, t: f64) -> f64 {
        match self {
            TimeFunction::Constant(v) => *v,
            TimeFunction::PerStep { t0, dt, values } => {
                let k = ((t - t0) / dt).floor().max(0.0) as usize;
                values.get(k).or(values.last()).copied().unwrap_or(0.0)
            }
        }
    }
}

/// A prescribed force or torque `law(t)` acting on coordinate `coordinate`.
#[derive(Debug, Clone)]
pub struct PrescribedForce {
    /// Name used in messages and output.
    pub name: String,
    /// Index of the coordinate the force acts on.
    pub coordinate: usize,
    /// Its value over time.
    pub law: TimeFunction,
}

impl Input for PrescribedForce {
    fn name(&self) -> &str {
        &self.name
    }

    fn coordinates(&self) -> Option<Vec<usize>> {
        Some(vec![self.coordinate])
    }

    fn add_force(&self, t_mid: f64, _q0: &[f64], _q1: &[f64], out: &mut [f64]) {
        out[self.coordinate] += self.law.value(t_mid);
    }
}
