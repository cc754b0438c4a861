//! The step in fewer unknowns: each planar body's orientation as one angle, its rigidity
//! multipliers eliminated, and the centres of planar trees following their joints (the
//! discrete null-space method with nodal reparametrisation of Betsch and Leyendecker).
//!
//! A planar body's directors at t_{n+1} are d_{i,n+1} = R(φ) d_{i,n} (eq. 22 then holds for
//! every φ), the turn parametrised by τ = tan(φ/2) (cos φ − 1 = −τ sin φ, sin φ = 2τ/(1 +
//! τ²): no trigonometric function in the iteration). Its rigidity rows' discrete Jacobian is
//! G(q_{n+1/2}) (Sec. 3.2), whose null space on the directors is spanned by P = (J d_{1,n+1/2},
//! J d_{2,n+1/2}), J the quarter turn: Pᵀ Gᵀ = 0, so projecting the body's director rows of
//! r_q on P removes the three rigidity multipliers, and [Pᵀ r_q = 0, the remaining rows] has
//! the solutions of the full step.
//!
//! The joints of planar trees leave the iteration too ([`tree`]): a revolute joint is linear
//! in q, so its discrete Jacobian is its constant Jacobian, and solved for the child's centre
//! it gives the centre from the parent's and both bodies' directors. A centre then depends on
//! its tree's angles (and a root's centre) with the weights of their turns; the momentum rows
//! projected on these weights lose the joint's multipliers.
//!
//! Every full unknown maps to the reduced unknowns it depends on, each with a left weight (the
//! projection) and a right weight (∂q_{n+1}/∂u: 2/(1 + τ²) J d_{n+1} for a director): the
//! reduced Newton matrix is T_Lᵀ A T_R, the full assembly (without the eliminated
//! constraints) through a sink that spreads and scales entries, plus the turn of the
//! projection, ∂(J d_{n+1/2})/∂τ · r_d = −Σ_i d_{i,n+1}·r_{d_i}/(1 + τ²) on each angle's
//! diagonal (r_d carrying the rows of the centres that follow it): the exact derivative of the
//! reduced residual. After convergence the joints' multipliers are recovered from the centres'
//! rows, from the leaves in, and the rigidity multipliers from the director rows, so the
//! solution carries every multiplier of the full step.
//!
//! An augmented angle Θ (eq. 33) that nothing but its own constraint acts on (massless, no
//! friction, load, drive, servo or other constraint on it) leaves the iteration with its
//! multiplier: its row is G_ΘΘ ν = 0, so ν = 0 and its constraint does no work on the other
//! rows, and after convergence Θ_{n+1} is the root of a sin Θ − b cos Θ = 0 nearest its guess,
//! Θ = atan2(b, a) + kπ: what Newton's method on the full step converges to.
//!
//! The kept coordinates enter the iteration as their steps q_{n+1} − q_n, and every step is
//! computed as such ([`Reduction::expand`]), not as a difference of positions.

use crate::math::linalg::{Sink, WeightedMap};
use crate::model::System;
use crate::scheme::predictor::Entries;

pub mod tree;

/// The mark of a weight update that sets its destination (the first one into it).
const FIRST: u32 = 1 << 31;

/// One planar body whose orientation is reduced to an angle.
#[derive(Debug, Clone, Copy)]
struct Slot {
    /// Full index of d1x (d1y, d2x, d2y follow).
    directors: usize,
    /// Reduced index of τ = tan(φ/2) of the turn R(φ) d_n.
    angle: usize,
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

/// A centre coordinate given by a tree joint's row: x_i = −(c + Σ g_t q_t)/a.
#[derive(Debug, Clone)]
struct Dependent {
    coordinate: usize,
    coefficient: f64,
    /// 1/a (exact for a revolute joint's a = ±1: the steps then equal the quotients).
    inverse: f64,
    constant: f64,
    /// Its terms (q_t, g_t) in [`Reduction::terms`].
    terms: std::ops::Range<usize>,
}

/// A tree joint left out of the iteration: its two rows' dependents and multipliers.
#[derive(Debug, Clone, Copy)]
struct Joint {
    dependents: [usize; 2],
    /// Full index of its first multiplier.
    multiplier: usize,
}

/// The map between the full unknowns [q_{n+1}, λ̄, μ] and the reduced ones.
#[derive(Debug, Clone)]
pub struct Reduction {
    /// Full unknown i's entries are `ptr[i]..ptr[i + 1]`: the reduced unknowns it depends on
    /// (none for an eliminated multiplier or a left-out angle).
    ptr: Vec<u32>,
    /// Each entry's reduced index.
    index: Vec<u32>,
    /// Each entry's weight where it is constant (1 for the unknowns kept as they are), zero
    /// elsewhere: a frame's weights before its first point.
    unit: Vec<f64>,
    /// The unknowns kept as they are, as runs (full start, reduced start, length).
    runs: Vec<(usize, usize, usize)>,
    slots: Vec<Slot>,
    passive: Vec<Passive>,
    /// Tree centres in the order they are evaluated, their terms, and the weight updates
    /// (destination entry, source entry, −g_t/a) in the same order, a destination's first
    /// marked by [`FIRST`] (it sets the weight, the later ones add to it).
    dependents: Vec<Dependent>,
    terms: Vec<(usize, f64)>,
    /// −g_t/a of each term: ∂x_i/∂q_t.
    slopes: Vec<f64>,
    updates: Vec<(u32, u32, f64)>,
    joints: Vec<Joint>,
    /// The constraints eliminated.
    eliminated: Vec<usize>,
    /// Reduced coordinates (the unknowns before the multipliers).
    coordinates: usize,
    /// Reduced unknowns.
    unknowns: usize,
    /// Per reduced coordinate 1/(2 M) of its row.
    residual_scale: Vec<f64>,
    /// Number of coordinates q.
    dim: usize,
}

/// The full unknowns and residual at one reduced point, and the weights of its map.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Full unknowns [q_{n+1}, λ̄, μ].
    pub x: Vec<f64>,
    /// Full residual at `x`, without the eliminated constraints' rows and forces.
    pub r: Vec<f64>,
    /// q_{n+1} − q_n of the coordinates, computed as steps ([`Reduction::expand`]).
    pub dq: Vec<f64>,
    /// Φ(q_n) of each tree centre's joint row, a x_n + c + Σ g_t q_{t,n}.
    offsets: Vec<f64>,
    /// Per entry of the map: the left weight (the turn at the mid-point, which projects the
    /// rows) and the right weight (∂q_{n+1}/∂u).
    left: Vec<f64>,
    right: Vec<f64>,
    /// The coordinates' rows with the tree centres' carried onto those they follow from.
    carried: Vec<f64>,
    /// Per rotor 2/(1 + τ²) = ∂φ/∂τ at the expanded point (the turn's sine is τ times it).
    turn_rates: Vec<f64>,
    /// The reduced point `x` and `r` belong to (empty before the first evaluation).
    at: Vec<f64>,
}

/// What each full unknown is in the reduced step.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    /// Kept as it is.
    Kept,
    /// Out of the iteration (an eliminated multiplier, a left-out angle).
    Gone,
    /// A component of rotor k's directors.
    Director(usize),
    /// A centre coordinate given by a tree joint's row.
    Centre,
}

impl Reduction {
    /// The reduction of `system`'s planar rotors, trees and passive angles, `None` without
    /// any; `row_of(k)` is the first row of constraint k, `residual_scale` the full
    /// coordinates' 1/(2 M).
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
        let trees = tree::tree_joints(system);
        let full = n + system.constraint_count() + system.actuators.len();
        let mut role = vec![Role::Kept; full];
        let mut eliminated = Vec::new();
        let mut gone = |constraint: usize, role: &mut [Role]| {
            let row = n + row_of(constraint);
            role[row..row + system.constraints[constraint].rows()].fill(Role::Gone);
            eliminated.push(constraint);
        };
        for p in &passive {
            gone(p.constraint, &mut role);
            role[p.theta] = Role::Gone;
        }
        for (k, r) in system.rotors.iter().enumerate() {
            gone(r.rigidity, &mut role);
            role[r.directors..r.directors + 4].fill(Role::Director(k));
        }
        let mut dependents = Vec::new();
        let mut terms = Vec::new();
        let mut slopes = Vec::new();
        let mut joints = Vec::new();
        for j in &trees {
            gone(j.constraint, &mut role);
            let mut pair = [0; 2];
            for (slot, recipe) in pair.iter_mut().zip(&j.rows) {
                *slot = dependents.len();
                role[recipe.coordinate] = Role::Centre;
                let first = terms.len();
                terms.extend_from_slice(&recipe.terms);
                slopes.extend(recipe.terms.iter().map(|t| -t.1 / recipe.coefficient));
                dependents.push(Dependent {
                    coordinate: recipe.coordinate,
                    coefficient: recipe.coefficient,
                    inverse: 1.0 / recipe.coefficient,
                    constant: recipe.constant,
                    terms: first..terms.len(),
                });
            }
            joints.push(Joint {
                dependents: pair,
                multiplier: n + row_of(j.constraint),
            });
        }
        let mut reduction = Self {
            ptr: Vec::new(),
            index: Vec::new(),
            unit: Vec::new(),
            runs: Vec::new(),
            slots: Vec::new(),
            passive,
            dependents,
            terms,
            slopes,
            updates: Vec::new(),
            joints,
            eliminated,
            coordinates: 0,
            unknowns: 0,
            residual_scale: Vec::new(),
            dim: n,
        };
        let rigidity: Vec<usize> = system
            .rotors
            .iter()
            .map(|r| n + row_of(r.rigidity))
            .collect();
        reduction.number(system, &role, (residual_scale, &rigidity));
        assert!(
            reduction.indices_valid(),
            "the reduction's indices are in range"
        );
        Some(reduction)
    }

    /// Whether every index that [`Reduction::expand`], [`Reduction::matrix_weights`] and
    /// [`Reduction::project`] read without checks is in range for a frame of this reduction
    /// (checked once, when it is made: those loops are a sixth of a step on short chains, and
    /// their checks a third of their instructions).
    fn indices_valid(&self) -> bool {
        let (full, entries, n) = (self.ptr.len() - 1, self.index.len(), self.dim);
        let one_entry = |i: usize| {
            i < full && self.ptr[i] < self.ptr[i + 1] && self.ptr[i + 1] as usize <= entries
        };
        let slots = (self.slots.iter()).all(|s| {
            s.directors + 3 < n
                && s.angle < self.unknowns
                && (s.directors..s.directors + 4).all(one_entry)
        });
        let dependents = self.dependents.iter().all(|d| {
            let terms = self.terms.get(d.terms.clone());
            d.coordinate < n && terms.is_some_and(|t| t.iter().all(|&(t, _)| t < n))
        });
        let updates = (self.updates.iter())
            .all(|&(to, from, _)| ((to & !FIRST) as usize) < entries && (from as usize) < entries);
        let sizes = n <= full && self.slopes.len() == self.terms.len();
        slots && dependents && updates && sizes
    }

    /// Panics unless `frame` has the sizes of this reduction's frames: with
    /// [`Reduction::indices_valid`], what lets the loops index without checks.
    fn check_frame(&self, frame: &Frame) {
        let (full, entries, n) = (self.ptr.len() - 1, self.index.len(), self.dim);
        assert!(
            [frame.x.len(), frame.r.len()] == [full; 2]
                && [frame.dq.len(), frame.carried.len()] == [n; 2]
                && [frame.left.len(), frame.right.len()] == [entries; 2]
                && frame.turn_rates.len() == self.slots.len()
                && frame.offsets.len() == self.dependents.len(),
            "a frame of this reduction's sizes"
        );
    }

    /// The reduced indices of the kept unknowns and angles, the entries of every full unknown
    /// and the weight updates of the tree centres (`rigidity`: each rotor's first rigidity
    /// multiplier).
    fn number(&mut self, system: &System, role: &[Role], (scale, rigidity): (&[f64], &[usize])) {
        let n = system.dim();
        let mut own = vec![u32::MAX; role.len()];
        let mut next = 0u32;
        for (i, r) in role.iter().enumerate() {
            if i == n {
                self.coordinates = next as usize;
            }
            match *r {
                Role::Kept => {
                    if i < n {
                        self.residual_scale.push(scale[i]);
                    }
                }
                Role::Director(k) if system.rotors[k].directors == i => {
                    self.slots.push(Slot {
                        directors: i,
                        angle: next as usize,
                        multipliers: rigidity[k],
                    });
                    // The angle's row is Σ J d_mid · r_d: its mass is E1 + E2.
                    let inertia = 1.0 / (2.0 * scale[i]) + 1.0 / (2.0 * scale[i + 2]);
                    self.residual_scale.push(1.0 / (2.0 * inertia));
                }
                _ => continue,
            }
            own[i] = next;
            next += 1;
        }
        if role.len() == n {
            self.coordinates = next as usize;
        }
        self.unknowns = next as usize;
        // Each full unknown's entries: its own, its rotor's angle, or its centre's fan.
        let mut entries: Vec<Vec<u32>> = vec![Vec::new(); role.len()];
        for (i, r) in role.iter().enumerate() {
            match *r {
                Role::Kept => entries[i].push(own[i]),
                Role::Director(k) => entries[i].push(own[system.rotors[k].directors]),
                _ => {}
            }
        }
        for d in &self.dependents {
            let mut fan: Vec<u32> = self.terms[d.terms.clone()]
                .iter()
                .flat_map(|&(t, _)| entries[t].iter().copied())
                .collect();
            fan.sort_unstable();
            fan.dedup();
            entries[d.coordinate] = fan;
        }
        self.ptr.push(0);
        assert!(
            entries.iter().map(Vec::len).sum::<usize>() < FIRST as usize,
            "fewer than 2³¹ entries"
        );
        for (i, e) in entries.iter().enumerate() {
            self.index.extend_from_slice(e);
            let constant = if role[i] == Role::Kept { 1.0 } else { 0.0 };
            self.unit.extend(e.iter().map(|_| constant));
            self.ptr.push(self.index.len() as u32);
        }
        let mut set = vec![false; self.index.len()];
        for d in &self.dependents {
            let target = self.ptr[d.coordinate] as usize..self.ptr[d.coordinate + 1] as usize;
            let terms = self.terms[d.terms.clone()]
                .iter()
                .zip(&self.slopes[d.terms.clone()]);
            for (&(t, _), &slope) in terms {
                for e in self.range(t) {
                    let at = self.index[target.clone()]
                        .binary_search(&self.index[e])
                        .expect("a centre depends on every unknown of its terms");
                    let to = target.start + at;
                    let first = if set[to] { 0 } else { FIRST };
                    set[to] = true;
                    self.updates.push((to as u32 | first, e as u32, slope));
                }
            }
        }
        self.runs = kept_runs(role, &own, n);
    }

    /// Full unknown i's entries.
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.ptr[i + 1] as usize
    }

    /// Number of reduced unknowns.
    pub fn unknowns(&self) -> usize {
        self.unknowns
    }

    /// Number of reduced coordinates (the rows scaled as momentum rows).
    pub fn coordinates(&self) -> usize {
        self.coordinates
    }

    /// The constraints eliminated: the rotors' rigidity, the left-out angles' and the tree
    /// joints.
    pub fn eliminated(&self) -> impl Iterator<Item = usize> + '_ {
        self.eliminated.iter().copied()
    }

    /// The reduced guess from the guesses of q_{n+1}, λ̄ and μ, set into `frame` (made on
    /// first use): τ of the turn of d_{1,n} towards the guessed d_{1,n+1},
    /// tan(φ/2) = sin φ/(1 + cos φ), the kept coordinates as steps from q_n, and each tree
    /// centre's Φ(q_n) into the frame.
    pub fn start(&self, q0: &[f64], guesses: [&[f64]; 3], frame: &mut Option<Frame>) -> Vec<f64> {
        let mut u = Vec::new();
        self.start_into(q0, guesses, frame, &mut u);
        u
    }

    /// [`Reduction::start`] into `u` (its storage reused).
    pub fn start_into(
        &self,
        q0: &[f64],
        guesses: [&[f64]; 3],
        frame: &mut Option<Frame>,
        u: &mut Vec<f64>,
    ) {
        let full = self.ptr.len() - 1;
        let frame = frame.get_or_insert_with(|| Frame {
            x: vec![0.0; full],
            r: vec![0.0; full],
            dq: vec![0.0; q0.len()],
            offsets: vec![0.0; self.dependents.len()],
            left: self.unit.clone(),
            right: self.unit.clone(),
            carried: vec![0.0; q0.len()],
            turn_rates: vec![0.0; self.slots.len()],
            at: Vec::new(),
        });
        let mut offset = 0;
        for g in guesses {
            frame.x[offset..offset + g.len()].copy_from_slice(g);
            offset += g.len();
        }
        let x = &frame.x;
        let n = q0.len();
        u.clear();
        u.resize(self.unknowns, 0.0);
        for &(f, r, len) in &self.runs {
            if f < n {
                for k in 0..len {
                    u[r + k] = x[f + k] - q0[f + k];
                }
            } else {
                u[r..r + len].copy_from_slice(&x[f..f + len]);
            }
        }
        for slot in &self.slots {
            let (d0, d) = (&q0[slot.directors..], &x[slot.directors..]);
            let (c, s) = (d0[0] * d[0] + d0[1] * d[1], d0[0] * d[1] - d0[1] * d[0]);
            u[slot.angle] = s / ((c * c + s * s).sqrt() + c);
        }
        for (d, offset) in self.dependents.iter().zip(frame.offsets.iter_mut()) {
            let sum: f64 = self.terms[d.terms.clone()]
                .iter()
                .map(|&(t, g)| g * q0[t])
                .sum();
            *offset = d.coefficient * q0[d.coordinate] + d.constant + sum;
        }
    }

    /// The entries of the guesses of q_{n+1} and λ̄ that [`Reduction::start`] and the closing
    /// read, ascending (`n` coordinates, `m` constraint rows): the kept coordinates and
    /// multipliers, each rotor's d1 (its turn) and the left-out angles (their branch). The
    /// others follow from the reduced unknowns or are recovered after convergence.
    pub fn guess_reads(&self, n: usize, m: usize) -> (Entries, Entries) {
        let mut q: Vec<usize> = (self.slots.iter())
            .flat_map(|s| [s.directors, s.directors + 1])
            .collect();
        q.extend(self.passive.iter().map(|p| p.theta));
        let mut lambda = Vec::new();
        for &(f, _, len) in &self.runs {
            for i in f..f + len {
                match i {
                    i if i < n => q.push(i),
                    i if i < n + m => lambda.push(i - n),
                    _ => {}
                }
            }
        }
        q.sort_unstable();
        // Each entry once: a rotor's directors, a left-out angle and a kept coordinate are
        // different unknowns, and the runs ascend.
        let ascending = |list| Entries::new(list).expect("the read entries ascend strictly");
        (ascending(q), ascending(lambda))
    }

    /// 1/(2 M) of each reduced coordinate's row: a kept coordinate's own, an angle's
    /// 1/(2 (E1 + E2)) (its body's directors'), as the full step scales them: the rows of a
    /// tree's angles also carry the forces on the centres that follow them, but the iteration
    /// is held to the full step's stopping rule, and so to its energy balance.
    pub fn residual_scale(&self) -> &[f64] {
        &self.residual_scale
    }

    /// Sets the frame's full unknowns, their steps q_{n+1} − q_n and the directors' left
    /// weights to the reduced point `u`: d_{n+1} = R(φ) d_n, left weights J d_{n+1/2}, and the
    /// tree centres from their joints, in the order of the trees. The steps are computed as such, not as
    /// differences of positions: the inertia terms 2M(q_{n+1} − q_n − Δt v_n)/Δt² amplify a
    /// rounding of q_{n+1} by 2/Δt², and a centre that follows a chain of joints would carry
    /// the roundings of all of them into the angles' rows, a noise above the stopping
    /// tolerance. Each centre's step also takes up its joint's residual Φ(q_n), so the joints
    /// do not drift.
    pub fn expand(&self, q0: &[f64], u: &[f64], frame: &mut Frame) {
        self.check_frame(frame);
        assert!(
            q0.len() == self.dim && u.len() >= self.unknowns,
            "q_n and u of this size"
        );
        let n = frame.dq.len();
        for &(f, r, len) in &self.runs {
            if f < n {
                frame.dq[f..f + len].copy_from_slice(&u[r..r + len]);
                let steps = frame.dq[f..f + len].iter().zip(&q0[f..f + len]);
                for (x, (d, q)) in frame.x[f..f + len].iter_mut().zip(steps) {
                    *x = q + d;
                }
            } else {
                frame.x[f..f + len].copy_from_slice(&u[r..r + len]);
            }
        }
        // The turn rates first, in a loop of their own: the divisions then follow one another
        // instead of each waiting in the turn's dependency chain.
        for (s, rate) in self.slots.iter().zip(&mut frame.turn_rates) {
            // SAFETY (here and below): the indices are in range (indices_valid) for vectors
            // of these sizes (check_frame and the assertion above).
            let tau = unsafe { *u.get_unchecked(s.angle) };
            *rate = 2.0 / (1.0 + tau * tau);
        }
        for (s, &rate) in self.slots.iter().zip(&frame.turn_rates) {
            let tau = unsafe { *u.get_unchecked(s.angle) };
            let sine = tau * rate;
            // cos φ − 1 = −τ sin φ, without the cancellation of 1 − 2τ²/(1 + τ²) − 1.
            let versine = -tau * sine;
            for d in [s.directors, s.directors + 2] {
                unsafe {
                    let old = [*q0.get_unchecked(d), *q0.get_unchecked(d + 1)];
                    let step = [
                        versine * old[0] - sine * old[1],
                        versine * old[1] + sine * old[0],
                    ];
                    *frame.dq.get_unchecked_mut(d) = step[0];
                    *frame.dq.get_unchecked_mut(d + 1) = step[1];
                    *frame.x.get_unchecked_mut(d) = old[0] + step[0];
                    *frame.x.get_unchecked_mut(d + 1) = old[1] + step[1];
                    let e = *self.ptr.get_unchecked(d) as usize;
                    let f = *self.ptr.get_unchecked(d + 1) as usize;
                    *frame.left.get_unchecked_mut(e) = -(old[1] + 0.5 * step[1]);
                    *frame.left.get_unchecked_mut(f) = old[0] + 0.5 * step[0];
                }
            }
        }
        for (d, &offset) in self.dependents.iter().zip(&frame.offsets) {
            let terms = unsafe { self.terms.get_unchecked(d.terms.clone()) };
            let dq = &frame.dq;
            let sum: f64 = (terms.iter())
                .map(|&(t, g)| g * unsafe { *dq.get_unchecked(t) })
                .sum();
            let step = -(offset + sum) * d.inverse;
            unsafe {
                *frame.dq.get_unchecked_mut(d.coordinate) = step;
                *frame.x.get_unchecked_mut(d.coordinate) = *q0.get_unchecked(d.coordinate) + step;
            }
        }
    }

    /// The frame's right weights 2/(1 + τ²) J d_{n+1}, and the tree centres' left and right
    /// weights, at the reduced point the frame was expanded to (the Newton matrix needs them,
    /// the residual not).
    pub fn matrix_weights(&self, frame: &mut Frame) {
        self.check_frame(frame);
        for (s, &w) in self.slots.iter().zip(&frame.turn_rates) {
            for d in [s.directors, s.directors + 2] {
                // SAFETY (here and below): the indices are in range (indices_valid) for
                // vectors of these sizes (check_frame).
                unsafe {
                    let e = *self.ptr.get_unchecked(d) as usize;
                    let f = *self.ptr.get_unchecked(d + 1) as usize;
                    *frame.right.get_unchecked_mut(e) = -w * *frame.x.get_unchecked(d + 1);
                    *frame.right.get_unchecked_mut(f) = w * *frame.x.get_unchecked(d);
                }
            }
        }
        let (left, right) = (&mut frame.left, &mut frame.right);
        for &(to, from, slope) in &self.updates {
            let (at, from) = ((to & !FIRST) as usize, from as usize);
            unsafe {
                let l = slope * *left.get_unchecked(from);
                let r = slope * *right.get_unchecked(from);
                let (left_at, right_at) = (left.get_unchecked_mut(at), right.get_unchecked_mut(at));
                if to & FIRST != 0 {
                    (*left_at, *right_at) = (l, r);
                } else {
                    *left_at += l;
                    *right_at += r;
                }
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

    /// The reduced residual T_Lᵀ r of the frame's full residual into `out`: the rows of the
    /// tree centres are first carried onto the rows they follow from (the transpose of
    /// [`Reduction::expand`]'s recursion, from the leaves in, into the frame's `carried`
    /// rows), then each angle's row is Σ J d_{n+1/2} · r_d over its body's directors.
    pub fn project(&self, frame: &mut Frame, out: &mut [f64]) {
        self.check_frame(frame);
        assert!(out.len() >= self.unknowns, "reduced unknowns of this size");
        let n = frame.carried.len();
        frame.carried.copy_from_slice(&frame.r[..n]);
        let carried = &mut frame.carried;
        for d in self.dependents.iter().rev() {
            // SAFETY (here and below): the indices are in range (indices_valid) for vectors
            // of these sizes (check_frame and the assertion above).
            unsafe {
                let f = *carried.get_unchecked(d.coordinate);
                let terms = self.terms.get_unchecked(d.terms.clone());
                let slopes = self.slopes.get_unchecked(d.terms.clone());
                for (&(t, _), &slope) in terms.iter().zip(slopes) {
                    *carried.get_unchecked_mut(t) += slope * f;
                }
            }
        }
        for &(f, r, len) in &self.runs {
            let from = if f < n {
                &carried[f..f + len]
            } else {
                &frame.r[f..f + len]
            };
            out[r..r + len].copy_from_slice(from);
        }
        for s in &self.slots {
            let d = s.directors;
            let weighted = |i: usize| unsafe {
                *frame
                    .left
                    .get_unchecked(*self.ptr.get_unchecked(i) as usize)
                    * *carried.get_unchecked(i)
            };
            unsafe { *out.get_unchecked_mut(s.angle) = (d..d + 4).map(weighted).sum() };
        }
    }

    /// Writes the multipliers of the tree joints (from the leaves in: each joint balances its
    /// body's centre rows, f_x + a λ = 0, and its forces go into the rows it acts on) and then
    /// the rigidity multipliers that balance the frame's director rows, f_{d1} + λ1 d1 + λ3 d2
    /// = 0 and f_{d2} + λ2 d2 + λ3 d1 = 0 at the mid-point (d1 ⟂ d2 there, |d1| = |d2|), into
    /// the frame's full unknowns.
    pub fn recover_multipliers(&self, frame: &mut Frame) {
        for j in self.joints.iter().rev() {
            for (k, &dep) in j.dependents.iter().enumerate() {
                let d = &self.dependents[dep];
                let lambda = -frame.r[d.coordinate] * d.inverse;
                frame.x[j.multiplier + k] = lambda;
                frame.r[d.coordinate] += d.coefficient * lambda;
                for &(t, g) in &self.terms[d.terms.clone()] {
                    frame.r[t] += g * lambda;
                }
            }
        }
        for s in &self.slots {
            let d = s.directors;
            // J d_mid = (−m_y, m_x) is the left weight, so m = (left_y, −left_x).
            let left = |k: usize| frame.left[self.ptr[k] as usize];
            let mid = |k: usize| [left(k + 1), -left(k)];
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

    /// Sets the multipliers [`Reduction::recover_multipliers`] would recover (the tree joints'
    /// and the rigidity multipliers) to NaN in the frame's full unknowns: not computed.
    pub fn forget_multipliers(&self, frame: &mut Frame) {
        for j in &self.joints {
            frame.x[j.multiplier..j.multiplier + 2].fill(f64::NAN);
        }
        for s in &self.slots {
            frame.x[s.multipliers..s.multipliers + 3].fill(f64::NAN);
        }
    }

    /// Adds the turn of the projection, ∂(J d_{n+1/2})/∂τ · r_d = −Σ_i d_{i,n+1}·r_{d_i}/(1 + τ²)
    /// over the body's directors (their rows carrying the tree centres' that follow them, as
    /// [`Reduction::project`] left them), to each angle's diagonal, at the reduced point of
    /// the frame's residual.
    pub fn add_curvature(&self, frame: &Frame, sink: &mut dyn Sink) {
        for (s, &rate) in self.slots.iter().zip(&frame.turn_rates) {
            let d = s.directors;
            let turn: f64 = (d..d + 4).map(|i| frame.x[i] * frame.carried[i]).sum();
            sink.add(s.angle, s.angle, -0.5 * rate * turn);
        }
    }

    /// Sets each left-out angle to the root of its constraint nearest its guess, Θ =
    /// atan2(b, a) + kπ with `ab(constraint, q_{n+1})` = (a, b), its multiplier to zero and
    /// its constraint's row of the frame's residual to a sin Θ − b cos Θ, which is zero where
    /// Θ is atan2's root itself (k = 0): there a sin Θ − b cos Θ would only measure the
    /// roundings of sin and cos.
    pub fn close_angles(
        &self,
        q0: &[f64],
        frame: &mut Frame,
        ab: impl Fn(usize, &[f64]) -> (f64, f64),
    ) {
        for p in &self.passive {
            let (a, b) = ab(p.constraint, &frame.x);
            let alpha = b.atan2(a);
            let guess = frame.x[p.theta];
            let t = (guess - alpha) / std::f64::consts::PI;
            // The branch of the guess (|t| < 1/2, the usual case): round(t) is ±0, without
            // the call round is on x86-64 before SSE4.1.
            let near = t.abs() < 0.5;
            let turns = if near { 0.0_f64.copysign(t) } else { t.round() };
            let theta = alpha + turns * std::f64::consts::PI;
            frame.x[p.theta] = theta;
            frame.dq[p.theta] = theta - q0[p.theta];
            frame.x[p.multiplier] = 0.0;
            frame.r[p.multiplier] = if near {
                0.0
            } else {
                let (sine, cosine) = theta.sin_cos();
                a * sine - b * cosine
            };
        }
    }

    /// The sink that takes the full Newton matrix's entries to the reduced one.
    pub fn sink<'a>(&'a self, frame: &'a Frame, inner: &'a mut dyn Sink) -> ReducedSink<'a> {
        ReducedSink {
            inner,
            reduction: self,
            frame,
        }
    }
}

/// Adds left_e right_f A_ij at (index_e, index_f) for every entry e of row i and f of column
/// j, dropping eliminated rows and columns (they have none).
pub struct ReducedSink<'a> {
    inner: &'a mut dyn Sink,
    reduction: &'a Reduction,
    frame: &'a Frame,
}

impl Sink for ReducedSink<'_> {
    fn add(&mut self, row: usize, col: usize, value: f64) {
        let (red, f) = (self.reduction, self.frame);
        let (rows, cols) = (red.range(row), red.range(col));
        if rows.is_empty() || cols.is_empty() {
            return;
        }
        // SAFETY: the ranges ascend within the entries (`number`), and a frame's weights have
        // one value per entry (`start`).
        let (row_entries, col_entries) = unsafe {
            (
                (
                    red.index.get_unchecked(rows.clone()),
                    f.left.get_unchecked(rows),
                ),
                (
                    red.index.get_unchecked(cols.clone()),
                    f.right.get_unchecked(cols),
                ),
            )
        };
        self.inner.add_outer(row_entries, col_entries, value);
    }

    fn add_diagonal(&mut self, diagonal: &[f64], scale: f64) {
        let (red, f) = (self.reduction, self.frame);
        let map = WeightedMap {
            ptr: &red.ptr,
            index: &red.index,
            left: &f.left,
            right: &f.right,
        };
        self.inner.add_mapped_diagonal(&map, diagonal, scale);
    }
}

/// The full unknowns kept as they are, as runs of consecutive indices on both sides (`own`
/// their reduced indices).
fn kept_runs(role: &[Role], own: &[u32], n: usize) -> Vec<(usize, usize, usize)> {
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (i, &k) in own.iter().enumerate() {
        if role[i] != Role::Kept {
            continue;
        }
        let k = k as usize;
        match runs.last_mut() {
            Some((f, r, len)) if *f + *len == i && *r + *len == k && i != n => *len += 1,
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
