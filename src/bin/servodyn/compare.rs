//! `servodyn compare`: one run per setting, figures and a summary table.

use std::path::Path;

use rayon::prelude::*;
use servodyn::output::figures::{
    energy_comparison, servo_error_figure, strobe_figure, torque_comparison,
};
use servodyn::scenario::Scenario;
use servodyn::study::settings::{Setting, Sweep, TorqueLimit, comparison_settings};
use servodyn::study::text::{model_lines, summary_table};
use servodyn::study::{Completed, Failure, labelled, render, run_scenario};

use crate::out::{OutputOptions, Progress, check_output_dir, load, write};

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

/// Runs the settings in parallel on the current rayon pool, with a progress bar on long
/// comparisons; the results keep the order of the settings.
fn run_all(
    settings: &[Setting],
    scenarios: Vec<Scenario>,
    quiet: bool,
) -> Result<Vec<(String, Completed)>, Failure> {
    let bar = Progress::new(
        settings.len(),
        "{bar:40} {pos}/{len} settings, {elapsed} ({msg})",
        quiet || settings.len() < 4,
    );
    let results: Vec<Result<(String, Completed), Failure>> = scenarios
        .into_par_iter()
        .zip(settings)
        .map(|(scenario, s)| {
            let done = run_scenario(scenario).map_err(|e| match e {
                Failure::Run(m) => Failure::Run(format!("setting `{}`: {m}", s.label)),
                other => other,
            });
            bar.step(s.label.clone());
            done.map(|c| (s.label.clone(), c))
        })
        .collect();
    bar.finish();
    results.into_iter().collect()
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
    let base = load(path, &opts.set, &opts.limits)?;
    // --jobs threads for the builds, the runs and the figures.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| Failure::Run(format!("cannot start {} worker threads: {e}", opts.jobs)))?;
    let (settings, scenarios) = pool.install(|| build_settings(&base, opts))?;
    let runs = pool.install(|| run_all(&settings, scenarios, output.quiet))?;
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
    let limited = settings.iter().any(|s| s.unlimited);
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
