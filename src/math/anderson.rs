//! Anderson acceleration of the chord iterations of one BEM step.
//!
//! A chord iteration is the fixed-point map g(x) = x − A₀⁻¹ r(x) with an older matrix A₀. It
//! converges linearly, and slowly in the few directions where A₀ has gone stale (on a long
//! chain: the top links, whose tension changes fastest). Anderson's method (type II, Walker &
//! Ni 2011) combines the last chord steps f_i = A₀⁻¹ r(x_i):
//!
//! γ = argmin ‖W (f_k − ΔF γ)‖₂,  x_{k+1} = x_k − f_k − (ΔX − ΔF) γ,
//!
//! with ΔF_i = f_{i+1} − f_i, ΔX_i = x_{i+1} − x_i and W a diagonal weight that puts all
//! unknowns in the units of a coordinate. It needs no extra residual or solve. Only steps of
//! the same matrix and the same step equations are combined; the caller resets the history
//! when either changes.

/// The last chord step and the two newest difference columns of one matrix and one step.
#[derive(Debug, Default)]
pub struct Anderson {
    /// x and f of the last chord step.
    last_x: Vec<f64>,
    last_f: Vec<f64>,
    /// ΔF_i and E_i = ΔX_i − ΔF_i of up to two columns; `newest` indexes the latest.
    df: [Vec<f64>; 2],
    e: [Vec<f64>; 2],
    /// Chord steps recorded since the reset, counted up to three (the last step and two
    /// columns).
    held: usize,
    newest: usize,
}

impl Anderson {
    /// Forgets every step (a new matrix or a new step).
    pub fn reset(&mut self) {
        self.held = 0;
    }

    /// Whether the next [`Anderson::push`] can accelerate (two chord steps are held).
    pub fn ready(&self) -> bool {
        self.held >= 2
    }

    /// The chord step f recorded last (before any acceleration was applied to it).
    pub fn chord_step(&self) -> &[f64] {
        &self.last_f
    }

    /// Records the chord step `f` taken at `x` and, once three chord steps of one matrix are
    /// held, overwrites `f` with the accelerated step d (the new iterate is x − d) and returns
    /// true. The first `coordinates` unknowns have weight 1, the others `weight`.
    pub fn push(&mut self, x: &[f64], f: &mut [f64], coordinates: usize, weight: f64) -> bool {
        let len = x.len();
        if self.last_x.len() != len {
            self.last_x = vec![0.0; len];
            self.last_f = vec![0.0; len];
            self.df = [vec![0.0; len], vec![0.0; len]];
            self.e = [vec![0.0; len], vec![0.0; len]];
            self.reset();
        }
        if self.held == 0 {
            self.last_x.copy_from_slice(x);
            self.last_f.copy_from_slice(f);
            self.held = 1;
            return false;
        }
        // The new column goes into a free slot, or over the older one.
        let slot = if self.held < 3 {
            self.held - 1
        } else {
            1 - self.newest
        };
        let other = 1 - slot;
        let pair = self.held >= 2;
        // One pass: the new columns, the last step, and the normal equations
        // [g_oo g_on; g_on g_nn] γ = [b_o; b_n] of min ‖W (f − ΔF γ)‖.
        let mut sums = [0.0; 5];
        for (range, w) in [(0..coordinates, 1.0), (coordinates..len, weight)] {
            let w2 = w * w;
            let [g_nn, g_on, g_oo, b_n, b_o] = &mut sums;
            for t in range {
                let d = f[t] - self.last_f[t];
                self.df[slot][t] = d;
                self.e[slot][t] = (x[t] - self.last_x[t]) - d;
                self.last_x[t] = x[t];
                self.last_f[t] = f[t];
                *g_nn += w2 * d * d;
                *b_n += w2 * d * f[t];
                if pair {
                    let o = self.df[other][t];
                    *g_on += w2 * o * d;
                    *g_oo += w2 * o * o;
                    *b_o += w2 * o * f[t];
                }
            }
        }
        self.newest = slot;
        self.held = (self.held + 1).min(3);
        if !pair {
            return false;
        }
        let [g_nn, g_on, g_oo, b_n, b_o] = sums;
        let det = g_oo * g_nn - g_on * g_on;
        // Dependent columns (sin of their angle below ~1e-6) give no reliable combination.
        if det <= 1e-12 * g_oo * g_nn || !det.is_finite() {
            return false;
        }
        let gamma_o = (g_nn * b_o - g_on * b_n) / det;
        let gamma_n = (g_oo * b_n - g_on * b_o) / det;
        let (e_o, e_n) = (&self.e[other], &self.e[slot]);
        for t in 0..len {
            f[t] += gamma_o * e_o[t] + gamma_n * e_n[t];
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a linear fixed-point problem x = B x + c of dimension 2, Anderson with two columns
    /// is exact after three steps (the differences span the space), however slow the plain
    /// iteration.
    #[test]
    fn solves_a_two_dimensional_linear_map_exactly() {
        let b = [[0.9, 0.3], [-0.2, 0.95]];
        let c = [1.0, -2.0];
        // Fixed point: (I − B) x* = c.
        let (a11, a12, a21, a22) = (1.0 - b[0][0], -b[0][1], -b[1][0], 1.0 - b[1][1]);
        let det = a11 * a22 - a12 * a21;
        let star = [
            (a22 * c[0] - a12 * c[1]) / det,
            (a11 * c[1] - a21 * c[0]) / det,
        ];
        let g = |x: &[f64]| {
            [
                b[0][0] * x[0] + b[0][1] * x[1] + c[0],
                b[1][0] * x[0] + b[1][1] * x[1] + c[1],
            ]
        };
        let mut acc = Anderson::default();
        let mut x = vec![0.0, 0.0];
        let mut next = None;
        for _ in 0..3 {
            let gx = g(&x);
            let mut f: Vec<f64> = x.iter().zip(gx).map(|(xi, gi)| xi - gi).collect();
            let accelerated = acc.push(&x, &mut f, 2, 1.0);
            let new: Vec<f64> = x.iter().zip(&f).map(|(xi, fi)| xi - fi).collect();
            if accelerated {
                next = Some(new.clone());
            }
            // The plain iteration continues from the chord step.
            x = x
                .iter()
                .zip(acc.chord_step())
                .map(|(xi, fi)| xi - fi)
                .collect();
        }
        let next = next.expect("three steps give an accelerated step");
        for k in 0..2 {
            assert!(
                (next[k] - star[k]).abs() < 1e-12 * star[k].abs().max(1.0),
                "{next:?} vs {star:?}"
            );
        }
        // The plain iteration is still far off after the same number of steps.
        assert!((x[0] - star[0]).abs() > 1e-2);
    }
}
