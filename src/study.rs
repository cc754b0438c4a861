//! The work behind each subcommand: `run`, `compare`, `replay` and `figures`.
//!
//! Every command computes everything in memory first and writes its files at the end, each
//! through a temporary file and a rename, so a failure leaves no half-written output.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::analysis::summary::Summary;
use crate::model::forces::input::{PrescribedForce, TimeFunction};
use crate::model::mechanism::Mechanism;
use crate::model::servo::Servo;
use crate::output::figures::{
    Labelled, coordinate_figure, director_trace_figure, energy_comparison, integrals_figure,
    residual_figure, servo_error_figure, strobe_figure, torque_comparison,
};
use crate::output::plot::Series;
use crate::output::tables::{Table, energy_table, states_table, torques_table, write_files};
use crate::scenario::{self, Scenario};
use crate::scheme::simulate::{Trajectory, simulate};

/// Why a command failed; each kind has its exit code.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Failure {
    /// A scenario, override or input file is invalid (exit code 3).
    #[error("{0}")]
    Input(String),
    /// The simulation failed, e.g. Newton did not converge (exit code 4).
    #[error("{0}")]
    Run(String),
    /// Results could not be written (exit code 5).
    #[error("{0}")]
    Output(String),
}

impl Failure {
    /// The process exit code of this kind of failure (3, 4 or 5).
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 3,
            Failure::Run(_) => 4,
            Failure::Output(_) => 5,
        }
    }
}

/// A scenario and its completed run.
pub struct Completed {
    /// The scenario as loaded.
    pub scenario: Scenario,
    /// Its run.
    pub trajectory: Trajectory,
}

impl Completed {
    /// The run's summary figures.
    pub fn summary(&self) -> Summary {
        let m = &self.scenario.mechanism;
        Summary::of(m, &m.system.servos, &self.trajectory, self.scenario.grid.dt)
    }

    /// The summary line on the internal dynamics of a servo run, if analysed.
    pub fn internal_line(&self, series: Option<&[Option<(f64, f64)>]>) -> Option<String> {
        let series = series?;
        let start = series.first().copied().flatten()?;
        let known: Vec<(f64, f64)> = series.iter().flatten().copied().collect();
        let max_growth = known.iter().map(|x| x.0).fold(f64::NEG_INFINITY, f64::max);
        let min_coupling = known.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        let word = |g: f64| {
            if g * self.scenario.grid.dt > 1e-6 {
                "unstable"
            } else if g * self.scenario.grid.dt < -1e-6 {
                "stable"
            } else {
                "marginal"
            }
        };
        let mut line = format!(
            "internal   growth rate {:+.4} 1/s at the start ({}), at most {:+.4} 1/s along the run ({}); coupling down to {min_coupling:.3e}",
            start.0,
            word(start.0),
            max_growth,
            word(max_growth)
        );
        if word(max_growth) == "unstable" {
            let t = series
                .iter()
                .zip(&self.trajectory.energy)
                .find(|(x, _)| x.is_some_and(|x| word(x.0) == "unstable"))
                .map_or(0.0, |(_, e)| e.t);
            line.push_str(&format!(
                "\nwarning    the internal dynamics turn unstable from t = {t:.4} s: deviations from this motion grow (see `servodyn check`)"
            ));
        }
        if min_coupling < 1e-2 {
            line.push_str("\nwarning    the servo/actuator coupling gets small: the mechanism nears a singular configuration");
        }
        Some(line)
    }

    /// The internal-dynamics growth rate and coupling at every state of a servo run (small
    /// problems only, see [`crate::analysis::internal::ALONG_RUN_LIMIT`]).
    pub fn internal_dynamics(&self) -> Option<Vec<Option<(f64, f64)>>> {
        let sys = &self.scenario.mechanism.system;
        let unknowns = sys.dim() + sys.constraint_count() + sys.actuators.len();
        (!sys.servos.is_empty() && unknowns <= crate::analysis::internal::ALONG_RUN_LIMIT).then(
            || {
                crate::analysis::internal::along_run(
                    sys,
                    &self.trajectory,
                    self.scenario.grid.dt,
                    self.scenario.newton,
                )
            },
        )
    }

    /// `states.csv` (with the internal-dynamics columns `internal_growth` [1/s] and
    /// `coupling` when the series of [`Completed::internal_dynamics`] is given), `energy.csv`
    /// and, with actuators, `torques.csv`.
    pub fn files(
        &self,
        internal: Option<&[Option<(f64, f64)>]>,
    ) -> Result<Vec<(String, Vec<u8>)>, Failure> {
        let m = &self.scenario.mechanism;
        let mut states = states_table(m, &m.system.servos, &self.trajectory);
        if let Some(series) = internal {
            states
                .header
                .extend(["internal_growth".to_string(), "coupling".to_string()]);
            for (row, value) in states.rows.iter_mut().zip(series) {
                let (g, c) = value.unwrap_or((f64::NAN, f64::NAN));
                row.extend([g, c]);
            }
        }
        let mut tables = vec![
            ("states.csv", states),
            ("energy.csv", energy_table(&self.trajectory)),
        ];
        if !m.system.actuators.is_empty() {
            tables.push(("torques.csv", torques_table(m, &self.trajectory)));
        }
        render(tables)
    }
}

fn render(tables: Vec<(&str, Table)>) -> Result<Vec<(String, Vec<u8>)>, Failure> {
    tables
        .into_iter()
        .map(|(name, t)| {
            t.to_csv()
                .map(|b| (name.to_string(), b))
                .map_err(|e| Failure::Output(format!("cannot render {name}: {e}")))
        })
        .collect()
}

fn write(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<(), Failure> {
    let refs: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    write_files(dir, &refs)
        .map_err(|e| Failure::Output(format!("cannot write results to {}: {e}", dir.display())))
}

/// Loads a scenario and runs it.
pub fn load_and_run(path: &Path, set: &[String]) -> Result<Completed, Failure> {
    let scenario = scenario::load(path, set).map_err(|e| Failure::Input(e.to_string()))?;
    run_scenario(scenario)
}

/// Runs a loaded scenario.
pub fn run_scenario(scenario: Scenario) -> Result<Completed, Failure> {
    let m = &scenario.mechanism;
    let trajectory = simulate(
        &m.system,
        m.q0.clone(),
        m.v0.clone(),
        scenario.grid,
        scenario.newton,
    )
    .map_err(|e| {
        let mut msg = format!("{}: {}", scenario.file, e.error);
        if !m.system.servos.is_empty() {
            msg.push_str(&servo_failure_hint(&scenario, &e.partial));
        }
        Failure::Run(msg)
    })?;
    Ok(Completed {
        scenario,
        trajectory,
    })
}

/// The `--set` overrides for `--torque-limit` arguments: `L` (±L on every actuator),
/// `NAME=L`, or `NAME=LO:HI` (either bound may be `inf` or `-inf`).
pub fn torque_limit_overrides(mech: &Mechanism, specs: &[String]) -> Result<Vec<String>, Failure> {
    let names: Vec<&str> = mech
        .system
        .actuators
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    let mut out = Vec::new();
    for spec in specs {
        let fail = |m: String| Failure::Input(format!("--torque-limit {spec}: {m}"));
        if names.is_empty() {
            return Err(fail("the scenario has no actuators".into()));
        }
        let (targets, value) = match spec.split_once('=') {
            Some((name, v)) => {
                if !names.contains(&name) {
                    return Err(fail(format!(
                        "no actuator named `{name}` (actuators: {})",
                        names.join(", ")
                    )));
                }
                (vec![name], v)
            }
            None => (names.clone(), spec.as_str()),
        };
        let number = |t: &str| -> Result<f64, Failure> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| !v.is_nan())
                .ok_or_else(|| fail(format!("`{t}` is not a number")))
        };
        let toml = match value.split_once(':') {
            Some((lo, hi)) => {
                let (lo, hi) = (number(lo)?, number(hi)?);
                if lo > hi {
                    return Err(fail(format!(
                        "the lower bound {lo} is above the upper bound {hi}"
                    )));
                }
                let f = |x: f64| {
                    if x.is_infinite() {
                        if x > 0.0 {
                            "inf".to_string()
                        } else {
                            "-inf".to_string()
                        }
                    } else {
                        format!("{x:?}")
                    }
                };
                format!("[{}, {}]", f(lo), f(hi))
            }
            None => {
                let l = number(value)?;
                if l.is_nan() || l <= 0.0 {
                    return Err(fail(format!("a symmetric limit must be positive, got {l}")));
                }
                format!("{l:?}")
            }
        };
        out.extend(
            targets
                .iter()
                .map(|n| format!("actuators.{n}.limit={toml}")),
        );
    }
    Ok(out)
}

/// The overrides of `--set` followed by those of `--torque-limit`.
pub fn with_torque_limits(
    path: &Path,
    set: &[String],
    limits: &[String],
) -> Result<Vec<String>, Failure> {
    if limits.is_empty() {
        return Ok(set.to_vec());
    }
    let base = scenario::load(path, set).map_err(|e| Failure::Input(e.to_string()))?;
    let mut all = set.to_vec();
    all.extend(torque_limit_overrides(&base.mechanism, limits)?);
    Ok(all)
}

/// The lines describing a scenario's model and its consistent start.
pub fn model_lines(s: &Scenario) -> Vec<String> {
    let m = &s.mechanism;
    let mut out = vec![format!("scenario   {}", s.file)];
    if let Some(d) = &s.spec.description {
        out.push(format!("           {d}"));
    }
    // Only the kinds the model has, each counted in the singular or the plural.
    let count =
        |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let parts: Vec<String> = [
        (m.bodies.len(), "planar body", "planar bodies"),
        (m.spatial.len(), "spatial body", "spatial bodies"),
        (m.particles.len(), "particle", "particles"),
        (
            m.angles.len(),
            "augmented coordinate",
            "augmented coordinates",
        ),
        (m.system.actuators.len(), "actuator", "actuators"),
        (m.system.servo_count(), "servo equation", "servo equations"),
    ]
    .into_iter()
    .filter(|&(n, ..)| n > 0)
    .map(|(n, one, many)| count(n, one, many))
    .collect();
    out.push(format!(
        "model      {}; {}, {}",
        parts.join(", "),
        count(m.system.dim(), "coordinate", "coordinates"),
        count(m.system.constraint_count(), "constraint", "constraints")
    ));
    for (name, before, after) in &m.start_moves {
        out.push(format!(
            "start      {name}: {:.4}° → {:.4}° (moved {:+.4}°) to start on the path",
            before.to_degrees(),
            after.to_degrees(),
            (after - before).to_degrees()
        ));
    }
    out
}

/// How a command treats its output directory and the terminal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OutputOptions {
    /// Write into an output directory that already holds files.
    pub force: bool,
    /// Print errors only.
    pub quiet: bool,
}

/// Refuses an output directory that already holds files, unless forced.
pub fn check_output_dir(out: &Path, opts: OutputOptions) -> Result<(), Failure> {
    let occupied =
        out.is_file() || std::fs::read_dir(out).is_ok_and(|mut entries| entries.next().is_some());
    if occupied && !opts.force {
        return Err(Failure::Output(format!(
            "{} already exists and is not empty: choose another --out, or give --force to write over it",
            out.display()
        )));
    }
    Ok(())
}

/// `servodyn run`. A run that fails part-way writes what it computed, flagged as partial in
/// `PARTIAL.txt` and in the summary, and still exits with the run's failure.
pub fn run(
    path: &Path,
    out: &Path,
    set: &[String],
    limits: &[String],
    opts: OutputOptions,
) -> Result<(), Failure> {
    check_output_dir(out, opts)?;
    let scenario = scenario::load(path, &with_torque_limits(path, set, limits)?)
        .map_err(|e| Failure::Input(e.to_string()))?;
    let m = &scenario.mechanism;
    // A progress bar for runs that last longer than a second.
    let bar = indicatif::ProgressBar::hidden();
    bar.set_length(scenario.grid.steps as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} step {pos}/{len}, {elapsed}, about {eta} to go",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let result = crate::scheme::simulate::simulate_observed(
        &m.system,
        m.q0.clone(),
        m.v0.clone(),
        scenario.grid,
        scenario.newton,
        &mut |n| {
            if bar.is_hidden() && !opts.quiet && started.elapsed().as_secs_f64() > 1.0 {
                bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            }
            bar.set_position(n as u64);
        },
    );
    bar.finish_and_clear();
    let (trajectory, failure) = match result {
        Ok(t) => (t, None),
        Err(e) => {
            let mut msg = format!("{}: {}", scenario.file, e.error);
            if !m.system.servos.is_empty() {
                msg.push_str(&servo_failure_hint(&scenario, &e.partial));
            }
            (*e.partial, Some(msg))
        }
    };
    let done = Completed {
        scenario,
        trajectory,
    };
    // The internal-dynamics series is computed once, for the files and the summary.
    let internal = done.internal_dynamics();
    let mut files = done.files(internal.as_deref())?;
    if let Some(msg) = &failure {
        files.push((
            "PARTIAL.txt".to_string(),
            format!("partial results: the run stopped early\n{msg}\n").into_bytes(),
        ));
    }
    write(out, &files)?;
    if !opts.quiet {
        for line in model_lines(&done.scenario)
            .into_iter()
            .chain(done.summary().lines())
            .chain(done.internal_line(internal.as_deref()))
        {
            println!("{line}");
        }
        if failure.is_some() {
            println!(
                "partial    the run stopped at t = {:.6} s: these are the results up to there (see PARTIAL.txt)",
                done.trajectory.energy.last().map_or(0.0, |e| e.t)
            );
        }
        let names: Vec<&str> = files.iter().map(|f| f.0.as_str()).collect();
        println!("wrote      {} in {}", names.join(", "), out.display());
    }
    match failure {
        Some(msg) => Err(Failure::Run(format!(
            "{msg}\npartial results up to the failure were written to {}",
            out.display()
        ))),
        None => Ok(()),
    }
}

/// The `--set` overrides that give every augmented joint the viscous friction `d`.
pub fn damping_overrides(mech: &Mechanism, d: f64) -> Vec<String> {
    mech.angles
        .iter()
        .flat_map(|a| {
            // The joint's name alone selects it among planar and spatial joints.
            [
                format!("{}.friction.law=\"viscous\"", a.joint),
                format!("{}.friction.d={d}", a.joint),
            ]
        })
        .collect()
}

/// One setting of a comparison: a label, a directory name and its `--set` overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The label in tables and legends, e.g. `d = 3000`.
    pub label: String,
    /// The setting's output subdirectory.
    pub dir: String,
    /// The `--set` overrides that make the setting.
    pub overrides: Vec<String>,
    /// Run with the actuators' torque limits dropped.
    pub unlimited: bool,
}

/// A directory name from a label: letters, digits, `.`, `-` kept, runs of others as `_`.
fn dir_name(label: &str) -> String {
    let mut out = String::new();
    for c in label.chars() {
        if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

/// Splits `V1,V2,…` at the commas outside brackets, braces and quotes.
fn split_values(list: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quoted) = (Vec::new(), String::new(), 0i32, false);
    for c in list.chars() {
        match c {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if depth == 0 && !quoted => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out.into_iter().filter(|v| !v.is_empty()).collect()
}

/// The settings of a comparison: every combination of the damping values (viscous friction
/// on every augmented joint) and the sweeps `KEY=V1,V2,…`; without either, the scenario's
/// `[compare]` section.
pub fn comparison_settings(
    path: &Path,
    set: &[String],
    damping: &[f64],
    sweeps: &[String],
) -> Result<Vec<Setting>, Failure> {
    let base = scenario::load(path, set).map_err(|e| Failure::Input(e.to_string()))?;
    let (mut damping, mut sweeps) = (damping.to_vec(), sweeps.to_vec());
    if damping.is_empty()
        && sweeps.is_empty()
        && let Some(c) = &base.spec.compare
    {
        damping = c.damping.clone().unwrap_or_default();
        sweeps = c
            .sweep
            .iter()
            .map(|sw| {
                let values: Vec<String> = sw.values.iter().map(|v| v.to_string()).collect();
                format!("{}={}", sw.key, values.join(","))
            })
            .collect();
    }
    if damping.is_empty() && sweeps.is_empty() {
        return Err(Failure::Input(format!(
            "{}: nothing to compare: give --damping D,D,… or --sweep KEY=V1,V2,… (or a [compare] section in the scenario)",
            base.file
        )));
    }
    // Each dimension: (label, overrides) per value.
    let mut dims: Vec<Vec<(String, Vec<String>)>> = Vec::new();
    if !damping.is_empty() {
        if base.mechanism.angles.is_empty() {
            return Err(Failure::Input(format!(
                "{}: --damping sets the friction of augmented joint angles, and this scenario has none",
                base.file
            )));
        }
        let mut dim = Vec::new();
        for &d in &damping {
            if !(d.is_finite() && d >= 0.0) {
                return Err(Failure::Input(format!(
                    "--damping: {d} is not a friction coefficient ≥ 0"
                )));
            }
            dim.push((format!("d = {d}"), damping_overrides(&base.mechanism, d)));
        }
        dims.push(dim);
    }
    for sweep in &sweeps {
        let fail = |m: String| Failure::Input(format!("--sweep {sweep}: {m}"));
        let (key, list) = sweep.split_once('=').ok_or_else(|| {
            fail("expected KEY=V1,V2,…, e.g. joint3.friction.d=0,500,1000".into())
        })?;
        let values = split_values(list);
        if values.is_empty() {
            return Err(fail("no values".into()));
        }
        let key = key.trim();
        let dim: Vec<(String, Vec<String>)> = values
            .iter()
            .map(|v| (format!("{key} = {v}"), vec![format!("{key}={v}")]))
            .collect();
        // Every value must give a valid scenario: unknown keys and bad values fail here.
        for (_, overrides) in &dim {
            let mut all = set.to_vec();
            all.extend(overrides.iter().cloned());
            scenario::load(path, &all).map_err(|e| fail(e.to_string()))?;
        }
        dims.push(dim);
    }
    let mut combos: Vec<(Vec<String>, Vec<String>)> = vec![(Vec::new(), Vec::new())];
    for dim in &dims {
        combos = combos
            .iter()
            .flat_map(|(labels, overrides)| {
                dim.iter().map(move |(l, o)| {
                    let mut labels = labels.clone();
                    labels.push(l.clone());
                    let mut overrides = overrides.clone();
                    overrides.extend(o.iter().cloned());
                    (labels, overrides)
                })
            })
            .collect();
    }
    let mut out: Vec<Setting> = Vec::new();
    for (labels, overrides) in combos {
        let label = labels.join(", ");
        let mut dir = dir_name(&label);
        if out.iter().any(|s| s.dir == dir) {
            dir = format!("{dir}_{}", out.len());
        }
        out.push(Setting {
            label,
            dir,
            overrides,
            unlimited: false,
        });
    }
    Ok(out)
}

/// Runs the settings in parallel on the current rayon pool, with a progress bar on long
/// comparisons; the results keep the order of the settings.
pub fn run_settings(
    path: &Path,
    set: &[String],
    settings: &[Setting],
) -> Result<Vec<(String, Completed)>, Failure> {
    use rayon::prelude::*;
    let bar = if settings.len() >= 4 {
        indicatif::ProgressBar::new(settings.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} settings, {elapsed} ({msg})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let results: Vec<Result<(String, Completed), Failure>> = {
        settings
            .par_iter()
            .map(|s| {
                let mut all = set.to_vec();
                all.extend(s.overrides.iter().cloned());
                let mut scenario = scenario::load(path, &all)
                    .map_err(|e| Failure::Input(format!("setting `{}`: {e}", s.label)))?;
                if s.unlimited {
                    scenario
                        .mechanism
                        .system
                        .actuators
                        .iter_mut()
                        .for_each(|a| a.limit = None);
                }
                let done = run_scenario(scenario).map_err(|e| match e {
                    Failure::Run(m) => Failure::Run(format!("setting `{}`: {m}", s.label)),
                    other => other,
                });
                bar.set_message(s.label.clone());
                bar.inc(1);
                done.map(|c| (s.label.clone(), c))
            })
            .collect()
    };
    bar.finish_and_clear();
    results.into_iter().collect()
}

/// Runs a scenario once per damping value; with `unlimited`, the actuators' torque limits
/// are dropped.
pub fn damping_runs(
    path: &Path,
    set: &[String],
    damping: &[f64],
    unlimited: bool,
) -> Result<Vec<(String, Completed)>, Failure> {
    let mut settings = comparison_settings(path, set, damping, &[])?;
    settings.iter_mut().for_each(|s| s.unlimited = unlimited);
    run_settings(path, set, &settings)
}

/// The side-by-side table of summaries, as text and as CSV.
pub fn summary_table(runs: &[(String, Completed)]) -> (String, Table) {
    let summaries: Vec<Summary> = runs.iter().map(|r| r.1.summary()).collect();
    let mut rows: Vec<(String, Vec<f64>)> = Vec::new();
    let first = &summaries[0];
    for (j, a) in first.actuators.iter().enumerate() {
        rows.push((
            format!("{} peak [N m]", a.name),
            summaries.iter().map(|s| s.actuators[j].peak).collect(),
        ));
        rows.push((
            format!("{} RMS [N m]", a.name),
            summaries.iter().map(|s| s.actuators[j].rms).collect(),
        ));
    }
    for (j, a) in first.actuators.iter().enumerate() {
        if summaries.iter().any(|s| s.actuators[j].limit.is_some()) {
            rows.push((
                format!("{} saturated [s]", a.name),
                summaries
                    .iter()
                    .map(|s| s.actuators[j].saturated_time)
                    .collect(),
            ));
        }
    }
    rows.push((
        "input work W [J]".into(),
        summaries.iter().map(|s| s.input_work).collect(),
    ));
    rows.push((
        "dissipated A_D [J]".into(),
        summaries.iter().map(|s| s.dissipated).collect(),
    ));
    rows.push((
        "final H [J]".into(),
        summaries.iter().map(|s| s.final_hamiltonian).collect(),
    ));
    if first.max_servo_error.is_some() {
        rows.push((
            "max servo error [m]".into(),
            summaries
                .iter()
                .map(|s| s.max_servo_error.unwrap_or(f64::NAN))
                .collect(),
        ));
    }
    rows.push((
        "max |R_n| [J]".into(),
        summaries.iter().map(|s| s.max_residual).collect(),
    ));
    for (k, (name, _)) in first.final_angles.iter().enumerate() {
        rows.push((
            format!("final {name} [deg]"),
            summaries
                .iter()
                .map(|s| s.final_angles[k].1.to_degrees())
                .collect(),
        ));
    }
    let width = runs
        .iter()
        .map(|r| r.0.chars().count() + 2)
        .fold(16, usize::max);
    let mut text = String::new();
    let _ = write!(text, "{:<24}", "");
    for (label, _) in runs {
        let _ = write!(text, "{label:>width$}");
    }
    text.push('\n');
    for (name, values) in &rows {
        let _ = write!(text, "{name:<24}");
        for v in values {
            let cell = if v.abs() != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e7) {
                format!("{v:.3e}")
            } else {
                format!("{v:.3}")
            };
            let _ = write!(text, "{cell:>width$}");
        }
        text.push('\n');
    }
    // CSV: one row per setting.
    let mut header = vec!["setting".to_string()];
    header.extend(rows.iter().map(|r| r.0.clone()));
    let table = Table {
        header,
        rows: (0..runs.len())
            .map(|k| {
                std::iter::once(k as f64)
                    .chain(rows.iter().map(|r| r.1[k]))
                    .collect()
            })
            .collect(),
    };
    (text, table)
}

/// What `servodyn compare` compares and how.
#[derive(Debug, Clone, Default)]
pub struct CompareOptions {
    /// `--set` overrides for every setting.
    pub set: Vec<String>,
    /// `--damping` values.
    pub damping: Vec<f64>,
    /// `--sweep KEY=V1,V2,…` arguments.
    pub sweeps: Vec<String>,
    /// `--torque-limit` arguments.
    pub limits: Vec<String>,
    /// Worker threads; 0 for one per core.
    pub jobs: usize,
}

/// `servodyn compare`: one run per setting, figures and a summary table; with torque limits,
/// each setting also without them.
pub fn compare(
    path: &Path,
    out: &Path,
    opts: &CompareOptions,
    output: OutputOptions,
) -> Result<(), Failure> {
    check_output_dir(out, output)?;
    let set = with_torque_limits(path, &opts.set, &opts.limits)?;
    let mut settings = comparison_settings(path, &set, &opts.damping, &opts.sweeps)?;
    let base = scenario::load(path, &set).map_err(|e| Failure::Input(e.to_string()))?;
    let limited = base
        .mechanism
        .system
        .actuators
        .iter()
        .any(|a| a.limit.is_some());
    if limited {
        let twins: Vec<Setting> = settings
            .iter()
            .map(|s| Setting {
                label: format!("{}, no limits", s.label),
                dir: format!("{}_unlimited", s.dir),
                overrides: s.overrides.clone(),
                unlimited: true,
            })
            .collect();
        settings
            .iter_mut()
            .for_each(|s| s.label.push_str(", limited"));
        settings.extend(twins);
    }
    // --jobs threads for the runs and the figures.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| Failure::Run(format!("cannot start {} worker threads: {e}", opts.jobs)))?;
    let runs = pool.install(|| run_settings(path, &set, &settings))?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (text, table) = summary_table(&runs);
    let dirs: Vec<String> = settings.iter().map(|s| s.dir.clone()).collect();
    // Each setting's CSV files in its own directory.
    for (dir, (_, done)) in dirs.iter().zip(&runs) {
        write(
            &out.join(dir),
            &done.files(done.internal_dynamics().as_deref())?,
        )?;
    }
    let mut csv = render(vec![("summary.csv", table)])?;
    let labels: Vec<String> = runs.iter().map(|r| r.0.clone()).collect();
    csv[0].1 = relabel_settings(&csv[0].1, &labels);
    write(out, &csv)?;
    pool.install(|| draw_comparison(out, &name, &runs, &dirs))?;
    if output.quiet {
        return Ok(());
    }
    for line in model_lines(&runs[0].1.scenario) {
        println!("{line}");
    }
    print!("{text}");
    println!(
        "wrote      {}/summary.csv, torques.png, energy.png, strobe_*.png{} and one directory per setting",
        out.display(),
        if limited { ", servo_error.png" } else { "" }
    );
    Ok(())
}

/// Replaces the numeric setting index of a summary CSV by the setting labels.
fn relabel_settings(csv: &[u8], labels: &[String]) -> Vec<u8> {
    let text = String::from_utf8_lossy(csv);
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        if k == 0 {
            out.push_str(line);
        } else {
            let rest = line.split_once(',').map_or("", |x| x.1);
            out.push_str(&format!("{},{rest}", labels[k - 1]));
        }
        out.push('\n');
    }
    out.into_bytes()
}

/// The runs as curves of a figure.
fn as_labelled(runs: &[(String, Completed)]) -> Vec<Labelled<'_>> {
    runs.iter()
        .map(|(label, c)| Labelled {
            label: label.clone(),
            mechanism: &c.scenario.mechanism,
            trajectory: &c.trajectory,
        })
        .collect()
}

/// torques.png, energy.png and one strobe_<setting>.png per run.
fn draw_comparison(
    out: &Path,
    name: &str,
    runs: &[(String, Completed)],
    settings: &[String],
) -> Result<(), Failure> {
    use rayon::prelude::*;
    type Job<'a> = Box<dyn Fn() -> Result<(), String> + Send + Sync + 'a>;
    let labelled = as_labelled(runs);
    let labelled = &labelled;
    let system = &labelled[0].mechanism.system;
    let mut jobs: Vec<Job> = Vec::new();
    if !system.actuators.is_empty() {
        jobs.push(Box::new(move || {
            torque_comparison(
                &out.join("torques.png"),
                &format!("{name}: actuator torques"),
                labelled,
            )
        }));
    }
    jobs.push(Box::new(move || {
        energy_comparison(
            &out.join("energy.png"),
            &format!("{name}: energy balance"),
            labelled,
        )
    }));
    for (run, setting) in labelled.iter().zip(settings) {
        jobs.push(Box::new(move || {
            strobe_figure(&out.join(format!("strobe_{setting}.png")), name, run, 12)
        }));
    }
    if system.actuators.iter().any(|a| a.limit.is_some()) && !system.servos.is_empty() {
        jobs.push(Box::new(move || {
            servo_error_figure(
                &out.join("servo_error.png"),
                &format!("{name}: servo error"),
                labelled,
            )
        }));
    }
    // The figures are independent: draw them in parallel, report the first failure.
    jobs.par_iter()
        .map(|job| job())
        .collect::<Result<Vec<()>, String>>()
        .map(|_| ())
        .map_err(Failure::Output)
}

/// Reads a torque table (`t` and one column per actuator) for replaying over `grid`.
pub fn read_torques(
    file: &Path,
    mech: &Mechanism,
    grid: &crate::scheme::simulate::TimeGrid,
) -> Result<Vec<Vec<f64>>, Failure> {
    let name = file.display().to_string();
    let fail = |m: String| Failure::Input(format!("{name}: {m}"));
    let text = std::fs::read_to_string(file).map_err(|e| fail(format!("cannot read: {e}")))?;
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
    for h in header[1..].iter().filter(|h| !h.ends_with(".saturated")) {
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

/// `servodyn replay`: the scenario's mechanism driven by a torque table, without servo
/// constraints; reports how far the servo points stray from their paths.
pub fn replay(
    path: &Path,
    torques: &Path,
    out: &Path,
    set: &[String],
    output: OutputOptions,
) -> Result<(), Failure> {
    check_output_dir(out, output)?;
    let mut scn = scenario::load(path, set).map_err(|e| Failure::Input(e.to_string()))?;
    if scn.mechanism.system.actuators.is_empty() {
        return Err(Failure::Input(format!(
            "{}: the scenario has no actuators to replay",
            scn.file
        )));
    }
    let table = read_torques(torques, &scn.mechanism, &scn.grid)?;
    let r = replay_scenario(&mut scn, table)?;
    let m = &scn.mechanism;
    let files = render(vec![
        ("states.csv", states_table(m, &r.servos, &r.trajectory)),
        ("energy.csv", energy_table(&r.trajectory)),
    ])?;
    write(out, &files)?;
    let summary = Summary::of(m, &r.servos, &r.trajectory, scn.grid.dt);
    if output.quiet {
        return Ok(());
    }
    for line in model_lines(&scn).into_iter().chain(summary.lines()) {
        println!("{line}");
    }
    if let Some(e) = summary.max_servo_error {
        println!(
            "replay     with the torques of {}, the servo point strays at most {e:.3e} m from its path",
            torques.display()
        );
    }
    println!("wrote      states.csv, energy.csv in {}", out.display());
    Ok(())
}

/// `servodyn figures`: every PNG of `figures/` from the shipped scenarios.
pub fn figures(scenarios: &Path, out: &Path) -> Result<Vec<PathBuf>, Failure> {
    std::fs::create_dir_all(out).map_err(|e| Failure::Output(format!("{}: {e}", out.display())))?;
    let fail = |e: String| Failure::Output(e);
    let mut written = Vec::new();
    let mut file = |name: &str| {
        let p = out.join(name);
        written.push(p.clone());
        p
    };

    // Oscillator: Figs. 2-4.
    let osc = load_and_run(&scenarios.join("oscillator.toml"), &[])?;
    let m = &osc.scenario.mechanism;
    let k = m
        .particles
        .first()
        .map(|p| p.offset)
        .ok_or_else(|| Failure::Input("oscillator.toml has no particle".into()))?;
    let run = Labelled {
        label: "oscillator, Δt = 0.05 s".into(),
        mechanism: m,
        trajectory: &osc.trajectory,
    };
    coordinate_figure(
        &file("oscillator_displacement.png"),
        "Damped oscillator: displacement q (paper Fig. 2)",
        "q [m]",
        vec![Series {
            label: "BEM, Δt = 0.05 s".into(),
            points: osc
                .trajectory
                .q
                .iter()
                .zip(&osc.trajectory.energy)
                .map(|(q, e)| (e.t, q[k]))
                .collect(),
            color: 0,
            dashed: false,
        }],
    )
    .map_err(fail)?;
    residual_figure(
        &file("oscillator_residual.png"),
        "Damped oscillator: energy residual (paper Fig. 3)",
        &run,
    )
    .map_err(fail)?;
    energy_comparison(
        &file("oscillator_energy.png"),
        "Damped oscillator: energy components (paper Fig. 4)",
        &[run],
    )
    .map_err(fail)?;

    // Pendulum with and without hinge friction.
    let pend = scenarios.join("pendulum.toml");
    let with = load_and_run(&pend, &[])?;
    let without = load_and_run(&pend, &["joints.hinge.friction.d=0".to_string()])?;
    let runs = [
        Labelled {
            label: "hinge friction d = 0.05 N m s/rad".into(),
            mechanism: &with.scenario.mechanism,
            trajectory: &with.trajectory,
        },
        Labelled {
            label: "no friction".into(),
            mechanism: &without.scenario.mechanism,
            trajectory: &without.trajectory,
        },
    ];
    energy_comparison(
        &file("pendulum_energy.png"),
        "Physical pendulum: energy components",
        &runs,
    )
    .map_err(fail)?;

    // Three-bar linkage without and with friction: Figs. 7/8.
    let runs = damping_runs(
        &scenarios.join("three_bar.toml"),
        &[],
        &[0.0, 3000.0],
        false,
    )?;
    let labelled = as_labelled(&runs);
    torque_comparison(
        &file("three_bar_torques.png"),
        "Three-bar linkage: input torques without and with joint friction (paper Figs. 7/8)",
        &labelled,
    )
    .map_err(fail)?;
    energy_comparison(
        &file("three_bar_energy.png"),
        "Three-bar linkage: energy balance",
        &labelled,
    )
    .map_err(fail)?;
    strobe_figure(
        &file("three_bar_strobe_d0.png"),
        "Three-bar linkage",
        &labelled[0],
        12,
    )
    .map_err(fail)?;
    strobe_figure(
        &file("three_bar_strobe_d3000.png"),
        "Three-bar linkage",
        &labelled[1],
        12,
    )
    .map_err(fail)?;

    // A friction sweep of the passive joint (the scenario's [compare] section).
    let sweep_file = scenarios.join("three_bar_sweep.toml");
    let settings = comparison_settings(&sweep_file, &[], &[], &[])?;
    let runs = run_settings(&sweep_file, &[], &settings)?;
    torque_comparison(
        &file("three_bar_sweep_torques.png"),
        "Three-bar linkage: torques for passive-joint friction d3 = 0 … 8000 N m s/rad",
        &as_labelled(&runs),
    )
    .map_err(fail)?;

    // The spatial arm without and with joint friction.
    let runs = damping_runs(
        &scenarios.join("spatial_arm.toml"),
        &[],
        &[0.0, 20.0],
        false,
    )?;
    let labelled = as_labelled(&runs);
    torque_comparison(
        &file("spatial_arm_torques.png"),
        "Spatial arm: actuator torques, joint friction d = 0 and 20 N m s/rad",
        &labelled,
    )
    .map_err(fail)?;
    energy_comparison(
        &file("spatial_arm_energy.png"),
        "Spatial arm: energy balance",
        &labelled,
    )
    .map_err(fail)?;
    strobe_figure(
        &file("spatial_arm_strobe.png"),
        "Spatial arm",
        &labelled[1],
        12,
    )
    .map_err(fail)?;

    // The heavy top: its axis seen from above, and what each form of the orthonormality
    // constraints conserves.
    let top_file = scenarios.join("heavy_top.toml");
    let columns = load_and_run(&top_file, &[])?;
    let name = columns
        .scenario
        .mechanism
        .spatial
        .first()
        .map(|b| b.name.clone())
        .ok_or_else(|| Failure::Input("heavy_top.toml has no spatial body".into()))?;
    let rows = load_and_run(
        &top_file,
        &[format!("spatial_bodies.{name}.orthonormality=\"rows\"")],
    )?;
    let runs = [("columns".to_string(), columns), ("rows".to_string(), rows)];
    let mut labelled = as_labelled(&runs);
    labelled[0].label = "10 s, Δt = 1 ms".into();
    director_trace_figure(
        &file("heavy_top_axis.png"),
        "Heavy top: its axis seen from above",
        &labelled[0],
        0,
        2,
        20,
    )
    .map_err(fail)?;
    labelled[0].label = "orthonormality of the columns, d_i·d_j = δ_ij (default)".into();
    labelled[1].label = "orthonormality of the rows, D Dᵀ = I".into();
    integrals_figure(
        &file("heavy_top_integrals.png"),
        "Heavy top: energy and angular momenta over 10⁴ steps",
        &labelled,
        0,
        2,
    )
    .map_err(fail)?;

    // A path that can be followed next to one that cannot: the servo point at link 3's
    // centre of mass, and beyond its centre of percussion.
    let three_bar = scenarios.join("three_bar.toml");
    let passive_angle = |point: f64| -> Result<Series, Failure> {
        let set = [format!("servos.com3.point=[0.0, {point}]")];
        let scn = scenario::load(&three_bar, &set).map_err(|e| Failure::Input(e.to_string()))?;
        let m = &scn.mechanism;
        let traj = match simulate(&m.system, m.q0.clone(), m.v0.clone(), scn.grid, scn.newton) {
            Ok(t) => t,
            Err(e) => *e.partial,
        };
        let k = m
            .angle("joint3")
            .ok_or_else(|| Failure::Input("three_bar.toml has no joint3".into()))?
            .coordinate;
        Ok(Series {
            label: format!("servo point {:.2} m from joint 3", point + 4.25),
            points: traj
                .q
                .iter()
                .zip(&traj.energy)
                .map(|(q, e)| (e.t, q[k].to_degrees()))
                .collect(),
            color: if point < 1.43 { 0 } else { 1 },
            dashed: false,
        })
    };
    coordinate_figure(
        &file("three_bar_diverging.png"),
        "Three-bar: passive joint angle, servo point inside and beyond the CoP",
        "Θ3 [deg]",
        vec![passive_angle(0.0)?, passive_angle(1.5)?],
    )
    .map_err(fail)?;

    // Torque limits that bite: limited against unlimited.
    let limited_file = scenarios.join("three_bar_limited.toml");
    let mut runs = damping_runs(&limited_file, &[], &[3000.0], false)?;
    runs[0].0.push_str(", limited");
    let mut free = damping_runs(&limited_file, &[], &[3000.0], true)?;
    free[0].0.push_str(", no limits");
    runs.extend(free);
    let labelled = as_labelled(&runs);
    torque_comparison(
        &file("three_bar_limited_torques.png"),
        "Three-bar linkage with torque limits |τ1| ≤ 8000, |τ2| ≤ 5000 N m",
        &labelled,
    )
    .map_err(fail)?;
    servo_error_figure(
        &file("three_bar_limited_servo_error.png"),
        "Three-bar linkage with torque limits: servo error",
        &labelled,
    )
    .map_err(fail)?;
    Ok(written)
}

/// What a failed servo run means, from the internal dynamics at the start and at the last
/// state reached: unstable internal dynamics, a singular servo/actuator coupling (with the
/// actuated joints that are nearly straight or folded), or else the workspace; and where to
/// look further.
fn servo_failure_hint(scn: &Scenario, partial: &Trajectory) -> String {
    let m = &scn.mechanism;
    let analyse = |q: &[f64], v: &[f64], t: f64| {
        crate::analysis::internal::internal_dynamics(&m.system, q, v, t, scn.grid.dt, scn.newton)
            .ok()
    };
    let start = analyse(&m.q0, &m.v0, scn.grid.start);
    // The latest state (of the last few) from which the analysis's own step still converges.
    let (last, last_t, last_q) = (0..partial.len().min(6))
        .map(|back| partial.len() - 1 - back)
        .find_map(|n| {
            let t = partial.energy[n].t;
            analyse(&partial.q[n], &partial.v[n], t).map(|id| (Some(id), t, partial.q[n].clone()))
        })
        .unwrap_or((None, scn.grid.start, m.q0.clone()));
    let check = format!(
        "run `servodyn check {}` (with the same --set options) for the analysis",
        scn.file
    );
    if let Some(id) = start
        .as_ref()
        .filter(|id| id.verdict == crate::analysis::internal::Verdict::Unstable)
    {
        return format!(
            "\nthe internal dynamics of this servo problem are unstable (growth rate {:+.3} 1/s at the start): what the servo constraints leave free diverges, e.g. a servo point beyond the passive link's centre of percussion; {check}",
            id.growth_rate
        );
    }
    let coupling = last.as_ref().map_or(f64::NAN, |id| id.coupling);
    if coupling < 1e-2 {
        let q = &last_q;
        let bent: Vec<String> = m
            .angles
            .iter()
            .filter_map(|joint| {
                let theta = q[joint.coordinate];
                let off = theta.sin().abs().asin().to_degrees();
                (off < 10.0).then(|| format!("`{}` at {:.1}°", joint.joint, theta.to_degrees()))
            })
            .collect();
        let which = if bent.is_empty() {
            String::new()
        } else {
            format!(
                " (joints nearly straight or folded: {}; links in line: the servo point is reaching the edge of the workspace)",
                bent.join(", ")
            )
        };
        return format!(
            "\nat t = {last_t:.4} s the actuators hardly move the servo point any more (servo/actuator coupling {coupling:.1e}, a singular configuration){which}; {check}"
        );
    }
    if let Some(id) = last
        .as_ref()
        .filter(|id| id.verdict == crate::analysis::internal::Verdict::Unstable)
    {
        return format!(
            "\nat t = {last_t:.4} s the internal dynamics have become unstable (growth rate {:+.3} 1/s): the mechanism is being pulled out of shape, e.g. the servo point is leaving the workspace; {check}",
            id.growth_rate
        );
    }
    format!(
        "\nthe servo path may leave the mechanism's workspace or drive it into a singular configuration (check the path's points and times); {check}"
    )
}

/// The lines of `servodyn check`: the model, the consistent start, the internal dynamics of
/// the servo problem and a verdict.
pub fn check_lines(scn: &Scenario) -> Result<Vec<String>, Failure> {
    let m = &scn.mechanism;
    let sys = &m.system;
    let mut out = model_lines(scn);
    let (n, c) = (sys.dim(), sys.constraint_count());
    out.push(format!(
        "freedom    {} degrees of freedom (coordinates − constraints); {} servo equations, {} actuators",
        n - c,
        sys.servo_count(),
        sys.actuators.len()
    ));
    if sys.servos.is_empty() {
        out.push("verdict    no servo constraints: a forward simulation, nothing to follow".into());
        return Ok(out);
    }
    let id = crate::analysis::internal::internal_dynamics(
        sys,
        &m.q0,
        &m.v0,
        scn.grid.start,
        scn.grid.dt,
        scn.newton,
    )
    .map_err(|e| Failure::Run(format!("{}: the first step fails: {e}", scn.file)))?;
    out.push(format!(
        "internal   {} internal states (what the servo constraints leave free)",
        id.dimension
    ));
    for (re, im) in &id.multipliers {
        let r = (re * re + im * im).sqrt();
        out.push(format!(
            "           multiplier |μ| = {r:.9}, arg μ = {:.5} rad, rate ln|μ|/Δt = {:+.4} 1/s",
            im.atan2(*re),
            r.ln() / scn.grid.dt
        ));
    }
    let horizon = scn.grid.steps as f64 * scn.grid.dt;
    out.push(format!(
        "growth     {:+.4} 1/s: a deviation is multiplied by e^(rate·T) = {:.3e} over the run's {horizon} s",
        id.growth_rate,
        (id.growth_rate * horizon).exp()
    ));
    out.push(format!(
        "coupling   smallest/largest singular value of the servo/actuator coupling = {:.3e}{}",
        id.coupling,
        if id.coupling < 1e-6 {
            " (singular: some actuator combination does not move the servo point)"
        } else {
            ""
        }
    ));
    // Planar chains with a passive joint carrying the servo point's body: its stable range.
    for sv in &scn.spec.servos {
        let Some(body_name) = &sv.body else { continue };
        let Some(body) = m.body(body_name) else {
            continue;
        };
        let point = sv.point.clone().unwrap_or(vec![0.0, 0.0]);
        for j in scn.spec.joints.iter().filter(|j| &j.child == body_name) {
            let passive = m
                .angle(&j.name)
                .is_some_and(|a| !sys.actuators.iter().any(|x| x.coordinate == a.coordinate));
            let xj = nalgebra::Vector2::new(j.child_point[0], j.child_point[1]);
            let rc = xj.norm();
            if !passive || rc == 0.0 || point.len() != 2 {
                continue;
            }
            let inertia = body.euler[0] + body.euler[1];
            let cop = (inertia + body.mass * rc * rc) / (body.mass * rc);
            let towards = -xj / rc;
            let xp = nalgebra::Vector2::new(point[0], point[1]);
            let along = (xp - xj).dot(&towards);
            let off = ((xp - xj) - towards * along).norm();
            out.push(format!(
                "passive    joint `{}` carries `{body_name}` freely: servo points on the line from the joint through the centre of mass are stable from the joint up to the centre of percussion, {cop:.4} m from the joint",
                j.name
            ));
            out.push(format!(
                "           the servo point of `{}` sits {along:.4} m along that line{} — {}",
                sv.name,
                if off > 1e-9 { format!(" and {off:.4} m off it") } else { String::new() },
                if along < cop { "inside the stable range" } else { "beyond the centre of percussion: the internal dynamics are unstable (non-minimum phase)" }
            ));
        }
    }
    let words = match id.verdict {
        crate::analysis::internal::Verdict::Stable => "stable: deviations of the free motion decay; the path can be followed".to_string(),
        crate::analysis::internal::Verdict::Marginal => "marginally stable: the free motion oscillates without decay (no damping); the path can be followed, deviations persist".to_string(),
        crate::analysis::internal::Verdict::Unstable => format!(
            "unstable: the free motion grows by e^({:.3} t); following the path forward in time fails once deviations grow (try a servo point nearer the passive joint, more friction, or a shorter manoeuvre)",
            id.growth_rate
        ),
    };
    out.push(format!("verdict    {words}"));
    Ok(out)
}

/// `servodyn check`.
pub fn check(path: &Path, set: &[String]) -> Result<(), Failure> {
    let scn = scenario::load(path, set).map_err(|e| Failure::Input(e.to_string()))?;
    for line in check_lines(&scn)? {
        println!("{line}");
    }
    Ok(())
}
