//! `servodyn bench`: time per step of the BEM scheme on scalable and servo problems.
//!
//! The scalable problem is a planar pendulum chain of N uniform bars (1 m, 1 kg, 0.05 m wide)
//! joined at their ends, the first hinged to the ground at the origin, under gravity, without
//! friction; it starts at rest, straight, at 45° from the downward vertical, and runs 1000
//! steps of Δt = 1e-3 s (or as many as asked). Each size runs in a fresh process so that its peak memory (VmHWM)
//! is its own.

use std::path::Path;
use std::time::Instant;

use crate::math::linalg::SolverKind;
use crate::scenario;
use crate::scheme::simulate::{Sink, Trajectory, simulate_streamed};
use crate::study::Failure;

/// The scenario text of an N-link chain.
pub fn chain_scenario(links: usize, steps: usize, dt: f64) -> String {
    let mut t = format!(
        "description = \"{links}-link pendulum chain\"\ngravity = [0.0, -9.81]\n[time]\ndt = {dt:?}\nend = {:?}\n",
        dt * steps as f64
    );
    for k in 1..=links {
        t.push_str(&format!(
            "[[bodies]]\nname = \"b{k}\"\nmass = 1.0\nbar = {{ length = 1.0, width = 0.05 }}\n"
        ));
    }
    for k in 1..=links {
        let (parent, parent_point, angle) = if k == 1 {
            ("ground".to_string(), "[0.0, 0.0]", 45.0)
        } else {
            (format!("b{}", k - 1), "[0.0, 0.5]", 0.0)
        };
        let reference = if k == 1 { "[0.0, -1.0]" } else { "[0.0, 1.0]" };
        t.push_str(&format!(
            "[[joints]]\nname = \"j{k}\"\nparent = \"{parent}\"\nparent_point = {parent_point}\nchild = \"b{k}\"\nchild_point = [0.0, -0.5]\nparent_reference = {reference}\nchild_reference = [0.0, 1.0]\nangle_deg = {angle:?}\n"
        ));
    }
    t
}

/// One measured case.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRow {
    /// What was timed.
    pub case: String,
    /// Unknowns of the step (coordinates, multipliers, torques).
    pub unknowns: usize,
    /// Steps timed.
    pub steps: usize,
    /// Wall time per step \[µs\], best of the repeats.
    pub micros_per_step: f64,
    /// Mean Newton iterations per step.
    pub iterations_per_step: f64,
    /// Mean matrix factorisations per step.
    pub factorisations_per_step: f64,
    /// The factorisation used (dense or sparse).
    pub solver: String,
}

fn solver_name(kind: SolverKind) -> &'static str {
    match kind {
        SolverKind::Dense => "dense",
        SolverKind::Sparse | SolverKind::Auto => "sparse",
    }
}

/// Runs one scenario text and times its steps (the best of `repeat` runs).
pub fn time_scenario(
    case: &str,
    text: &str,
    file: &str,
    kind: SolverKind,
    repeat: usize,
) -> Result<BenchRow, Failure> {
    let mut scn = scenario::from_str(text, file, &[]).map_err(|e| Failure::Input(e.to_string()))?;
    scn.newton.solver = kind;
    let m = &scn.mechanism;
    let unknowns = m.system.dim() + m.system.constraint_count() + m.system.actuators.len();
    let mut best = f64::INFINITY;
    let (mut iterations, mut factorisations) = (0.0, 0.0);
    for _ in 0..repeat.max(1) {
        let mut counts = Counts::default();
        let start = Instant::now();
        simulate_streamed(
            &m.system,
            (m.q0.clone(), m.v0.clone()),
            scn.grid,
            scn.newton,
            &mut |_| {},
            &|| false,
            Some(&mut counts),
        )
        .map_err(|e| Failure::Run(format!("{case}: {}", e.error)))?;
        let elapsed = start.elapsed().as_secs_f64();
        best = best.min(elapsed);
        iterations = counts.iterations as f64 / scn.grid.steps as f64;
        factorisations = counts.factorisations as f64 / scn.grid.steps as f64;
    }
    Ok(BenchRow {
        case: case.to_string(),
        unknowns,
        steps: scn.grid.steps,
        micros_per_step: best * 1e6 / scn.grid.steps as f64,
        iterations_per_step: iterations,
        factorisations_per_step: factorisations,
        solver: solver_name(kind).to_string(),
    })
}

/// The Newton iterations and factorisations of a run streamed past (nothing else is kept, so
/// the peak memory is the stepper's).
#[derive(Debug, Default)]
struct Counts {
    iterations: usize,
    factorisations: usize,
}

impl Sink for Counts {
    fn take(&mut self, part: &Trajectory, new: usize) -> bool {
        self.iterations += part.iterations[new..].iter().sum::<usize>();
        self.factorisations += part.factorisations[new..].iter().sum::<usize>();
        true
    }
}

/// Peak resident memory of this process \[MiB\], from /proc (Linux); `None` elsewhere.
pub fn peak_memory_mib() -> Option<f64> {
    crate::study::peak_memory().map(|b| b as f64 / (1u64 << 20) as f64)
}

/// One case as printed by a child process: the row's fields separated by tabs.
pub fn format_row(row: &BenchRow, memory: Option<f64>) -> String {
    format!(
        "{}\t{}\t{}\t{:.2}\t{:.2}\t{:.2}\t{}\t{}",
        row.case,
        row.unknowns,
        row.steps,
        row.micros_per_step,
        row.iterations_per_step,
        row.factorisations_per_step,
        row.solver,
        memory.map_or("-".into(), |m| format!("{m:.1}"))
    )
}

/// The chain case of `links` links, or the servo problem of a scenario file.
pub fn one_case(
    links: Option<usize>,
    steps: usize,
    servo: Option<&Path>,
    kind: SolverKind,
) -> Result<String, Failure> {
    let row = match (links, servo) {
        (Some(n), _) => time_scenario(
            &format!("chain N = {n}"),
            &chain_scenario(n, steps, 1e-3),
            "chain",
            kind,
            // The best of several runs: these shared machines vary by ±30% from run to run;
            // long horizons (for the memory against steps) once.
            match (n, steps) {
                (_, 1001..) => 1,
                (..=30, _) => 5,
                _ => 3,
            },
        )?,
        (None, Some(path)) => {
            let text = crate::scenario::read_input(path)
                .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", path.display())))?;
            time_scenario(
                &format!("servo {}", path.display()),
                &text,
                &path.display().to_string(),
                kind,
                20,
            )?
        }
        (None, None) => return Err(Failure::Input("bench: nothing to time".into())),
    };
    Ok(format_row(&row, peak_memory_mib()))
}
