//! Replaying a torque table: the scenario's mechanism driven by prescribed torques
//! (piecewise constant per step) without its servo constraints.

use std::path::Path;

use super::Failure;
use crate::model::forces::input::{PrescribedForce, TimeFunction};
use crate::model::mechanism::Mechanism;
use crate::model::servo::Servo;
use crate::scenario::Scenario;
use crate::scheme::simulate::{TimeGrid, Trajectory, simulate};

/// Reads a torque table (`t` and one column per actuator) for replaying over `grid`.
pub fn read_torques(
    file: &Path,
    mech: &Mechanism,
    grid: &TimeGrid,
) -> Result<Vec<Vec<f64>>, Failure> {
    let name = file.display().to_string();
    let fail = |m: String| Failure::Input(format!("{name}: {m}"));
    let text = crate::scenario::read_input(file).map_err(|e| fail(format!("cannot read: {e}")))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| fail(format!("cannot read the header: {e}")))?
        .iter()
        .map(String::from)
        .collect();
    if header.first().map(String::as_str) != Some("t") {
        return Err(fail(format!(
            "the first column must be `t`, found `{}`",
            header.first().cloned().unwrap_or_default()
        )));
    }
    let actuators = &mech.system.actuators;
    let names: Vec<&str> = actuators.iter().map(|a| a.name.as_str()).collect();
    for h in header[1..].iter().filter(|h| {
        ![
            ".saturated",
            ".motor_torque",
            ".motor_speed",
            ".motor_power",
        ]
        .iter()
        .any(|s| h.ends_with(s))
    }) {
        if !names.contains(&h.as_str()) {
            return Err(fail(format!(
                "column `{h}` is not an actuator of the scenario (actuators: {})",
                names.join(", ")
            )));
        }
    }
    let columns: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| fail(format!("no column for actuator `{n}`")))
        })
        .collect::<Result<_, _>>()?;
    let mut values = vec![Vec::new(); actuators.len()];
    for (k, record) in reader.records().enumerate() {
        let row = k + 2;
        let record = record.map_err(|e| fail(format!("line {row}: {e}")))?;
        let number = |c: usize| -> Result<f64, Failure> {
            let cell = record.get(c).unwrap_or("");
            cell.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    fail(format!(
                        "line {row}, column `{}`: `{cell}` is not a finite number",
                        header[c]
                    ))
                })
        };
        let t = number(0)?;
        let expected = grid.time(k) + 0.5 * grid.dt;
        if k >= grid.steps {
            return Err(fail(format!(
                "line {row}: more rows than the scenario's {} steps",
                grid.steps
            )));
        }
        if (t - expected).abs() > 1e-9 * (1.0 + expected.abs()) {
            return Err(fail(format!(
                "line {row}: t = {t} but step {k} of the scenario has its mid-point at {expected} (Δt = {}); the torques must come from a run with the same time grid",
                grid.dt
            )));
        }
        for (j, &c) in columns.iter().enumerate() {
            values[j].push(number(c)?);
        }
    }
    if values.first().is_some_and(|v| v.len() != grid.steps) {
        return Err(fail(format!(
            "{} rows, but the scenario has {} steps",
            values[0].len(),
            grid.steps
        )));
    }
    Ok(values)
}

/// A replayed run: the trajectory under the prescribed torques, and the servo constraints of
/// the scenario, kept only to measure how far their points stray.
pub struct Replayed {
    /// The forward run under the prescribed torques.
    pub trajectory: Trajectory,
    /// The scenario's servo constraints, used only to measure the servo error.
    pub servos: Vec<Box<dyn Servo>>,
}

/// Replaces a scenario's servo constraints and actuators by prescribed torques, piecewise
/// constant per step, and simulates.
pub fn replay_scenario(scn: &mut Scenario, torques: Vec<Vec<f64>>) -> Result<Replayed, Failure> {
    let m = &mut scn.mechanism;
    let servos: Vec<Box<dyn Servo>> = std::mem::take(&mut m.system.servos);
    let actuators = std::mem::take(&mut m.system.actuators);
    for (a, values) in actuators.iter().zip(torques) {
        m.system.inputs.push(Box::new(PrescribedForce {
            name: a.name.clone(),
            coordinate: a.coordinate,
            law: TimeFunction::PerStep {
                t0: scn.grid.start,
                dt: scn.grid.dt,
                values,
            },
        }));
    }
    let trajectory = simulate(&m.system, m.q0.clone(), m.v0.clone(), scn.grid, scn.newton)
        .map_err(|e| Failure::Run(format!("{}: replay: {}", scn.file, e.error)))?;
    Ok(Replayed { trajectory, servos })
}
