//! The dense and the sparse factorisation give the same trajectories on every shipped
//! scenario, and the sparse path (with its reused chord factorisations) keeps the energy
//! balance of a long chain at round-off.

mod common;

use common::*;
use servodyn::bench::chain_scenario;
use servodyn::linalg::SolverKind;

/// The run of a shipped scenario, cut to its first 1250 steps: round-off differences of two
/// factorisations grow like a phase error, quadratically in time on the fast heavy top
/// (3.8e-13 after 10³ steps, 2.2e-11 after 10⁴), so only equal horizons compare fairly.
fn with_solver(name: &str, kind: SolverKind, reuse: bool) -> servodyn::simulate::Trajectory {
    let full = shipped(name, &[]);
    let horizon = if full.grid.steps > 1250 {
        format!("time.end={}", full.grid.start + 1000.0 * full.grid.dt)
    } else {
        format!("time.end={}", full.spec.time.end)
    };
    let mut s = shipped(name, &[&horizon]);
    s.newton.solver = kind;
    s.newton.reuse_across_steps = reuse;
    run(&s)
}

#[test]
fn dense_and_sparse_agree_on_every_shipped_scenario() {
    let mut names: Vec<String> = std::fs::read_dir(manifest_path("trajectories"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 5, "{names:?}");
    for name in &names {
        // The same iterations on both paths: only the factorisation differs.
        let (d, s) = (
            with_solver(name, SolverKind::Dense, false),
            with_solver(name, SolverKind::Sparse, false),
        );
        assert_eq!(d.len(), s.len());
        let scale = d.q.iter().flatten().fold(1.0_f64, |m, x| m.max(x.abs()));
        let dq =
            d.q.iter()
                .flatten()
                .zip(s.q.iter().flatten())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        let tscale = d
            .torques
            .iter()
            .flatten()
            .fold(1.0_f64, |m, x| m.max(x.abs()));
        let dt = d
            .torques
            .iter()
            .flatten()
            .zip(s.torques.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{name}: max |Δq| / max |q| = {:.1e}, max |Δτ| / max |τ| = {:.1e}",
            dq / scale,
            dt / tscale
        );
        assert!(dq <= 1e-12 * scale, "{name}: states differ by {dq}");
        assert!(dt <= 1e-10 * tscale, "{name}: torques differ by {dt}");
        // Reusing factorisations across steps converges to the same tolerance, so the runs
        // differ by what the tolerance leaves free, amplified by the dynamics (most on the
        // fast heavy top: 1e-10 after 10³ steps).
        let r = with_solver(name, SolverKind::Sparse, true);
        let dr =
            d.q.iter()
                .flatten()
                .zip(r.q.iter().flatten())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        eprintln!(
            "{name}: with reuse across steps max |Δq| / max |q| = {:.1e}",
            dr / scale
        );
        assert!(
            dr <= 1e-9 * scale,
            "{name}: reuse changes the states by {dr}"
        );
    }
}

#[test]
fn a_long_chain_on_the_sparse_path_conserves_energy() {
    let s = from_text(&chain_scenario(30, 2000, 1e-3));
    assert_eq!(s.newton.solver, SolverKind::Auto);
    let traj = run(&s);
    let e = traj.energy_scale();
    let drift = traj.max_hamiltonian_drift();
    eprintln!(
        "30-link chain: max |R_n| / E = {:.2e}, max |H − H0| / E = {:.2e}",
        traj.max_abs_residual() / e,
        drift / e
    );
    assert!(traj.max_abs_residual() <= 1e-12 * e);
    assert!(drift <= 1e-10 * e);
    assert!(traj.max_constraint_violation() <= 1e-10);
    let factorisations: usize = traj.factorisations.iter().sum();
    assert!(
        factorisations < traj.len(),
        "the sparse path reuses factorisations ({factorisations} for {} steps)",
        traj.len()
    );
}
