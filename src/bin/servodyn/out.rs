//! What the commands share: output directories, writing files, the progress bar, loading a
//! scenario with torque limits.

use std::path::Path;

use servodyn::output::tables::write_files;
use servodyn::scenario::{self, Scenario};
use servodyn::study::Failure;
use servodyn::study::settings::TorqueLimit;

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

/// Writes files (name, bytes) into `dir`, each atomically.
pub fn write(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<(), Failure> {
    let refs: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    write_files(dir, &refs)
        .map_err(|e| Failure::Output(format!("cannot write results to {}: {e}", dir.display())))
}

/// Loads a scenario with `--set` overrides and applies `--torque-limit` arguments to its
/// actuators.
pub fn load(path: &Path, set: &[String], limits: &[String]) -> Result<Scenario, Failure> {
    let limits: Vec<TorqueLimit> = limits
        .iter()
        .map(|l| TorqueLimit::parse(l))
        .collect::<Result<_, _>>()?;
    let mut scenario = scenario::load(path, set)?;
    TorqueLimit::apply_all(&limits, &mut scenario.mechanism)?;
    Ok(scenario)
}

/// A progress bar that appears once `started` is more than a second ago (unless quiet).
pub struct Progress {
    bar: indicatif::ProgressBar,
    started: std::time::Instant,
    quiet: bool,
}

impl Progress {
    /// A hidden bar of `len` units drawn with `template`.
    pub fn new(len: usize, template: &str, quiet: bool) -> Self {
        let bar = indicatif::ProgressBar::hidden();
        bar.set_length(len as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Self {
            bar,
            started: std::time::Instant::now(),
            quiet,
        }
    }

    /// Moves the bar to `n`, showing it on long runs.
    pub fn set(&self, n: usize) {
        if self.bar.is_hidden() && !self.quiet && self.started.elapsed().as_secs_f64() > 1.0 {
            self.bar
                .set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        self.bar.set_position(n as u64);
    }

    /// Advances the bar by one and shows `message`.
    pub fn step(&self, message: String) {
        self.set(self.bar.position() as usize + 1);
        self.bar.set_message(message);
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
