//! `servodyn run`.

use std::path::Path;

use servodyn::study::text::model_lines;
use std::sync::atomic::{AtomicBool, Ordering};

use servodyn::study::{Failure, check_memory, memory_estimate, run_interruptible};

use crate::out::{OutputOptions, Progress, load, publish, stage, write};

/// `servodyn run`. A run that fails part-way writes what it computed, flagged as partial in
/// `PARTIAL.txt` and in the summary, and still exits with the run's failure.
pub fn run(
    path: &Path,
    out: &Path,
    set: &[String],
    limits: &[String],
    opts: OutputOptions,
) -> Result<(), Failure> {
    let scenario = load(path, set, limits)?;
    check_memory(memory_estimate(&scenario), "the run")?;
    let staged = stage(out, opts)?;
    let bar = Progress::new(
        scenario.grid.steps,
        "{bar:40} step {pos}/{len}, {elapsed}, about {eta} to go",
        opts.quiet,
    );
    // SIGINT and SIGTERM stop the run after the step in progress; what it computed is written
    // and published with PARTIAL.txt, as for a failure.
    static STOP: AtomicBool = AtomicBool::new(false);
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    let (done, failure) = run_interruptible(scenario, &mut |n| bar.set(n), &|| {
        STOP.load(Ordering::SeqCst)
    });
    bar.finish();
    // The internal-dynamics series is computed once, for the files and the summary.
    let internal = done.internal_dynamics();
    let mut files = done.files(internal.as_deref())?;
    if let Some(msg) = &failure {
        files.push((
            "PARTIAL.txt".to_string(),
            format!("partial results: the run stopped early\n{msg}\n").into_bytes(),
        ));
    }
    write(staged.dir(), &files)?;
    publish(staged)?;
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
