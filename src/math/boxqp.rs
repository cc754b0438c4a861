//! Small box-constrained convex QPs: min ½ xᵀP x + qᵀx subject to lo ≤ x ≤ hi.
//!
//! These arise in the torque-limited servo step (one variable per actuator). clarabel's
//! interior-point method finds the solution and its active set; the active set is then fixed
//! and the equality-constrained problem is solved directly, which gives the solution to
//! round-off (an interior-point solution is only accurate to its tolerance). If the polished
//! point does not satisfy the optimality conditions, clarabel's solution is kept.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::math::linalg::{DenseMatrix, FaerDenseLu, LinearSolver};

/// min ½ xᵀP x + qᵀx, lo ≤ x ≤ hi (bounds may be infinite), P symmetric positive
/// semi-definite, stored column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxQp {
    /// P, symmetric positive semi-definite.
    pub p: DenseMatrix,
    /// q.
    pub q: Vec<f64>,
    /// Lower bounds (−∞ allowed).
    pub lo: Vec<f64>,
    /// Upper bounds (+∞ allowed).
    pub hi: Vec<f64>,
}

/// Where a variable sits at the solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// Strictly inside its bounds.
    Free,
    /// At its lower bound.
    Lower,
    /// At its upper bound.
    Upper,
}

/// The solution and the active set.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxQpSolution {
    /// The minimiser.
    pub x: Vec<f64>,
    /// Where each variable sits.
    pub active: Vec<Bound>,
}

impl BoxQp {
    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.q.len()
    }

    /// ∇ = P x + q.
    pub fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let mut g = self.p.mul_vec(x);
        g.iter_mut().zip(&self.q).for_each(|(a, b)| *a += b);
        g
    }

    /// ½ xᵀP x + qᵀx.
    pub fn objective(&self, x: &[f64]) -> f64 {
        let px = self.p.mul_vec(x);
        (0..self.dim())
            .map(|i| x[i] * (0.5 * px[i] + self.q[i]))
            .sum()
    }

    /// The exact solution with the active set fixed: bound variables at their bounds, the free
    /// ones from P_FF x_F = −(q_F + P_FB x_B). `None` if P_FF is singular.
    pub fn solve_with_active_set(&self, active: &[Bound]) -> Option<Vec<f64>> {
        let k = self.dim();
        let mut x = vec![0.0; k];
        for i in 0..k {
            x[i] = match active[i] {
                Bound::Lower => self.lo[i],
                Bound::Upper => self.hi[i],
                Bound::Free => 0.0,
            };
        }
        let free: Vec<usize> = (0..k).filter(|&i| active[i] == Bound::Free).collect();
        if free.is_empty() {
            return Some(x);
        }
        let mut a = DenseMatrix::zeros(free.len(), free.len());
        let mut b = vec![0.0; free.len()];
        for (r, &i) in free.iter().enumerate() {
            b[r] = -self.q[i];
            for j in 0..k {
                if active[j] != Bound::Free {
                    b[r] -= self.p.get(i, j) * x[j];
                }
            }
            for (c, &j) in free.iter().enumerate() {
                a.data[c * free.len() + r] = self.p.get(i, j);
            }
        }
        let xf = FaerDenseLu.solve(&a, &b)?;
        for (r, &i) in free.iter().enumerate() {
            x[i] = xf[r];
        }
        Some(x)
    }

    /// Whether x with this active set satisfies the optimality (KKT) conditions: feasible,
    /// zero gradient on free variables, gradient pointing out of the box on bound ones.
    pub fn is_optimal(&self, x: &[f64], active: &[Bound], tol: f64) -> bool {
        let g = self.gradient(x);
        let scale = 1.0 + g.iter().chain(&self.q).fold(0.0_f64, |m, v| m.max(v.abs()));
        (0..self.dim()).all(|i| {
            let slack = tol * (1.0 + x[i].abs());
            let feasible = x[i] >= self.lo[i] - slack && x[i] <= self.hi[i] + slack;
            let stationary = match active[i] {
                Bound::Free => g[i].abs() <= tol * scale,
                Bound::Lower => g[i] >= -tol * scale,
                Bound::Upper => g[i] <= tol * scale,
            };
            feasible && stationary
        })
    }

    /// Solves with clarabel, then polishes on the active set: variables within a small
    /// distance of a bound are fixed there, the rest solved exactly, and the active set is
    /// corrected (a bound released where the gradient points inwards, a violated bound added)
    /// until the optimality conditions hold.
    pub fn solve(&self) -> Result<BoxQpSolution, String> {
        let x = self.solve_clarabel()?;
        let k = self.dim();
        let mut active: Vec<Bound> = (0..k)
            .map(|i| {
                let span = if (self.hi[i] - self.lo[i]).is_finite() {
                    self.hi[i] - self.lo[i]
                } else {
                    1.0 + x[i].abs()
                };
                let near = 1e-6 * span;
                if self.hi[i] - x[i] <= near {
                    Bound::Upper
                } else if x[i] - self.lo[i] <= near {
                    Bound::Lower
                } else {
                    Bound::Free
                }
            })
            .collect();
        for _ in 0..4 * k + 4 {
            let Some(y) = self.solve_with_active_set(&active) else {
                break;
            };
            if self.is_optimal(&y, &active, 1e-10) {
                return Ok(BoxQpSolution { x: y, active });
            }
            let g = self.gradient(&y);
            let mut changed = false;
            for i in 0..k {
                let next = match active[i] {
                    Bound::Free if y[i] > self.hi[i] => Bound::Upper,
                    Bound::Free if y[i] < self.lo[i] => Bound::Lower,
                    Bound::Upper if g[i] > 0.0 => Bound::Free,
                    Bound::Lower if g[i] < 0.0 => Bound::Free,
                    same => same,
                };
                changed |= next != active[i];
                active[i] = next;
            }
            if !changed {
                break;
            }
        }
        // Keep the interior-point solution when the polish does not settle.
        let active = (0..k)
            .map(|i| {
                if self.hi[i] - x[i] <= 1e-8 * (1.0 + x[i].abs()) {
                    Bound::Upper
                } else if x[i] - self.lo[i] <= 1e-8 * (1.0 + x[i].abs()) {
                    Bound::Lower
                } else {
                    Bound::Free
                }
            })
            .collect();
        Ok(BoxQpSolution { x, active })
    }

    /// clarabel's interior-point solution. The problem is scaled first, x = σ D w with
    /// D = diag(1/√P_ii) and σ the size of D⁻¹x at the unconstrained optimum and the bounds,
    /// so that clarabel sees a unit-diagonal problem of unit size whatever the units of the
    /// torques and compliances.
    pub fn solve_clarabel(&self) -> Result<Vec<f64>, String> {
        let k = self.dim();
        let d: Vec<f64> = (0..k)
            .map(|i| {
                let p = self.p.get(i, i);
                if p > 0.0 { 1.0 / p.sqrt() } else { 1.0 }
            })
            .collect();
        let sigma = (0..k)
            .flat_map(|i| [self.q[i] * d[i], self.lo[i] / d[i], self.hi[i] / d[i]])
            .filter(|v| v.is_finite())
            .fold(0.0_f64, |m, v| m.max(v.abs()))
            .max(1e-300);
        let mut p = DenseMatrix::zeros(k, k);
        for j in 0..k {
            for i in 0..k {
                p.data[j * k + i] = d[i] * self.p.get(i, j) * d[j];
            }
        }
        let scaled = BoxQp {
            p,
            q: (0..k).map(|i| d[i] * self.q[i] / sigma).collect(),
            lo: (0..k).map(|i| self.lo[i] / (d[i] * sigma)).collect(),
            hi: (0..k).map(|i| self.hi[i] / (d[i] * sigma)).collect(),
        };
        let w = scaled.solve_unscaled()?;
        Ok((0..k).map(|i| d[i] * sigma * w[i]).collect())
    }

    fn solve_unscaled(&self) -> Result<Vec<f64>, String> {
        let k = self.dim();
        // P: upper triangle.
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..k {
            for i in 0..=j {
                let v = 0.5 * (self.p.get(i, j) + self.p.get(j, i));
                if v != 0.0 {
                    pi.push(i);
                    pj.push(j);
                    pv.push(v);
                }
            }
        }
        let p = CscMatrix::new_from_triplets(k, k, pi, pj, pv);
        // x ≤ hi and −x ≤ −lo as A x + s = b, s ≥ 0, for the finite bounds.
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..k {
            if self.hi[i].is_finite() {
                ai.push(b.len());
                aj.push(i);
                av.push(1.0);
                b.push(self.hi[i]);
            }
            if self.lo[i].is_finite() {
                ai.push(b.len());
                aj.push(i);
                av.push(-1.0);
                b.push(-self.lo[i]);
            }
        }
        let rows = b.len();
        let a = CscMatrix::new_from_triplets(rows, k, ai, aj, av);
        let cones = [SupportedConeT::NonnegativeConeT(rows)];
        // Tighter than the defaults (1e-8): the gap tolerance bounds the error of x only by
        // its square root in poorly conditioned directions.
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-12)
            .tol_feas(1e-12)
            .build()
            .map_err(|e| format!("clarabel settings: {e:?}"))?;
        let mut solver = DefaultSolver::new(&p, &self.q, &a, &b, &cones, settings)
            .map_err(|e| format!("clarabel setup: {e:?}"))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x.clone()),
            status => Err(format!("clarabel status {status:?}")),
        }
    }
}
