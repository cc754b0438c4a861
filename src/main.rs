//! The `servodyn` command.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use servodyn::output::{energy_table, states_table, write_files};
use servodyn::scenario::{self, Scenario};
use servodyn::simulate::{Trajectory, simulate};

/// Exit code for an invalid scenario file or `--set` override.
const EXIT_SCENARIO: u8 = 3;
/// Exit code for a run that failed (Newton did not converge).
const EXIT_RUN: u8 = 4;
/// Exit code for results that could not be written.
const EXIT_OUTPUT: u8 = 5;

#[derive(Parser)]
#[command(
    name = "servodyn",
    version,
    about = "Energy-consistent multibody dynamics with joint friction (BEM scheme, rotationless formulation)",
    long_about = "servodyn integrates planar multibody systems in the rotationless (director) \
formulation with the BEM scheme of Uhlar & Betsch: mid-point rule, discrete gradients and \
discrete constraint Jacobians, so that the energy balance H_{n+1} - H_n + ΔD - ΔW = 0 holds at \
every step to round-off. Joint angles are augmented coordinates on which viscous joint friction \
and torques act.\n\n\
A scenario file (TOML, see trajectories/README.md) describes the mechanism, its initial state \
and the time step.",
    after_help = "Examples:\n  servodyn run trajectories/pendulum.toml --out out/pendulum\n  \
servodyn run trajectories/pendulum.toml --out out/free --set joints.hinge.friction.d=0\n\n\
Exit codes: 0 success, 2 usage error, 3 invalid scenario or override, 4 the run failed \
(Newton did not converge; the message gives step, time and residual), 5 results could not be written."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write states.csv and energy.csv.
    #[command(
        long_about = "Simulate a scenario and write DIR/states.csv (t, every augmented joint \
angle [rad], every body's centre of mass [m], every particle coordinate [m]) and DIR/energy.csv \
(t, kinetic, potential, hamiltonian, accumulated dissipated energy, accumulated input work, and \
the residual of the step ending at t) [J]. Prints a summary of the run. Files are written only \
when the run succeeds, each through a temporary file that is renamed into place."
    )]
    Run {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Output directory (created if needed).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Override a scenario key, TOML dotted path; entries of arrays are selected by name,
        /// e.g. `--set joints.hinge.friction.d=0` or `--set time.dt=0.01`. Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run { scenario, out, set } => run(scenario, out, set),
    }
}

fn run(path: PathBuf, out: PathBuf, set: Vec<String>) -> ExitCode {
    let scn = match scenario::load(&path, &set) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_SCENARIO);
        }
    };
    let m = &scn.mechanism;
    let traj = match simulate(&m.system, m.q0.clone(), m.v0.clone(), scn.grid, scn.newton) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {}: {}", scn.file, e.error);
            eprintln!("no results were written");
            return ExitCode::from(EXIT_RUN);
        }
    };
    let files = [
        ("states.csv", states_table(m, &traj).to_csv()),
        ("energy.csv", energy_table(&traj).to_csv()),
    ];
    let mut rendered = Vec::new();
    for (name, bytes) in files {
        match bytes {
            Ok(b) => rendered.push((name, b)),
            Err(e) => {
                eprintln!("error: cannot render {name}: {e}");
                return ExitCode::from(EXIT_OUTPUT);
            }
        }
    }
    if let Err(e) = write_files(&out, &rendered) {
        eprintln!("error: cannot write results to {}: {e}", out.display());
        return ExitCode::from(EXIT_OUTPUT);
    }
    print_summary(&scn, &traj);
    println!("wrote {}/states.csv and energy.csv", out.display());
    ExitCode::SUCCESS
}

fn print_summary(scn: &Scenario, traj: &Trajectory) {
    let steps = traj.len() - 1;
    let iters = &traj.iterations[1..];
    let mean = iters.iter().sum::<usize>() as f64 / steps.max(1) as f64;
    let max = iters.iter().copied().max().unwrap_or(0);
    let e = traj.energy_scale();
    let last = traj.energy.last().expect("a run has a first state");
    let m = &scn.mechanism;
    println!("scenario   {}", scn.file);
    if let Some(d) = &scn.spec.description {
        println!("           {d}");
    }
    println!(
        "model      {} bodies, {} particles, {} augmented angles; {} coordinates, {} constraints",
        m.bodies.len(),
        m.particles.len(),
        m.angles.len(),
        m.system.dim(),
        m.system.constraint_count()
    );
    println!(
        "steps      {steps} × Δt = {} s, t = {} … {} s",
        scn.grid.dt, scn.grid.start, last.t
    );
    println!("newton     {mean:.2} iterations per step on average, {max} at most");
    println!(
        "energy     max |R_n| = {:.3e} J ({:.3e} of E = max(T + |V|) = {:.6e} J)",
        traj.max_abs_residual(),
        traj.max_abs_residual() / e.max(f64::MIN_POSITIVE),
        e
    );
    println!(
        "constraint max |Φ| = {:.3e}",
        traj.max_constraint_violation()
    );
    println!(
        "final      H = {:.9e} J, A_D = {:.9e} J, W = {:.9e} J (H_0 = {:.9e} J)",
        last.hamiltonian(),
        last.dissipated,
        last.input_work,
        traj.energy[0].hamiltonian()
    );
}
