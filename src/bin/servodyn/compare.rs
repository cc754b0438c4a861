//! `servodyn compare`: one run per setting, figures and a summary table.

use std::path::Path;

use rayon::prelude::*;
use servodyn::output::figures::{
    energy_comparison, servo_error_figure, strobe_figure, torque_comparison,
};
use servodyn::scenario::Scenario;
use servodyn::study::settings::{Setting, Sweep, TorqueLimit, comparison_settings};
use servodyn::study::text::{model_lines, summary_table};
use servodyn::study::{Completed, Failure, check_memory, labelled, memory_estimate, run_observed};

use crate::out::{OutputOptions, Progress, load, publish, stage, write};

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

/// The settings of the comparison, each with its scenario built once; with torque limits,
/// each setting also without them.
fn build_settings(
    base: &Scenario,
    opts: &CompareOptions,
    quiet: bool,
) -> Result<(Vec<Setting>, Vec<Scenario>), Failure> {
    let sweeps: Vec<Sweep> = opts
        .sweeps
        .iter()
        .map(|s| Sweep::parse(s))
        .collect::<Result<_, _>>()?;
    let limits: Vec<TorqueLimit> = opts
        .limits
        .iter()
        .map(|l| TorqueLimit::parse(l))
        .collect::<Result<_, _>>()?;
    let mut settings = comparison_settings(base, &opts.damping, &sweeps)?;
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
                unlimited: true,
                ..s.clone()
            })
            .collect();
        settings
            .iter_mut()
            .for_each(|s| s.label.push_str(", limited"));
        settings.extend(twins);
    }
    // Before anything is built: the results of all settings must fit into memory.
    let total = memory_estimate(base) * settings.len() as u64;
    check_memory(
        total,
        &format!("the comparison of {} settings", settings.len()),
    )?;
    if settings.len() > 100 && !quiet {
        eprintln!(
            "compare: {} settings, about {} MiB of results",
            settings.len(),
            total >> 20
        );
    }
    let scenarios = settings
        .par_iter()
        .map(|s| {
            let mut scenario = s.build(base)?;
            if !s.unlimited {
                TorqueLimit::apply_all(&limits, &mut scenario.mechanism)?;
            }
            Ok(scenario)
        })
        .collect::<Result<Vec<_>, Failure>>()?;
    Ok((settings, scenarios))
}

/// A setting's run: its label, the run (up to the failure, if it failed) and the failure.
type Outcome = (String, Completed, Option<String>);

/// Runs the settings in parallel on the current rayon pool, with a progress bar on long
/// comparisons; the results keep the order of the settings, and a failed setting keeps its
/// run up to the failure.
fn run_all(settings: &[Setting], scenarios: Vec<Scenario>, quiet: bool) -> Vec<Outcome> {
    let bar = Progress::new(
        settings.len(),
        "{bar:40} {pos}/{len} settings, {elapsed} ({msg})",
        quiet || settings.len() < 4,
    );
    let outcomes = scenarios
        .into_par_iter()
        .zip(settings)
        .map(|(scenario, s)| {
            let (done, failure) = run_observed(scenario, &mut |_| {});
            bar.step(s.label.clone());
            (s.label.clone(), done, failure)
        })
        .collect();
    bar.finish();
    outcomes
}

/// A setting's status in the summary: `ok`, or where it failed.
fn status((_, done, failure): &Outcome) -> String {
    match failure {
        None => "ok".into(),
        Some(_) => format!(
            "failed after t = {} s",
            done.trajectory.energy.last().map_or(0.0, |e| e.t)
        ),
    }
}

/// Writes every setting's directory (with PARTIAL.txt where it failed) and summary.csv
/// into `dir`, and the figures of the settings that finished; returns those settings' runs
/// and the summary table as text.
fn write_outcomes(
    dir: &Path,
    name: &str,
    settings: &[Setting],
    outcomes: Vec<Outcome>,
) -> Result<(Vec<(String, Completed)>, String), Failure> {
    let statuses: Vec<String> = outcomes.iter().map(status).collect();
    let mut runs = Vec::new();
    for (s, (label, done, failure)) in settings.iter().zip(outcomes) {
        let mut files = done.files(done.internal_dynamics().as_deref())?;
        if let Some(msg) = &failure {
            let text = format!("partial results: the run stopped early\n{msg}\n");
            files.push(("PARTIAL.txt".to_string(), text.into_bytes()));
        }
        write(&dir.join(&s.dir), &files)?;
        runs.push((label, done));
    }
    let (text, csv) = summary_table(&runs, &statuses);
    write(dir, &[("summary.csv".to_string(), csv)])?;
    let (mut drawn, mut dirs) = (Vec::new(), Vec::new());
    for ((run, st), s) in runs.into_iter().zip(&statuses).zip(settings) {
        if st == "ok" {
            drawn.push(run);
            dirs.push(s.dir.clone());
        }
    }
    if !drawn.is_empty() {
        draw_comparison(dir, name, &drawn, &dirs)?;
    }
    Ok((drawn, text))
}

/// `servodyn compare`: one run per setting, figures and a summary table; with torque limits,
/// each setting also without them. A failed setting keeps its results up to the failure,
/// flagged in its directory and in summary.csv, and the command then exits with code 4.
pub fn compare(
    path: &Path,
    out: &Path,
    opts: &CompareOptions,
    output: OutputOptions,
) -> Result<(), Failure> {
    let base = load(path, &opts.set, &opts.limits)?;
    // --jobs threads for the builds, the runs and the figures, at most one per core.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if opts.jobs > cores && !output.quiet {
        eprintln!(
            "warning: --jobs {} is more than the {cores} cores here; using {cores}",
            opts.jobs
        );
    }
    let jobs = if opts.jobs == 0 {
        cores
    } else {
        opts.jobs.min(cores)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| Failure::Run(format!("cannot start {jobs} worker threads: {e}")))?;
    let (settings, scenarios) = pool.install(|| build_settings(&base, opts, output.quiet))?;
    let staged = stage(out, output)?;
    let outcomes = pool.install(|| run_all(&settings, scenarios, output.quiet));
    let failed: Vec<String> = outcomes
        .iter()
        .filter_map(|(label, _, f)| f.as_ref().map(|m| format!("setting `{label}`: {m}")))
        .collect();
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = staged.dir().to_path_buf();
    let (drawn, text) = pool.install(|| write_outcomes(&dir, &name, &settings, outcomes))?;
    publish(staged)?;
    if !output.quiet {
        if let Some((_, first)) = drawn.first() {
            for line in model_lines(&first.scenario) {
                println!("{line}");
            }
        }
        print!("{text}");
        let limited = settings.iter().any(|s| s.unlimited);
        println!(
            "wrote      {}/summary.csv, torques.png, energy.png, strobe_*.png{} and one directory per setting",
            out.display(),
            if limited { ", servo_error.png" } else { "" }
        );
    }
    if failed.is_empty() {
        return Ok(());
    }
    Err(Failure::Run(format!(
        "{} of {} settings failed (their results up to the failure are in {}, flagged by PARTIAL.txt and in summary.csv):\n{}",
        failed.len(),
        settings.len(),
        out.display(),
        failed.join("\n")
    )))
}

/// torques.png, energy.png and one strobe_<setting>.png per run.
fn draw_comparison(
    out: &Path,
    name: &str,
    runs: &[(String, Completed)],
    settings: &[String],
) -> Result<(), Failure> {
    type Job<'a> = Box<dyn Fn() -> Result<(), String> + Send + Sync + 'a>;
    let labelled = labelled(runs);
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
