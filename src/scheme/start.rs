//! Consistent initial conditions for servo problems.
//!
//! The given initial configuration is a guess. The start solve finds q with
//! Φ(q) = 0, Φ_C(q, t_0) = 0 and h_k(q) = h_k(q_guess) for the held quantities (the passive
//! joint angles, or chosen body orientations), by Newton steps of minimal norm,
//! δq = Jᵀ(J Jᵀ)⁻¹ F, which for a square system are ordinary Newton steps. The velocities are
//! then corrected by the smallest change that satisfies G v = 0, ∂Φ_C/∂q v = ṡ(t_0) and keeps
//! the held rates.

use crate::math::linalg::{DenseMatrix, FaerDenseLu, LinearSolver};
use crate::math::quadratic::Quadratic;
use crate::model::System;

/// A quantity kept at its initial value by the start solve.
#[derive(Debug, Clone)]
pub struct Hold {
    /// The joint or body held, for messages.
    pub name: String,
    /// h(q), affine in q.
    pub function: Quadratic,
}

/// What the start solve did.
#[derive(Debug, Clone)]
pub struct StartReport {
    /// Newton iterations of the position solve.
    pub iterations: usize,
    /// max |F| at the solution.
    pub residual: f64,
}

/// The stacked equations F(q) and their Jacobian J(q).
fn equations(sys: &System, holds: &[(Hold, f64)], q: &[f64], t: f64) -> (Vec<f64>, DenseMatrix) {
    let n = sys.dim();
    let (m, k) = (sys.constraint_count(), sys.servo_count());
    let rows = m + k + holds.len();
    let mut f = sys.constraint_values(q);
    f.extend(sys.servo_values(q, t));
    let mut j = DenseMatrix::zeros(rows, n);
    sys.add_jacobian(q, 0, 0, &mut j);
    sys.add_servo_jacobian(q, t, m, &mut j);
    for (i, (h, target)) in holds.iter().enumerate() {
        f.push(h.function.value(q) - target);
        h.function.add_gradient_row(q, 1.0, m + k + i, &mut j);
    }
    (f, j)
}

/// Solves (J Jᵀ) y = b and returns Jᵀ y, the minimal-norm solution of J x = b.
fn min_norm(j: &DenseMatrix, b: &[f64]) -> Option<Vec<f64>> {
    let (rows, n) = (j.rows, j.cols);
    let mut jjt = DenseMatrix::zeros(rows, rows);
    for a in 0..rows {
        for c in 0..rows {
            let s: f64 = (0..n).map(|i| j.get(a, i) * j.get(c, i)).sum();
            jjt.data[c * rows + a] = s;
        }
    }
    let y = FaerDenseLu.solve(&jjt, b)?;
    Some(
        (0..n)
            .map(|i| (0..rows).map(|a| j.get(a, i) * y[a]).sum())
            .collect(),
    )
}

/// Makes (q, v) consistent with the constraints and the servo path at time `t`.
pub fn consistent_start(
    sys: &System,
    q: &mut [f64],
    v: &mut [f64],
    t: f64,
    holds: &[Hold],
) -> Result<StartReport, String> {
    let n = sys.dim();
    let targets: Vec<(Hold, f64)> = holds
        .iter()
        .map(|h| (h.clone(), h.function.value(q)))
        .collect();
    let rows = sys.constraint_count() + sys.servo_count() + holds.len();
    if rows > n {
        return Err(format!(
            "{rows} equations (constraints, servo equations, held quantities) for {n} coordinates: hold fewer quantities"
        ));
    }
    let scale = |q: &[f64]| q.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let max_abs = |x: &[f64]| x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let mut iterations = 0;
    let mut previous = f64::INFINITY;
    loop {
        let (f, j) = equations(sys, &targets, q, t);
        let norm = max_abs(&f);
        if !norm.is_finite() {
            return Err("the start solve produced non-finite values".into());
        }
        let converged =
            norm <= 1e-14 * scale(q) || (norm <= 1e-11 * scale(q) && norm > 0.1 * previous);
        if converged {
            break;
        }
        if iterations == 50 {
            return Err(format!(
                "no configuration satisfies the joints and the servo path at t = {t} s (residual {norm:.3e} after {iterations} Newton iterations): the path's first point may be out of reach"
            ));
        }
        let dq = min_norm(&j, &f).ok_or_else(|| {
            "the start configuration is singular: the servo equations, the joints and the held quantities are not independent there".to_string()
        })?;
        // Damped step: large corrections far from the solution are halved until F decreases.
        let mut step = 1.0;
        loop {
            let trial: Vec<f64> = q.iter().zip(&dq).map(|(x, d)| x - step * d).collect();
            let (ft, _) = equations(sys, &targets, &trial, t);
            if max_abs(&ft) < norm || step < 1e-3 {
                q.copy_from_slice(&trial);
                break;
            }
            step *= 0.5;
        }
        previous = norm;
        iterations += 1;
    }
    let (f, j) = equations(sys, &targets, q, t);
    // Velocities: the smallest change to v with J v = [0, −∂Φ_C/∂t, held rates].
    let m = sys.constraint_count();
    let mut b = vec![0.0; j.rows];
    let mut row = m;
    for s in &sys.servos {
        let rate: Vec<f64> = s.time_rate(q, t).iter().map(|r| -r).collect();
        b[row..row + s.rows()].copy_from_slice(&rate);
        row += s.rows();
    }
    for (i, (h, _)) in targets.iter().enumerate() {
        let mut g = vec![0.0; n];
        h.function.add_gradient(q, 1.0, &mut g);
        b[row + i] = (0..n).map(|k| g[k] * v[k]).sum();
    }
    let jv = j.mul_vec(v);
    let defect: Vec<f64> = b.iter().zip(&jv).map(|(a, c)| a - c).collect();
    let dv = min_norm(&j, &defect).ok_or("singular start configuration for the velocities")?;
    v.iter_mut().zip(&dv).for_each(|(x, d)| *x += d);
    Ok(StartReport {
        iterations,
        residual: max_abs(&f),
    })
}
