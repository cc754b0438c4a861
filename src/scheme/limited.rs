//! The torque-limited BEM step (actuators with bounds, issue "torque bounds").
//!
//! The mechanism's BEM equations (dynamics, joint and internal constraints) hold exactly, the
//! torques stay within their limits, and the servo equations are met as closely as possible:
//! min Σ w² |Φ_C(q_{n+1}, t_{n+1})|². Each iteration linearises the step at the current
//! iterate. With the dynamics block F of the Newton matrix, the dynamics rows give
//! δy = a + S δμ (a = −F⁻¹ r_D, S = −F⁻¹ A_μ) for y = [q, λ̄], and the servo rows become
//! e + H δμ (e = r_S + C a, H = C S). The torques then solve the box QP
//! min ½ |W(e + H δμ)|², lo − μ ≤ δμ ≤ hi − μ ([`crate::math::boxqp`]). Where no bound is active its
//! solution is the Newton step, so an unsaturated step is the ordinary one.

// Index loops mirror the block-matrix formulas above.
#![allow(clippy::needless_range_loop)]

use crate::math::boxqp::{Bound, BoxQp};
use crate::math::linalg::DenseMatrix;
use crate::scheme::bem::{BemStepper, StepError, StepSolution, StepStart};

/// The dynamics block F (the first `ny` rows and columns) of the Newton matrix `a` and the
/// right-hand sides [−r_D, −A_μ] of δy = a + S δμ.
fn dynamics_system(a: &DenseMatrix, r: &[f64], ny: usize, k: usize) -> (DenseMatrix, DenseMatrix) {
    let mut f = DenseMatrix::zeros(ny, ny);
    for j in 0..ny {
        for i in 0..ny {
            f.data[j * ny + i] = a.get(i, j);
        }
    }
    let mut rhs = DenseMatrix::zeros(ny, k + 1);
    for i in 0..ny {
        rhs.data[i] = -r[i];
        for j in 0..k {
            rhs.data[(j + 1) * ny + i] = -a.get(i, ny + j);
        }
    }
    (f, rhs)
}

/// The box QP of the torque update, from the solved dynamics `sol` = [a, S]: e = r_S + C a,
/// H = C S, P = Hᵀ W² H, q = Hᵀ W² e, and the bounds shifted by the current torques `mu`.
fn torque_qp(
    a: &DenseMatrix,
    r: &[f64],
    sol: &DenseMatrix,
    weights: &[f64],
    bounds: &[[f64; 2]],
    mu: &[f64],
) -> BoxQp {
    let k = mu.len();
    let ny = r.len() - k;
    let mut e = r[ny..].to_vec();
    let mut h = DenseMatrix::zeros(k, k);
    for row in 0..k {
        for c in 0..ny {
            let cij = a.get(ny + row, c);
            if cij != 0.0 {
                e[row] += cij * sol.get(c, 0);
                for j in 0..k {
                    h.data[j * k + row] += cij * sol.get(c, j + 1);
                }
            }
        }
    }
    let mut p = DenseMatrix::zeros(k, k);
    let mut q = vec![0.0; k];
    for i in 0..k {
        for row in 0..k {
            let w2h = weights[row] * weights[row] * h.get(row, i);
            q[i] += w2h * e[row];
            for j in 0..k {
                p.data[j * k + i] += w2h * h.get(row, j);
            }
        }
    }
    BoxQp {
        p,
        q,
        lo: (0..k).map(|j| bounds[j][0] - mu[j]).collect(),
        hi: (0..k).map(|j| bounds[j][1] - mu[j]).collect(),
    }
}

impl BemStepper<'_> {
    /// The torque-limited step (module documentation), from the guesses for q_{n+1}, λ̄, μ.
    pub fn limited_step(
        &mut self,
        start: &StepStart,
        q_guess: &[f64],
        lambda_guess: &[f64],
        mu_guess: &[f64],
    ) -> Result<StepSolution, StepError> {
        let sys = self.system;
        let (n, m, k) = (sys.dim(), sys.constraint_count(), sys.actuators.len());
        let ny = n + m;
        let mut x: Vec<f64> = q_guess
            .iter()
            .chain(lambda_guess)
            .chain(mu_guess)
            .copied()
            .collect();
        let fail = |iterations, residual, reason: String| StepError {
            step: start.step,
            time: start.t + start.dt,
            iterations,
            residual,
            reason,
        };
        let weights: Vec<f64> = sys
            .servos
            .iter()
            .flat_map(|s| std::iter::repeat_n(s.weight(), s.rows()))
            .collect();
        let bounds: Vec<[f64; 2]> = sys.actuators.iter().map(|a| a.bounds()).collect();
        let mut previous_active: Option<Vec<Bound>> = None;
        let mut last_dmu = f64::INFINITY;
        let mut previous_norm = f64::INFINITY;
        let mut a = std::mem::replace(&mut self.matrix, DenseMatrix::zeros(0, 0));
        if a.rows != ny + k {
            a = DenseMatrix::zeros(ny + k, ny + k);
        }
        let result = (|| {
            for iteration in 0..=self.settings.max_iterations {
                let r = self.residual(start, &x);
                let norm = self.scaled_norm(start, &r[..ny]);
                if !norm.is_finite() {
                    return Err(fail(
                        iteration,
                        norm,
                        "non-finite residual in the torque-limited step".into(),
                    ));
                }
                let level = x[..n].iter().fold(1.0_f64, |m, v| m.max(v.abs()));
                let mu_scale = x[ny..].iter().fold(1.0_f64, |m, v| m.max(v.abs()));
                let dynamics_converged = norm <= self.settings.tolerance * level
                    || (norm <= self.settings.stagnation_tolerance * level
                        && norm > 0.1 * previous_norm);
                previous_norm = norm;
                if let Some(active) = &previous_active
                    && dynamics_converged
                    && last_dmu <= 1e-11 * mu_scale
                {
                    return Ok(StepSolution::from_unknowns(
                        start,
                        &x,
                        (n, ny - n),
                        active.iter().map(|b| *b != Bound::Free).collect(),
                        (iteration, iteration),
                        (norm, &r),
                    ));
                }
                if iteration == self.settings.max_iterations {
                    return Err(fail(
                        iteration,
                        norm,
                        "the torque-limited step did not converge".into(),
                    ));
                }
                self.assemble_matrix(start, &x, &mut a);
                let (f, rhs) = dynamics_system(&a, &r, ny, k);
                let Some(sol) = self.solver.solve_columns(&f, &rhs) else {
                    return Err(fail(
                        iteration,
                        norm,
                        "singular dynamics matrix in the torque-limited step".into(),
                    ));
                };
                let qp = torque_qp(&a, &r, &sol, &weights, &bounds, &x[ny..]);
                let solved = qp
                    .solve()
                    .map_err(|e| fail(iteration, norm, format!("torque-limit QP failed ({e})")))?;
                for c in 0..ny {
                    let d = sol.get(c, 0)
                        + (0..k).map(|j| sol.get(c, j + 1) * solved.x[j]).sum::<f64>();
                    x[c] += d;
                }
                for j in 0..k {
                    // Land exactly on an active bound.
                    x[ny + j] = match solved.active[j] {
                        Bound::Lower => bounds[j][0],
                        Bound::Upper => bounds[j][1],
                        Bound::Free => x[ny + j] + solved.x[j],
                    };
                }
                last_dmu = solved.x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                if previous_active.as_ref() != Some(&solved.active) {
                    last_dmu = f64::INFINITY;
                }
                previous_active = Some(solved.active);
            }
            unreachable!("the loop returns")
        })();
        self.matrix = a;
        result
    }
}
