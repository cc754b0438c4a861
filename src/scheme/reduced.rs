//! The step in fewer unknowns: each planar body's orientation as one angle, its rigidity
//! multipliers eliminated (the discrete null-space method with nodal reparametrisation of
//! Betsch and Leyendecker, applied body by body; the joints stay constraints).
//!
//! A planar body's directors at t_{n+1} are d_{i,n+1} = R(φ) d_{i,n} (eq. 22 then holds for
//! every φ), the turn parametrised by τ = tan(φ/2) (cos φ = (1 − τ²)/(1 + τ²),
//! sin φ = 2τ/(1 + τ²): no trigonometric function in the iteration). Its rigidity rows' discrete Jacobian is G(q_{n+1/2}) (Sec. 3.2), whose null space
//! on the directors is spanned by P = (J d_{1,n+1/2}, J d_{2,n+1/2}), J the quarter turn:
//! Pᵀ Gᵀ = 0, so projecting the body's director rows of r_q on P removes the three rigidity
//! multipliers, and [Pᵀ r_q = 0, the remaining rows] has the solutions of the full step. Every
//! full unknown maps to one reduced unknown with a left weight (the projection, P) and a
//! right weight (∂q_{n+1}/∂τ = 2/(1 + τ²) J d_{n+1}): the reduced Newton matrix is T_Lᵀ A T_R,
//! the full assembly (without the eliminated constraints) through a sink that renames and
//! scales entries, plus the turn of the projection, ∂(J d_{n+1/2})/∂τ · r_d =
//! −Σ_i d_{i,n+1}·r_{d_i}/(1 + τ²) on each angle's diagonal: the exact derivative of the
//! reduced residual. After convergence the rigidity multipliers are recovered from the
//! director rows, so the solution carries every multiplier of the full step.
//!
//! An augmented angle Θ (eq. 33) that nothing but its own constraint acts on (massless, no
//! friction, load, drive, servo or other constraint on it) leaves the iteration with its
//! multiplier: its row is G_ΘΘ ν = 0, so ν = 0 and its constraint does no work on the other
//! rows, and after convergence Θ_{n+1} is the root of a sin Θ − b cos Θ = 0 nearest its guess,
//! Θ = atan2(b, a) + kπ: what Newton's method on the full step converges to.

use crate::math::linalg::Sink;
use crate::model::System;
use crate::model::bodies::planar::PlanarRotor;

/// A full unknown that has no reduced counterpart (a rigidity multiplier).
const DROPPED: usize = usize::MAX;

/// One planar body whose orientation is reduced to an angle.
#[derive(Debug, Clone, Copy)]
struct Slot {
    /// Full index of d1x (d1y, d2x, d2y follow).
    directors: usize,
    /// Reduced index of τ = tan(φ/2) of the turn R(φ) d_n.
    angle: usize,
    /// Index of the body's rigidity constraint.
    rigidity: usize,
    /// Full index of the first of the rigidity constraint's three multipliers.
    multipliers: usize,
}

/// An augmented angle left out of the iteration.
#[derive(Debug, Clone, Copy)]
struct Passive {
    /// Index of Θ in q.
    theta: usize,
    /// Index of its constraint.
    constraint: usize,
    /// Full index of its multiplier.
    multiplier: usize,
}

/// The map between the full unknowns [q_{n+1}, λ̄, μ] and the reduced ones.
#[derive(Debug, Clone)]
pub struct Reduction {
    /// For each full unknown, its reduced index ([`DROPPED`] if none) and unit weights: a
    /// frame's map before its first point.
    map: Vec<Weighted>,
    /// The unknowns kept as they are, as runs (full start, reduced start, length).
    runs: Vec<(usize, usize, usize)>,
    slots: Vec<Slot>,
    passive: Vec<Passive>,
    /// Reduced coordinates (the unknowns before the multipliers).
    coordinates: usize,
    /// Reduced unknowns.
    unknowns: usize,
    /// Per reduced coordinate: 1/(2 M) of its row (the angle's mass is E1 + E2).
    residual_scale: Vec<f64>,
}

/// A full unknown's reduced index and weights.
#[derive(Debug, Clone, Copy)]
struct Weighted {
    index: usize,
    left: f64,
    right: f64,
}

/// The full unknowns and residual at one reduced point, and the weights of its map.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Full unknowns [q_{n+1}, λ̄, μ].
    pub x: Vec<f64>,
    /// Full residual at `x`, without the eliminated constraints' rows and forces.
    pub r: Vec<f64>,
    /// Per full unknown: its reduced index and its left and right weights (one entry, so
    /// that the sink looks up each side once).
    map: Vec<Weighted>,
    /// The reduced point `x` and `r` belong to (empty before the first evaluation).
    at: Vec<f64>,
}

/// d turned by the angle with cosine `c` and sine `s`.
fn turn((c, s): (f64, f64), d: [f64; 2]) -> [f64; 2] {
    [c * d[0] - s * d[1], s * d[0] + c * d[1]]
}

impl Reduction {
    /// The reduction of `system`'s planar rotors, `None` without any; `row_of(k)` is the first
    /// row of constraint k, `residual_scale` the full coordinates' 1/(2 M).
    pub fn new(
        system: &System,
        row_of: impl Fn(usize) -> usize,
        residual_scale: &[f64],
    ) -> Option<Self> {
        let n = system.dim();
        let passive: Vec<Passive> = passive_angles(system)
            .into_iter()
            .map(|(constraint, theta)| Passive {
                theta,
                constraint,
                multiplier: n + row_of(constraint),
            })
            .collect();
        if system.rotors.is_empty() && passive.is_empty() {
            return None;
        }
        let m = system.constraint_count();
        let full = n + m + system.actuators.len();
        let mut eliminated = vec![false; system.constraints.len()];
        let mut left_out = vec![false; n];
        for p in &passive {
            eliminated[p.constraint] = true;
            left_out[p.theta] = true;
        }
        let mut rotor_at = vec![None; n];
        for (k, r) in system.rotors.iter().enumerate() {
            eliminated[r.rigidity] = true;
            rotor_at[r.directors] = Some(k);
        }
        let mut index = vec![DROPPED; full];
        let mut slots = Vec::with_capacity(system.rotors.len());
        let mut scale = Vec::new();
        let mut next = 0;
        let mut i = 0;
        while i < n {
            if left_out[i] {
                i += 1;
                continue;
            }
            if let Some(k) = rotor_at[i] {
                let r: &PlanarRotor = &system.rotors[k];
                index[i..i + 4].fill(next);
                slots.push(Slot {
                    directors: i,
                    angle: next,
                    rigidity: r.rigidity,
                    multipliers: n + row_of(r.rigidity),
                });
                // The angle's row is Σ J d_mid · r_d: its mass is E1 + E2.
                let inertia = 1.0 / (2.0 * residual_scale[i]) + 1.0 / (2.0 * residual_scale[i + 2]);
                scale.push(1.0 / (2.0 * inertia));
                i += 4;
            } else {
                index[i] = next;
                scale.push(residual_scale[i]);
                i += 1;
            }
            next += 1;
        }
        let coordinates = next;
        let mut row = 0;
        for (c, &gone) in system.constraints.iter().zip(&eliminated) {
            if !gone {
                for k in 0..c.rows() {
                    index[n + row + k] = next + k;
                }
                next += c.rows();
            }
            row += c.rows();
        }
        for slot in index[n + m..].iter_mut() {
            *slot = next;
            next += 1;
        }
        let runs = kept_runs(&index, &slots);
        let map = index
            .into_iter()
            .map(|index| Weighted {
                index,
                left: 1.0,
                right: 1.0,
            })
            .collect();
        Some(Self {
            map,
            runs,
            slots,
            passive,
            coordinates,
            unknowns: next,
            residual_scale: scale,
        })
    }

    /// Number of reduced unknowns.
    pub fn unknowns(&self) -> usize {
        self.unknowns
    }

    /// Number of reduced coordinates (the rows scaled as momentum rows).
    pub fn coordinates(&self) -> usize {
        self.coordinates
    }

    /// 1/(2 M) of each reduced coordinate's row.
    pub fn residual_scale(&self) -> &[f64] {
        &self.residual_scale
    }

    /// The constraints eliminated: the rotors' rigidity and the left-out angles'.
    pub fn eliminated(&self) -> impl Iterator<Item = usize> + '_ {
        let rigidity = self.slots.iter().map(|s| s.rigidity);
        rigidity.chain(self.passive.iter().map(|p| p.constraint))
    }

    /// The reduced guess from the guesses of q_{n+1}, λ̄ and μ, set into `frame` (made on
    /// first use): τ of the turn of d_{1,n} towards the guessed d_{1,n+1},
    /// tan(φ/2) = sin φ/(1 + cos φ).
    pub fn start(&self, q0: &[f64], guesses: [&[f64]; 3], frame: &mut Option<Frame>) -> Vec<f64> {
        let full = self.map.len();
        let frame = frame.get_or_insert_with(|| Frame {
            x: vec![0.0; full],
            r: vec![0.0; full],
            map: self.map.clone(),
            at: Vec::new(),
        });
        let mut offset = 0;
        for g in guesses {
            frame.x[offset..offset + g.len()].copy_from_slice(g);
            offset += g.len();
        }
        frame.at.clear();
        let x = &frame.x;
        let mut u = vec![0.0; self.unknowns];
        for &(f, r, len) in &self.runs {
            u[r..r + len].copy_from_slice(&x[f..f + len]);
        }
        for slot in &self.slots {
            let (d0, d) = (&q0[slot.directors..], &x[slot.directors..]);
            let (c, s) = (d0[0] * d[0] + d0[1] * d[1], d0[0] * d[1] - d0[1] * d[0]);
            u[slot.angle] = s / (c.hypot(s) + c);
        }
        u
    }

    /// Sets the frame's full unknowns and weights to the reduced point `u`: d_{n+1} = R(φ) d_n,
    /// left weights J d_{n+1/2}, right weights 2/(1 + τ²) J d_{n+1}.
    pub fn expand(&self, q0: &[f64], u: &[f64], frame: &mut Frame) {
        for &(f, r, len) in &self.runs {
            frame.x[f..f + len].copy_from_slice(&u[r..r + len]);
        }
        for s in &self.slots {
            let tau = u[s.angle];
            let w = 2.0 / (1.0 + tau * tau);
            let cs = (w - 1.0, w * tau);
            for d in [s.directors, s.directors + 2] {
                let old = [q0[d], q0[d + 1]];
                let new = turn(cs, old);
                frame.x[d..d + 2].copy_from_slice(&new);
                let mid = [0.5 * (old[0] + new[0]), 0.5 * (old[1] + new[1])];
                let (x, y) = frame.map.split_at_mut(d + 1);
                (x[d].left, x[d].right) = (-mid[1], -w * new[1]);
                (y[0].left, y[0].right) = (mid[0], w * new[0]);
            }
        }
    }

    /// Marks the frame's residual as evaluated at `u`.
    pub fn evaluated(&self, u: &[f64], frame: &mut Frame) {
        frame.at.clear();
        frame.at.extend_from_slice(u);
    }

    /// Whether the frame's residual was evaluated at `u`.
    pub fn holds(&self, u: &[f64], frame: &Frame) -> bool {
        frame.at == u
    }

    /// The reduced residual T_Lᵀ r of the frame's full residual into `out`.
    pub fn project(&self, frame: &Frame, out: &mut [f64]) {
        for &(f, r, len) in &self.runs {
            out[r..r + len].copy_from_slice(&frame.r[f..f + len]);
        }
        for s in &self.slots {
            let d = s.directors;
            out[s.angle] = (d..d + 4).map(|i| frame.map[i].left * frame.r[i]).sum();
        }
    }

    /// Writes the rigidity multipliers that balance the frame's director rows,
    /// f_{d1} + λ1 d1 + λ3 d2 = 0 and f_{d2} + λ2 d2 + λ3 d1 = 0 at the mid-point (d1 ⟂ d2
    /// there, |d1| = |d2|), into the frame's full unknowns.
    pub fn recover_multipliers(&self, frame: &mut Frame) {
        for s in &self.slots {
            let d = s.directors;
            // J d_mid = (−m_y, m_x) is the left weight, so m = (left_y, −left_x).
            let mid = |k: usize| [frame.map[k + 1].left, -frame.map[k].left];
            let (m1, m2) = (mid(d), mid(d + 2));
            let (f1, f2) = (&frame.r[d..d + 2], &frame.r[d + 2..d + 4]);
            let dot = |a: [f64; 2], b: &[f64]| a[0] * b[0] + a[1] * b[1];
            let size = dot(m1, &m1);
            let l = s.multipliers;
            frame.x[l] = -dot(m1, f1) / size;
            frame.x[l + 1] = -dot(m2, f2) / dot(m2, &m2);
            frame.x[l + 2] = -(dot(m2, f1) + dot(m1, f2)) / (size + dot(m2, &m2));
        }
    }

    /// Adds the turn of the projection, −Σ_i d_{i,n+1}·r_{d_i}/(1 + τ²), to each angle's
    /// diagonal, from the frame's residual (evaluated at `u`).
    pub fn add_curvature(&self, u: &[f64], frame: &Frame, sink: &mut dyn Sink) {
        for s in &self.slots {
            let tau = u[s.angle];
            let d = s.directors;
            let turn: f64 = (d..d + 4).map(|i| frame.x[i] * frame.r[i]).sum();
            sink.add(s.angle, s.angle, -turn / (1.0 + tau * tau));
        }
    }

    /// Sets each left-out angle to the root of its constraint nearest its guess, Θ =
    /// atan2(b, a) + kπ with `ab(constraint, q_{n+1})` = (a, b), and its multiplier to zero.
    pub fn close_angles(&self, frame: &mut Frame, ab: impl Fn(usize, &[f64]) -> (f64, f64)) {
        for p in &self.passive {
            let (a, b) = ab(p.constraint, &frame.x);
            let alpha = b.atan2(a);
            let guess = frame.x[p.theta];
            let turns = ((guess - alpha) / std::f64::consts::PI).round();
            frame.x[p.theta] = alpha + turns * std::f64::consts::PI;
            frame.x[p.multiplier] = 0.0;
        }
    }

    /// The sink that takes the full Newton matrix's entries to the reduced one.
    pub fn sink<'a>(&'a self, frame: &'a Frame, inner: &'a mut dyn Sink) -> ReducedSink<'a> {
        ReducedSink {
            inner,
            map: &frame.map,
        }
    }
}

/// Adds left_i right_j A_ij at (index_i, index_j), dropping eliminated rows and columns.
pub struct ReducedSink<'a> {
    inner: &'a mut dyn Sink,
    map: &'a [Weighted],
}

impl Sink for ReducedSink<'_> {
    fn add(&mut self, row: usize, col: usize, value: f64) {
        let (r, c) = (&self.map[row], &self.map[col]);
        let (i, j) = (r.index, c.index);
        if i != DROPPED && j != DROPPED {
            self.inner.add(i, j, r.left * c.right * value);
        }
    }
}

/// The full unknowns that map one to one (neither a rotor's directors nor dropped), as runs
/// of consecutive indices on both sides.
fn kept_runs(index: &[usize], slots: &[Slot]) -> Vec<(usize, usize, usize)> {
    let mut turned = vec![false; index.len()];
    for s in slots {
        turned[s.directors..s.directors + 4].fill(true);
    }
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (i, &k) in index.iter().enumerate() {
        if k == DROPPED || turned[i] {
            continue;
        }
        match runs.last_mut() {
            Some((f, r, len)) if *f + *len == i && *r + *len == k => *len += 1,
            _ => runs.push((i, k, 1)),
        }
    }
    runs
}

/// Marks `coordinates` as acted on; `false` if the element does not know its coordinates.
fn mark(touched: &mut [bool], coordinates: Option<Vec<usize>>) -> bool {
    coordinates
        .map(|c| c.into_iter().for_each(|k| touched[k] = true))
        .is_some()
}

/// The augmented angles (constraint, Θ) that nothing but their own constraint acts on: none
/// if an element does not say which coordinates it acts on.
fn passive_angles(system: &System) -> Vec<(usize, usize)> {
    let mut touched = vec![false; system.dim()];
    let known = system
        .potentials
        .iter()
        .all(|p| mark(&mut touched, p.coordinates()))
        && system
            .dissipators
            .iter()
            .all(|d| mark(&mut touched, d.coordinates()))
        && system
            .inputs
            .iter()
            .all(|f| mark(&mut touched, f.coordinates()))
        && system
            .servos
            .iter()
            .all(|c| mark(&mut touched, c.coordinates()));
    if !known {
        return Vec::new();
    }
    for a in &system.actuators {
        touched[a.coordinate] = true;
    }
    let mut angles = Vec::new();
    let mut forms = vec![0usize; system.dim()];
    for (k, c) in system.constraints.iter().enumerate() {
        if let Some(functions) = c.quadratic_functions() {
            functions
                .iter()
                .flat_map(|f| f.support())
                .for_each(|i| touched[i] = true);
        } else if let Some(p) = c.product_form() {
            p.a.support()
                .chain(p.b.support())
                .for_each(|i| touched[i] = true);
            forms[p.theta] += 1;
            angles.push((k, p.theta));
        } else {
            return Vec::new();
        }
    }
    angles.retain(|&(_, t)| system.mass[t] == 0.0 && !touched[t] && forms[t] == 1);
    angles
}
