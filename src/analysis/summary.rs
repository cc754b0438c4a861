//! Summary figures of a run: what the command prints and what `compare` tabulates.

use crate::math::num;
use crate::model::mechanism::{CoordinateKind, JointCoordinate, Mechanism};
use crate::model::servo::Servo;
use crate::scheme::simulate::Trajectory;

/// Peak and RMS of one actuator's torque over the run.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorStats {
    /// The actuator's name.
    pub name: String,
    /// max |μ| [N m].
    pub peak: f64,
    /// sqrt(mean μ²) over the steps [N m].
    pub rms: f64,
    /// The limits [lo, hi], if any.
    pub limit: Option<[f64; 2]>,
    /// Time spent at a limit \[s\].
    pub saturated_time: f64,
    /// The unit of its load: `N m` on an angle, `N` on a slide or a particle coordinate.
    pub unit: &'static str,
    /// The drive's gear ratio r (1 without a drive).
    pub gear: f64,
    /// max |r ΔΘ/Δt| over the steps, the motor's peak rate.
    pub motor_speed: f64,
}

/// The summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Number of steps.
    pub steps: usize,
    /// t_0 \[s\].
    pub start_time: f64,
    /// Time of the last state \[s\].
    pub end_time: f64,
    /// Δt \[s\].
    pub dt: f64,
    /// Mean Newton iterations per step.
    pub iterations_mean: f64,
    /// Most Newton iterations of a step.
    pub iterations_max: usize,
    /// max |R_n| \[J\].
    pub max_residual: f64,
    /// E = max(T + |V|) \[J\].
    pub energy_scale: f64,
    /// max |H| over the run \[J\].
    pub max_abs_hamiltonian: f64,
    /// max |Φ| over the states.
    pub max_constraint: f64,
    /// H_0 \[J\].
    pub initial_hamiltonian: f64,
    /// H at the end \[J\].
    pub final_hamiltonian: f64,
    /// Accumulated dissipated energy A_D \[J\].
    pub dissipated: f64,
    /// Accumulated input work W \[J\].
    pub input_work: f64,
    /// Peak, RMS and saturation of each actuator.
    pub actuators: Vec<ActuatorStats>,
    /// max over steps and servos of |y(q_n) − s(t_n)|; `None` without servos.
    pub max_servo_error: Option<f64>,
    /// Final value of every joint coordinate (angle \[rad\] or slide \[m\]).
    pub final_coordinates: Vec<(JointCoordinate, f64)>,
}

/// Euclidean servo error |y(q_n) − s(t_n)| of every servo at every state.
pub fn servo_errors(servos: &[Box<dyn Servo>], traj: &Trajectory) -> Vec<Vec<f64>> {
    traj.q
        .iter()
        .zip(&traj.energy)
        .map(|(q, e)| {
            servos
                .iter()
                .map(|s| {
                    let y = s.output(q);
                    let target = s.target(e.t).value;
                    y.iter()
                        .zip(&target)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect()
        })
        .collect()
}

impl Summary {
    /// The summary of `traj`; servo errors are measured for `servos` (the mechanism's own, or
    /// those of a replayed scenario).
    pub fn of(mech: &Mechanism, servos: &[Box<dyn Servo>], traj: &Trajectory, dt: f64) -> Self {
        let steps = traj.len() - 1;
        let iters = &traj.iterations[1..];
        let first = &traj.energy[0];
        let last = traj.energy.last().expect("a run has a first state");
        let actuators = mech
            .system
            .actuators
            .iter()
            .enumerate()
            .map(|(j, a)| {
                let values = traj.torques.iter().map(|mu| mu[j]);
                let peak = values.clone().fold(0.0, |m: f64, x| m.max(x.abs()));
                let ms = values.map(|x| x * x).sum::<f64>() / traj.torques.len().max(1) as f64;
                let saturated_steps = traj.saturated.iter().filter(|s| s[j]).count();
                ActuatorStats {
                    name: a.name.clone(),
                    peak,
                    rms: ms.sqrt(),
                    limit: a.limit,
                    saturated_time: saturated_steps as f64 * dt,
                    unit: mech.load_unit(a.coordinate),
                    gear: a.gear,
                    motor_speed: traj
                        .q
                        .windows(2)
                        .zip(traj.energy.windows(2))
                        .map(|(q, e)| {
                            (a.gear * (q[1][a.coordinate] - q[0][a.coordinate]) / (e[1].t - e[0].t))
                                .abs()
                        })
                        .fold(0.0, f64::max),
                }
            })
            .collect();
        let max_servo_error = (!servos.is_empty()).then(|| {
            servo_errors(servos, traj)
                .iter()
                .flatten()
                .fold(0.0, |m: f64, x| m.max(*x))
        });
        let q_last = traj.q.last().expect("a run has a first state");
        Self {
            steps,
            start_time: first.t,
            end_time: last.t,
            dt,
            iterations_mean: iters.iter().sum::<usize>() as f64 / steps.max(1) as f64,
            iterations_max: iters.iter().copied().max().unwrap_or(0),
            max_residual: traj.max_abs_residual(),
            energy_scale: traj.energy_scale(),
            max_abs_hamiltonian: traj
                .energy
                .iter()
                .map(|e| e.hamiltonian().abs())
                .fold(0.0, f64::max),
            max_constraint: traj.max_constraint_violation(),
            initial_hamiltonian: first.hamiltonian(),
            final_hamiltonian: last.hamiltonian(),
            dissipated: last.dissipated,
            input_work: last.input_work,
            actuators,
            max_servo_error,
            final_coordinates: mech
                .coordinates
                .iter()
                .map(|a| (a.clone(), q_last[a.coordinate]))
                .collect(),
        }
    }

    /// The lines printed after a run.
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![
            format!(
                "steps      {} × Δt = {} s, t = {} … {:.6} s",
                self.steps, self.dt, self.start_time, self.end_time
            ),
            format!(
                "newton     {:.2} iterations per step on average, {} at most",
                self.iterations_mean, self.iterations_max
            ),
            format!(
                "energy     max |R_n| = {:.3e} J ({:.3e} of E = max(T + |V|) = {:.6e} J)",
                self.max_residual,
                self.max_residual / self.energy_scale.max(f64::MIN_POSITIVE),
                self.energy_scale
            ),
            format!("constraint max |Φ| = {:.3e}", self.max_constraint),
        ];
        if let Some(e) = self.max_servo_error {
            out.push(format!("servo      max |y − s| = {e:.3e} m"));
        }
        for a in &self.actuators {
            let (name, u) = (&a.name, a.unit);
            let mut line = format!(
                "torque     {name:<10} peak {:>12.4} {u}   RMS {:>12.4} {u}",
                a.peak, a.rms
            );
            if let Some([lo, hi]) = a.limit {
                line.push_str(&format!(
                    "   limits [{}, {}] {u}, saturated for {:.4} s",
                    num(lo),
                    num(hi),
                    a.saturated_time
                ));
            }
            out.push(line);
            if a.gear != 1.0 {
                let su = if u == "N m" { "rad/s" } else { "m/s" };
                out.push(format!(
                    "motor      {name:<10} peak {:>12.4} {u}   RMS {:>12.4} {u}   speed up to {:.4} {su} (gear {})",
                    a.peak / a.gear,
                    a.rms / a.gear,
                    a.motor_speed,
                    num(a.gear)
                ));
            }
        }
        out.push(format!(
            "final      H = {:.9e} J, A_D = {:.9e} J, W = {:.9e} J (H_0 = {:.9e} J)",
            self.final_hamiltonian, self.dissipated, self.input_work, self.initial_hamiltonian
        ));
        if !self.final_coordinates.is_empty() {
            let values: Vec<String> = self
                .final_coordinates
                .iter()
                .map(|(c, v)| match c.kind {
                    CoordinateKind::Angle => {
                        format!("{} = {v:.6} rad ({:.3}°)", c.joint, v.to_degrees())
                    }
                    CoordinateKind::Slide => format!("{} = {v:.6} m", c.joint),
                })
                .collect();
            let kinds = |k: CoordinateKind| self.final_coordinates.iter().all(|(c, _)| c.kind == k);
            let label = if kinds(CoordinateKind::Angle) {
                "angles"
            } else if kinds(CoordinateKind::Slide) {
                "slides"
            } else {
                "joints"
            };
            out.push(format!("{label:<10} {}", values.join(", ")));
        }
        out
    }
}
