//! The damped oscillator of the paper's Sec. 2: the BEM run against the closed-form solution
//! of the mid-point recurrence (5), second-order convergence to the exact solution, and the
//! energy balance (6) with the exact dissipation (13).

mod common;

use common::*;

const M: f64 = 5.0;
const C: f64 = 50.0;
const D: f64 = 1.5;
const Q0: f64 = 1.0;

/// q_n of the recurrence x_{n+1} = S x_n, S = A⁻¹B from eqs. (2)-(4), in closed form:
/// with the eigenvalues μ = r e^{±iθ} of S, Sⁿ = r^{n−1} [sin(nθ)/sin θ S − r sin((n−1)θ)/sin θ I].
fn recurrence_closed_form(dt: f64, n: usize, q0: f64, v0: f64) -> f64 {
    // A x_{n+1} = B x_n with A = [[1, −Δt/2], [Δt c/2, m + Δt d/2]], B = [[1, Δt/2], [−Δt c/2, m − Δt d/2]].
    let a = [[1.0, -dt / 2.0], [dt * C / 2.0, M + dt * D / 2.0]];
    let b = [[1.0, dt / 2.0], [-dt * C / 2.0, M - dt * D / 2.0]];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let ai = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    let mut s = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            s[i][j] = ai[i][0] * b[0][j] + ai[i][1] * b[1][j];
        }
    }
    let trace = s[0][0] + s[1][1];
    let dets = s[0][0] * s[1][1] - s[0][1] * s[1][0];
    let r = dets.sqrt();
    let theta = (trace / (2.0 * r)).acos();
    let nf = n as f64;
    let alpha = r.powf(nf - 1.0) * (nf * theta).sin() / theta.sin();
    let beta = r.powf(nf) * ((nf - 1.0) * theta).sin() / theta.sin();
    alpha * (s[0][0] * q0 + s[0][1] * v0) - beta * q0
}

/// The exact solution of m q'' + d q' + c q = 0 with q(0) = q0, q'(0) = 0.
fn exact(t: f64) -> f64 {
    let w0 = (C / M).sqrt();
    let zeta = D / (2.0 * (C * M).sqrt());
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    (-zeta * w0 * t).exp() * (Q0 * (wd * t).cos() + zeta * w0 * Q0 / wd * (wd * t).sin())
}

#[test]
fn bem_run_equals_the_closed_form_of_the_recurrence() {
    let s = shipped("oscillator.toml", &[]);
    assert_eq!(s.grid.dt, 0.05);
    let traj = run(&s);
    let k = s.mechanism.particles[0].offset;
    let peak = traj.q.iter().map(|q| q[k].abs()).fold(0.0, f64::max);
    for (n, q) in traj.q.iter().enumerate() {
        let closed = recurrence_closed_form(0.05, n, Q0, 0.0);
        assert!(
            (q[k] - closed).abs() <= 1e-12 * peak,
            "step {n}: BEM {} vs closed form {closed}",
            q[k]
        );
    }
}

#[test]
fn error_against_the_exact_solution_is_second_order() {
    let mut errors = Vec::new();
    for dt in [0.05, 0.025, 0.0125, 0.00625] {
        let s = shipped(
            "oscillator.toml",
            &[&format!("time.dt={dt}"), "time.end=5.0"],
        );
        let traj = run(&s);
        let k = s.mechanism.particles[0].offset;
        let err = traj
            .q
            .iter()
            .zip(&traj.energy)
            .map(|(q, e)| (q[k] - exact(e.t)).abs())
            .fold(0.0, f64::max);
        errors.push(err);
    }
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (3.5..=4.5).contains(&ratio),
            "error ratio {ratio} per halving ({errors:?})"
        );
    }
}

#[test]
fn energy_balance_holds_at_every_step() {
    let traj = run(&shipped("oscillator.toml", &[]));
    let e = traj.energy_scale();
    let h0 = traj.energy[0].hamiltonian();
    for (n, r) in traj.energy.iter().enumerate() {
        assert!(
            r.residual.abs() <= 1e-12 * e,
            "step {n}: R = {}",
            r.residual
        );
        // H + A_D is constant (Fig. 4).
        assert!(
            (r.hamiltonian() + r.dissipated - h0).abs() <= 1e-12 * e,
            "step {n}"
        );
    }
    // The damper does dissipate: H falls by most of its initial value in 10 s.
    let last = traj.energy.last().unwrap();
    assert!(last.dissipated > 0.9 * h0 && last.hamiltonian() < 0.1 * h0);
}

/// ΔD = Δt d v²_{n+1/2} (eq. 13), checked against the states.
#[test]
fn dissipation_is_the_midpoint_formula() {
    let s = shipped("oscillator.toml", &[]);
    let traj = run(&s);
    let k = s.mechanism.particles[0].offset;
    for n in 0..traj.len() - 1 {
        let v_mid = 0.5 * (traj.v[n][k] + traj.v[n + 1][k]);
        let expected = 0.05 * D * v_mid * v_mid;
        let got = traj.energy[n + 1].dissipated - traj.energy[n].dissipated;
        assert!(
            (got - expected).abs() <= 1e-13 * (1.0 + expected),
            "step {n}"
        );
    }
}
