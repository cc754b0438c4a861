//! Tracking a reference run on a plant that may differ from the model: the plant (the
//! scenario, with its own changes) is driven without its servo constraints by the reference
//! run's torques plus a PD law per actuator on the error of its coordinate against the
//! reference's ([`TrackingDrive`]), clipped to the actuator's limits. What it measures: how
//! far the servo points stray from their paths and the joints from the reference, and how
//! much of the torque the feedback supplies.

use std::path::Path;

use super::Failure;
use crate::model::forces::tracking::{OutputTracking, TrackingDrive, load_response};
use crate::model::servo::Servo;
use crate::output::tables::{Table, read_table};
use crate::scenario::Scenario;
use crate::scheme::simulate::{Trajectory, simulate};
use crate::study::replay::read_torques;

/// The reference run, read from its directory: its torques per step and the joint
/// coordinates at every state, by joint name.
#[derive(Debug, Clone)]
pub struct Reference {
    /// τ of every actuator (in the scenario's order) at every step.
    pub torques: Vec<Vec<f64>>,
    /// Θ^ref of every joint coordinate (in the mechanism's order) at every state.
    pub coordinates: Vec<Vec<f64>>,
}

impl Reference {
    /// The reference of a run held in memory.
    pub fn of(done: &super::Completed) -> Reference {
        let traj = &done.trajectory;
        let m = &done.scenario.mechanism;
        Reference {
            torques: (0..m.system.actuators.len())
                .map(|j| traj.torques.iter().map(|mu| mu[j]).collect())
                .collect(),
            coordinates: m
                .coordinates
                .iter()
                .map(|c| traj.q.iter().map(|q| q[c.coordinate]).collect())
                .collect(),
        }
    }
}

/// Reads the reference run in `dir` for the grid and actuators of `plant`.
pub fn read_reference(dir: &Path, plant: &Scenario) -> Result<Reference, Failure> {
    let m = &plant.mechanism;
    let torques = read_torques(&dir.join("torques.csv"), m, &plant.grid)?;
    let file = dir.join("states.csv");
    let states: Table = read_table(&file).map_err(Failure::Input)?;
    let bad = |why: String| Failure::Input(format!("{}: {why}", file.display()));
    let grid = plant.grid;
    if states.rows.len() != grid.steps + 1 {
        return Err(bad(format!(
            "{} states, but the plant's grid has {} steps: the reference must be a run of the same time grid, not decimated (output.every = 1)",
            states.rows.len(),
            grid.steps
        )));
    }
    for (n, row) in states.rows.iter().enumerate() {
        if (row[0] - grid.time(n)).abs() > 1e-9 * (1.0 + grid.time(n).abs()) {
            return Err(bad(format!(
                "row {}: t = {} where the plant's grid has {}",
                n + 2,
                row[0],
                grid.time(n)
            )));
        }
    }
    let coordinates = m
        .coordinates
        .iter()
        .map(|c| {
            let k = states
                .header
                .iter()
                .position(|h| *h == c.joint)
                .ok_or_else(|| bad(format!("no column for the joint `{}`", c.joint)))?;
            Ok(states.rows.iter().map(|r| r[k]).collect())
        })
        .collect::<Result<_, Failure>>()?;
    Ok(Reference {
        torques,
        coordinates,
    })
}

/// The effective inertia of each actuated coordinate at the start: 1/Θ̈ under a unit load on
/// it, the other coordinates free ([`load_response`] at q_0).
pub fn effective_inertia(plant: &Scenario) -> Result<Vec<f64>, Failure> {
    let sys = &plant.mechanism.system;
    sys.actuators
        .iter()
        .map(|act| {
            let a = load_response(sys, &plant.mechanism.q0, &[act.coordinate])
                .map(|r| r.get(act.coordinate, 0))
                .filter(|a| *a > 0.0);
            a.map(|a| 1.0 / a).ok_or_else(|| {
                Failure::Input(format!(
                    "{}: tracking: the coordinate of actuator `{}` has no effective inertia at the start (it cannot move under its load); give its gains in [tracking.gains]",
                    plant.file, act.name
                ))
            })
        })
        .collect()
}

/// The PD gains (k_p, k_d) of every actuator from the plant's `[tracking]` section: from its
/// bandwidth ω and damping ratio ζ with the effective inertia J (k_p = J ω², k_d = 2 ζ J ω),
/// or as given by name; all zero with `open_loop`.
pub fn gains(plant: &Scenario, open_loop: bool) -> Result<Vec<(f64, f64)>, Failure> {
    let acts = &plant.mechanism.system.actuators;
    if open_loop {
        return Ok(vec![(0.0, 0.0); acts.len()]);
    }
    let fail = |m: String| Failure::Input(format!("{}: tracking: {m}", plant.file));
    let spec = tracking_spec(plant)?;
    for name in spec.gains.keys() {
        if !acts.iter().any(|a| a.name == *name) {
            return Err(fail(format!(
                "tracking.gains.{name}: no such actuator (actuators: {})",
                acts.iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let inertia = match spec.bandwidth {
        Some(w) if !(w.is_finite() && w > 0.0) => {
            return Err(fail(format!(
                "tracking.bandwidth = {w}: expected a positive number of rad/s"
            )));
        }
        Some(_) => Some(effective_inertia(plant)?),
        None => None,
    };
    let zeta = spec.damping_ratio.unwrap_or(1.0);
    if !(zeta.is_finite() && zeta >= 0.0) {
        return Err(fail(format!(
            "tracking.damping_ratio = {zeta}: expected a number ≥ 0"
        )));
    }
    acts.iter()
        .enumerate()
        .map(|(j, a)| {
            if let Some(g) = spec.gains.get(&a.name) {
                if !(g.kp.is_finite() && g.kd.is_finite() && g.kp >= 0.0 && g.kd >= 0.0) {
                    return Err(fail(format!(
                        "tracking.gains.{}: kp and kd must be finite and ≥ 0",
                        a.name
                    )));
                }
                return Ok((g.kp, g.kd));
            }
            match (&inertia, spec.bandwidth) {
                (Some(j_eff), Some(w)) => Ok((j_eff[j] * w * w, 2.0 * zeta * j_eff[j] * w)),
                _ => Err(fail(format!(
                    "no gains for actuator `{}`: give tracking.bandwidth or tracking.gains.{}",
                    a.name, a.name
                ))),
            }
        })
        .collect()
}

/// The plant's `[tracking]` section, or an error saying how to give one.
fn tracking_spec(plant: &Scenario) -> Result<crate::scenario::file::TrackingSpec, Failure> {
    plant.spec.tracking.clone().ok_or_else(|| {
        Failure::Input(format!(
            "{}: tracking: no feedback law: give [tracking] bandwidth = ω (rad/s) (and space = \"output\" for the servo outputs) or [tracking.gains] in the scenario, --set tracking.bandwidth=ω, or --open-loop",
            plant.file
        ))
    })
}

/// The feedback law of a tracked run.
pub enum Law {
    /// A PD law per actuator on its joint coordinate, gains (k_p, k_d) by actuator.
    Joint(Vec<(f64, f64)>),
    /// A PD law on the servo outputs with (k_p, k_d) = (ω², 2ζω); `model` is a second copy
    /// of the plant, whose constraints give the outputs' response to the actuators.
    Output((f64, f64), Box<Scenario>),
}

/// The law of the plant's `[tracking]` section (none with `open_loop`); `model` builds the
/// second copy of the plant that an output-space law needs.
pub fn law(
    plant: &Scenario,
    open_loop: bool,
    model: &dyn Fn() -> Result<Scenario, Failure>,
) -> Result<Law, Failure> {
    if open_loop {
        return gains(plant, true).map(Law::Joint);
    }
    let spec = tracking_spec(plant)?;
    let fail = |m: String| Failure::Input(format!("{}: tracking: {m}", plant.file));
    match spec.space.as_deref().unwrap_or("joint") {
        "joint" => gains(plant, false).map(Law::Joint),
        "output" => {
            if !spec.gains.is_empty() {
                return Err(fail("tracking.gains are per joint: with space = \"output\" give bandwidth (and damping_ratio)".into()));
            }
            let w = spec
                .bandwidth
                .filter(|w| w.is_finite() && *w > 0.0)
                .ok_or_else(|| fail("space = \"output\" needs bandwidth = ω > 0 (rad/s)".into()))?;
            let zeta = spec.damping_ratio.unwrap_or(1.0);
            if !(zeta.is_finite() && zeta >= 0.0) {
                return Err(fail(format!(
                    "tracking.damping_ratio = {zeta}: expected a number ≥ 0"
                )));
            }
            let sys = &plant.mechanism.system;
            let rows: usize = sys.servos.iter().map(|s| s.rows()).sum();
            if rows != sys.actuators.len() {
                return Err(fail(format!(
                    "space = \"output\" needs as many servo equations as actuators ({rows} against {})",
                    sys.actuators.len()
                )));
            }
            Ok(Law::Output((w * w, 2.0 * zeta * w), Box::new(model()?)))
        }
        other => Err(fail(format!(
            "tracking.space = \"{other}\": expected \"joint\" or \"output\""
        ))),
    }
}

/// A tracked run.
pub struct Tracked {
    /// The plant's run.
    pub trajectory: Trajectory,
    /// The scenario's servo constraints, kept to measure how far their points stray.
    pub servos: Vec<Box<dyn Servo>>,
    /// Feed-forward, feedback, applied torque and clip of every actuator in every step.
    pub splits: Vec<Vec<(f64, f64, f64, bool)>>,
    /// The reference's joint coordinates.
    pub reference: Reference,
}

/// Drives `plant` with the reference's torques plus the feedback of `law`; the actuators'
/// limits clip the sum.
pub fn track(
    mut plant: Scenario,
    reference: Reference,
    law: Law,
) -> Result<(Tracked, Scenario), Failure> {
    let m = &mut plant.mechanism;
    let servos: Vec<Box<dyn Servo>> = std::mem::take(&mut m.system.servos);
    let actuators = std::mem::take(&mut m.system.actuators);
    let grid = (plant.grid.start, plant.grid.dt);
    let inputs = m.system.inputs.len();
    let mut joint = Vec::new();
    let mut output = None;
    match law {
        Law::Joint(gains) => {
            for (j, a) in actuators.iter().enumerate() {
                let k = m
                    .coordinates
                    .iter()
                    .position(|c| c.coordinate == a.coordinate)
                    .ok_or_else(|| Failure::Input(format!("{}: actuator `{}` acts on no joint coordinate: tracking needs the joint's reference", plant.file, a.name)))?;
                let d = TrackingDrive {
                    name: a.name.clone(),
                    coordinate: a.coordinate,
                    grid,
                    feedforward: reference.torques[j].clone(),
                    reference: reference.coordinates[k].clone(),
                    gains: gains[j],
                    limit: a.limit,
                };
                m.system.inputs.push(Box::new(d.clone()));
                joint.push(d);
            }
        }
        Law::Output(gains, mut model) => {
            let ms = &mut model.mechanism.system;
            let model_servos = std::mem::take(&mut ms.servos);
            ms.actuators.clear();
            ms.inputs.clear();
            let drive = std::sync::Arc::new(OutputTracking::new(
                actuators.iter().map(|a| a.name.clone()).collect(),
                actuators.iter().map(|a| a.coordinate).collect(),
                std::mem::take(ms),
                model_servos,
                grid,
                reference.torques.clone(),
                gains,
                actuators.iter().map(|a| a.limit).collect(),
            ));
            m.system.inputs.push(Box::new(drive.clone()));
            output = Some(drive);
        }
    }
    let mut trajectory = simulate(
        &m.system,
        m.q0.clone(),
        m.v0.clone(),
        plant.grid,
        plant.newton,
    )
    .map_err(|e| Failure::Run(format!("{}: track: {}", plant.file, e.error)))?;
    // The applied torques as the actuators' torques of the run (for its tables and summary);
    // their work is already in the run's input work.
    let splits: Vec<Vec<(f64, f64, f64, bool)>> = (0..trajectory.len() - 1)
        .map(|n| {
            let (q0, q1) = (&trajectory.q[n], &trajectory.q[n + 1]);
            match &output {
                Some(drive) => drive.split(n, q0, q1),
                None => joint
                    .iter()
                    .map(|d| d.split(n, q0[d.coordinate], q1[d.coordinate]))
                    .collect(),
            }
        })
        .collect();
    trajectory.torques = splits
        .iter()
        .map(|s| s.iter().map(|x| x.2).collect())
        .collect();
    trajectory.saturated = splits
        .iter()
        .map(|s| s.iter().map(|x| x.3).collect())
        .collect();
    m.system.inputs.truncate(inputs);
    m.system.actuators = actuators;
    Ok((
        Tracked {
            trajectory,
            servos,
            splits,
            reference,
        },
        plant,
    ))
}

/// What a tracked run shows: how far it strays and how much the feedback does.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSummary {
    /// Per servo: its name, peak and RMS of |y − s| over the states.
    pub servo_deviation: Vec<(String, [f64; 2])>,
    /// Per joint coordinate: its name, whether actuated, peak and RMS of |Θ − Θ^ref|.
    pub joint_deviation: Vec<(String, bool, [f64; 2])>,
    /// Per actuator: its name, peak |τ_fb| and RMS(τ_fb) / RMS(τ) (the feedback's share).
    pub feedback: Vec<(String, f64, f64)>,
    /// Per actuator: the time its sum sat at a limit \[s\].
    pub saturated: Vec<(String, f64)>,
}

fn peak_rms(x: impl Iterator<Item = f64> + Clone) -> [f64; 2] {
    let n = x.clone().count().max(1) as f64;
    [
        x.clone().fold(0.0, |m: f64, v| m.max(v.abs())),
        (x.map(|v| v * v).sum::<f64>() / n).sqrt(),
    ]
}

impl Tracked {
    /// Feed-forward and feedback torque of every actuator in every step.
    pub fn split(&self) -> Vec<Vec<(f64, f64)>> {
        self.splits
            .iter()
            .map(|s| s.iter().map(|x| (x.0, x.1)).collect())
            .collect()
    }

    /// Θ − Θ^ref of every joint coordinate at every state, `[state][coordinate]`.
    pub fn joint_deviation(&self, plant: &Scenario) -> Vec<Vec<f64>> {
        let cs = &plant.mechanism.coordinates;
        self.trajectory
            .q
            .iter()
            .enumerate()
            .map(|(n, q)| {
                cs.iter()
                    .zip(&self.reference.coordinates)
                    .map(|(c, r)| q[c.coordinate] - r[n])
                    .collect()
            })
            .collect()
    }

    /// The summary of the run.
    pub fn summary(&self, plant: &Scenario) -> TrackSummary {
        let traj = &self.trajectory;
        let errors: Vec<Vec<f64>> = traj
            .q
            .iter()
            .zip(&traj.energy)
            .map(|(q, e)| self.servos.iter().map(|s| s.error(q, e.t)).collect())
            .collect();
        let dev = self.joint_deviation(plant);
        let split = self.split();
        let acts = &plant.mechanism.system.actuators;
        TrackSummary {
            servo_deviation: self
                .servos
                .iter()
                .enumerate()
                .map(|(j, s)| (s.name().to_string(), peak_rms(errors.iter().map(|e| e[j]))))
                .collect(),
            joint_deviation: plant
                .mechanism
                .coordinates
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    let actuated = acts.iter().any(|a| a.coordinate == c.coordinate);
                    (
                        c.joint.clone(),
                        actuated,
                        peak_rms(dev.iter().map(|d| d[k])),
                    )
                })
                .collect(),
            feedback: acts
                .iter()
                .enumerate()
                .map(|(j, a)| {
                    let fb = peak_rms(split.iter().map(|s| s[j].1));
                    let total = peak_rms(traj.torques.iter().map(|t| t[j]));
                    (
                        a.name.clone(),
                        fb[0],
                        fb[1] / total[1].max(f64::MIN_POSITIVE),
                    )
                })
                .collect(),
            saturated: acts
                .iter()
                .enumerate()
                .map(|(j, a)| {
                    let steps = traj.saturated.iter().filter(|s| s[j]).count();
                    (a.name.clone(), steps as f64 * plant.grid.dt)
                })
                .collect(),
        }
    }

    /// `torques.csv` of a tracked run: t_{n+1/2}, per actuator the applied torque, its
    /// feed-forward and feedback parts, and (with limits) whether the sum was clipped.
    pub fn torques_table(&self, plant: &Scenario) -> Table {
        let acts = &plant.mechanism.system.actuators;
        let limited = acts.iter().any(|a| a.limit.is_some());
        let mut header = vec!["t".to_string()];
        for a in acts {
            header.push(a.name.clone());
            header.push(format!("{}.feedforward", a.name));
            header.push(format!("{}.feedback", a.name));
            if limited {
                header.push(format!("{}.saturated", a.name));
            }
        }
        let e = &self.trajectory.energy;
        let rows = self
            .split()
            .iter()
            .enumerate()
            .map(|(n, s)| {
                let mut row = vec![0.5 * (e[n].t + e[n + 1].t)];
                for (j, (ff, fb)) in s.iter().enumerate() {
                    row.extend([self.trajectory.torques[n][j], *ff, *fb]);
                    if limited {
                        row.push(f64::from(u8::from(self.trajectory.saturated[n][j])));
                    }
                }
                row
            })
            .collect();
        Table { header, rows }
    }

    /// `deviation.csv`: t_n and Θ − Θ^ref of every joint coordinate (`JOINT.deviation`).
    pub fn deviation_table(&self, plant: &Scenario) -> Table {
        let mut header = vec!["t".to_string()];
        header.extend(
            plant
                .mechanism
                .coordinates
                .iter()
                .map(|c| format!("{}.deviation", c.joint)),
        );
        let rows = self
            .joint_deviation(plant)
            .into_iter()
            .zip(&self.trajectory.energy)
            .map(|(d, e)| std::iter::once(e.t).chain(d).collect())
            .collect();
        Table { header, rows }
    }
}

impl TrackSummary {
    /// The lines printed after a tracked run.
    pub fn lines(&self, plant: &Scenario) -> Vec<String> {
        let mut out = Vec::new();
        for (name, [peak, rms]) in &self.servo_deviation {
            out.push(format!(
                "servo      {name:<10} |y − s| peak {peak:.4e}, RMS {rms:.4e} (from its path)"
            ));
        }
        for (name, actuated, [peak, rms]) in &self.joint_deviation {
            let kind = if *actuated { "actuated" } else { "passive" };
            out.push(format!(
                "joint      {name:<10} |Θ − Θ_ref| peak {peak:.4e}, RMS {rms:.4e} ({kind}, from the reference)"
            ));
        }
        for ((name, peak, share), (_, sat)) in self.feedback.iter().zip(&self.saturated) {
            let a = plant
                .mechanism
                .system
                .actuators
                .iter()
                .find(|a| a.name == *name);
            let unit = a.map_or("N m", |a| plant.mechanism.load_unit(a.coordinate));
            let mut line = format!(
                "feedback   {name:<10} peak {peak:.4} {unit}, RMS share {:.2} % of the torque",
                100.0 * share
            );
            if a.is_some_and(|a| a.limit.is_some()) {
                line.push_str(&format!(", clipped at a limit for {sat:.4} s"));
            }
            out.push(line);
        }
        out
    }
}
