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
    /// The motor's figures, for a drive (a gear or an envelope).
    pub drive: Option<DriveStats>,
    /// Whether a torque-speed envelope bounds the torque.
    pub envelope: bool,
}

/// Peak and RMS of a drive's motor over the run: torque μ / r, speed r ΔΘ/Δt and power
/// μ ΔΘ/Δt (the actuator's work of a step over Δt).
#[derive(Debug, Clone, PartialEq)]
pub struct DriveStats {
    /// The gear ratio r.
    pub gear: f64,
    /// Peak and RMS of the motor torque.
    pub torque: [f64; 2],
    /// Peak and RMS of the motor speed.
    pub speed: [f64; 2],
    /// Peak and RMS of the motor power.
    pub power: [f64; 2],
}

/// The joint coordinates outside their `range` somewhere in the run: the value furthest
/// outside and when.
fn left_range(mech: &Mechanism, traj: &Trajectory) -> Vec<(String, [f64; 2], f64, f64)> {
    mech.coordinates
        .iter()
        .filter_map(|c| {
            let [lo, hi] = c.range?;
            let outside = |v: f64| (lo - v).max(v - hi);
            let (v, t) = traj
                .q
                .iter()
                .zip(&traj.energy)
                .map(|(q, e)| (q[c.coordinate], e.t))
                .max_by(|a, b| outside(a.0).total_cmp(&outside(b.0)))?;
            // Beyond rounding: a slide resting at its bound reads −1e-17.
            let tolerance = 1e-9 * (hi - lo).abs().max(1.0);
            (outside(v) > tolerance).then(|| (c.joint.clone(), [lo, hi], v, t))
        })
        .collect()
}

/// The unit the servos' errors share, or `m or rad`.
fn error_unit(servos: &[Box<dyn Servo>]) -> &'static str {
    match servos.first().map(|s| s.error_unit()) {
        Some(u) if servos.iter().all(|s| s.error_unit() == u) => u,
        Some(_) => "m or rad",
        None => "m",
    }
}

/// max |x| and sqrt(mean x²).
fn peak_rms(values: impl Iterator<Item = f64> + Clone) -> [f64; 2] {
    let count = values.clone().count().max(1) as f64;
    [
        values.clone().fold(0.0, |m: f64, x| m.max(x.abs())),
        (values.map(|x| x * x).sum::<f64>() / count).sqrt(),
    ]
}

/// The figures of actuator `j` over the run.
fn actuator_stats(mech: &Mechanism, traj: &Trajectory, j: usize, dt: f64) -> ActuatorStats {
    let a = &mech.system.actuators[j];
    let [peak, rms] = peak_rms(traj.torques.iter().map(|mu| mu[j]));
    let rates: Vec<f64> = traj
        .q
        .windows(2)
        .zip(traj.energy.windows(2))
        .map(|(q, e)| (q[1][a.coordinate] - q[0][a.coordinate]) / (e[1].t - e[0].t))
        .collect();
    let drive = a.is_drive().then(|| DriveStats {
        gear: a.gear,
        torque: [peak / a.gear, rms / a.gear],
        speed: peak_rms(rates.iter().map(|w| a.gear * w)),
        power: peak_rms(traj.torques.iter().zip(&rates).map(|(mu, w)| mu[j] * w)),
    });
    ActuatorStats {
        name: a.name.clone(),
        peak,
        rms,
        limit: a.limit,
        saturated_time: traj.saturated.iter().filter(|s| s[j]).count() as f64 * dt,
        unit: mech.load_unit(a.coordinate),
        drive,
        envelope: a.envelope.is_some(),
    }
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
    /// max over steps and servos of the servo error ([`Servo::error`]); `None` without servos.
    pub max_servo_error: Option<f64>,
    /// The servo errors' unit (`m`, `rad`, or `m or rad` for a mix).
    pub servo_error_unit: &'static str,
    /// Final value of every joint coordinate (angle \[rad\] or slide \[m\]).
    pub final_coordinates: Vec<(JointCoordinate, f64)>,
    /// The joint coordinates that left their position limits: the joint, its range, and the
    /// value furthest outside with its time.
    pub left_range: Vec<(String, [f64; 2], f64, f64)>,
}

/// Euclidean servo error |y(q_n) − s(t_n)| of every servo at every state.
pub fn servo_errors(servos: &[Box<dyn Servo>], traj: &Trajectory) -> Vec<Vec<f64>> {
    traj.q
        .iter()
        .zip(&traj.energy)
        .map(|(q, e)| servos.iter().map(|s| s.error(q, e.t)).collect())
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
        let actuators = (0..mech.system.actuators.len())
            .map(|j| actuator_stats(mech, traj, j, dt))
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
            servo_error_unit: error_unit(servos),
            final_coordinates: mech
                .coordinates
                .iter()
                .map(|a| (a.clone(), q_last[a.coordinate]))
                .collect(),
            left_range: left_range(mech, traj),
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
            out.push(format!(
                "servo      max |y − s| = {e:.3e} {}",
                self.servo_error_unit
            ));
        }
        for a in &self.actuators {
            let (name, u) = (&a.name, a.unit);
            let mut line = format!(
                "torque     {name:<10} peak {:>12.4} {u}   RMS {:>12.4} {u}",
                a.peak, a.rms
            );
            let bounds = a
                .limit
                .map(|[lo, hi]| format!("limits [{}, {}] {u}", num(lo), num(hi)));
            let bounds = match (bounds, a.envelope) {
                (Some(b), true) => Some(format!("{b} and the envelope")),
                (None, true) => Some("the envelope".to_string()),
                (b, false) => b,
            };
            if let Some(b) = bounds {
                line.push_str(&format!("   {b}, saturated for {:.4} s", a.saturated_time));
            }
            out.push(line);
            if let Some(d) = &a.drive {
                out.extend(drive_lines(name, u, d));
            }
        }
        out.push(format!(
            "final      H = {:.9e} J, A_D = {:.9e} J, W = {:.9e} J (H_0 = {:.9e} J)",
            self.final_hamiltonian, self.dissipated, self.input_work, self.initial_hamiltonian
        ));
        for (joint, [lo, hi], v, t) in &self.left_range {
            out.push(format!(
                "range      {joint} left its range [{}, {}]: {v:.6} at t = {t:.4} s (position limits are reported, not enforced)",
                num(*lo),
                num(*hi)
            ));
        }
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

/// The motor lines of a drive: peak and RMS of its torque, speed and power.
fn drive_lines(name: &str, u: &str, d: &DriveStats) -> [String; 2] {
    let su = if u == "N m" { "rad/s" } else { "m/s" };
    [
        format!(
            "motor      {name:<10} peak {:>12.4} {u}   RMS {:>12.4} {u}   (gear {})",
            d.torque[0],
            d.torque[1],
            num(d.gear)
        ),
        format!(
            "motor      {name:<10} speed peak {:.4} {su}, RMS {:.4} {su}; power peak {:.4} W, RMS {:.4} W",
            d.speed[0], d.speed[1], d.power[0], d.power[1]
        ),
    ]
}
