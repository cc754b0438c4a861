//! The joints whose constraints a planar tree's positions can follow from: nodal
//! reparametrisation (Betsch and Leyendecker). A revolute joint of planar bodies p and k is
//! linear in q, x_k + X_k·d_k − x_p − X_p·d_p = 0 row by row; solved for body k's centre it
//! gives x_k as a linear function of the parent's centre and both bodies' directors. Grown from
//! the ground outwards, every body of a tree but its roots gets its centre from its parent
//! joint, which leaves the step with its multipliers (its null space is spanned by the turns of
//! the bodies, so projecting the momentum rows on it removes them). A joint that closes a loop,
//! or whose body would depend on more than [`FAN_LIMIT`] reduced unknowns, stays a constraint.

use std::collections::VecDeque;

use crate::math::quadratic::Quadratic;
use crate::model::System;

/// The most reduced unknowns a body's centre may depend on. The reduced Newton matrix couples
/// every pair of them, so a chain's block of that many bodies is dense; past it a body becomes
/// the root of a new block (its centre an unknown, its joint a constraint), which keeps the
/// cost per step linear in the number of bodies. Valgrind's instructions per step of
/// `servodyn bench --one N` at limits 5, 6, 7, 8 and 10: N = 10 67.2k, 61.7k, 62.6k, 64.3k,
/// 63.2k; N = 30 209k, 201k, 203k, 207k, 218k (and at 4, 12 and 24, before the sink's last
/// changes, more than at 6 at N = 10, 30 and 100).
pub const FAN_LIMIT: usize = 6;

/// One row of an eliminated joint, a x_i + Σ g_t q_t + c = 0, which gives the coordinate x_i.
#[derive(Debug, Clone)]
pub struct Recipe {
    /// The coordinate x_i it gives (a body's centre, one component).
    pub coordinate: usize,
    /// a.
    pub coefficient: f64,
    /// c.
    pub constant: f64,
    /// The other terms (q_t, g_t).
    pub terms: Vec<(usize, f64)>,
}

/// A joint eliminated by the tree: its constraint, its two rows and the body they place.
#[derive(Debug, Clone)]
pub struct TreeJoint {
    /// Index of the constraint in the system.
    pub constraint: usize,
    /// Its rows, solved for the placed body's centre.
    pub rows: [Recipe; 2],
}

/// What the growth of the tree knows of a rotor's centre.
#[derive(Debug, Clone, PartialEq)]
enum Placed {
    /// Not yet reached.
    No,
    /// An unknown of the step (a root), itself the one thing it depends on.
    Root,
    /// Given by a joint; the reduced unknowns it depends on, as full indices (a rotor's d1x
    /// for its angle, a root's centre coordinates for themselves).
    By(Vec<usize>),
}

/// A joint row's coordinates with their coefficients summed, zero ones dropped.
fn merged(f: &Quadratic) -> Vec<(usize, f64)> {
    let mut terms: Vec<(usize, f64)> = Vec::new();
    for &(k, g) in &f.linear {
        match terms.iter_mut().find(|t| t.0 == k) {
            Some(t) => t.1 += g,
            None => terms.push((k, g)),
        }
    }
    terms.retain(|t| t.1 != 0.0);
    terms
}

/// The rows of constraint `functions` solved for the centre at `position` (x in row 0, y in
/// row 1), if they are linear and each row holds its own component only.
fn recipes(functions: &[Quadratic], position: usize) -> Option<[Recipe; 2]> {
    if functions.len() != 2 || functions.iter().any(|f| !f.bilinear.is_empty()) {
        return None;
    }
    let row = |r: usize| {
        let mut terms = merged(&functions[r]);
        let own = terms.iter().position(|t| t.0 == position + r)?;
        if terms.iter().any(|t| t.0 == position + 1 - r) {
            return None;
        }
        let (coordinate, coefficient) = terms.remove(own);
        Some(Recipe {
            coordinate,
            coefficient,
            constant: functions[r].constant,
            terms,
        })
    };
    Some([row(0)?, row(1)?])
}

/// A candidate: constraint `constraint` placing rotor `body`, the other rotors whose centres
/// it reads.
struct Candidate {
    constraint: usize,
    body: usize,
    rows: [Recipe; 2],
    reads: Vec<usize>,
}

/// Which rotor each coordinate is a centre or director component of.
struct Owners {
    position: Vec<Option<usize>>,
    director: Vec<Option<usize>>,
}

impl Owners {
    fn new(system: &System) -> Self {
        let n = system.dim();
        let (mut position, mut director) = (vec![None; n], vec![None; n]);
        for (b, r) in system.rotors.iter().enumerate() {
            position[r.position..r.position + 2].fill(Some(b));
            director[r.directors..r.directors + 4].fill(Some(b));
        }
        Self { position, director }
    }
}

/// Every (constraint, rotor) pair where the constraint's rows give the rotor's centre from
/// rotor coordinates only.
fn candidates(system: &System, owners: &Owners) -> Vec<Candidate> {
    let mut out = Vec::new();
    for (k, c) in system.constraints.iter().enumerate() {
        let Some(functions) = c.quadratic_functions() else {
            continue;
        };
        let support: Vec<usize> = functions.iter().flat_map(|f| f.support()).collect();
        if support
            .iter()
            .any(|&i| owners.position[i].is_none() && owners.director[i].is_none())
        {
            continue;
        }
        let mut bodies: Vec<usize> = support.iter().filter_map(|&i| owners.position[i]).collect();
        bodies.sort_unstable();
        bodies.dedup();
        for &b in &bodies {
            if let Some(rows) = recipes(functions, system.rotors[b].position) {
                let reads = bodies.iter().copied().filter(|&o| o != b).collect();
                out.push(Candidate {
                    constraint: k,
                    body: b,
                    rows,
                    reads,
                });
            }
        }
    }
    out
}

/// The reduced unknowns (as in [`Placed::By`]) a candidate's body would depend on, if every
/// rotor it reads is placed.
fn fan(system: &System, owners: &Owners, c: &Candidate, placed: &[Placed]) -> Option<Vec<usize>> {
    let mut out = Vec::new();
    for &(t, _) in c.rows.iter().flat_map(|r| &r.terms) {
        match (owners.position[t], owners.director[t]) {
            (Some(o), _) => match &placed[o] {
                Placed::No => return None,
                Placed::Root => out.push(t),
                Placed::By(fan) => out.extend_from_slice(fan),
            },
            (None, Some(b)) => out.push(system.rotors[b].directors),
            (None, None) => return None,
        }
    }
    out.sort_unstable();
    out.dedup();
    Some(out)
}

/// The joints eliminated by the trees of `system`'s rotors, each after the joints of the bodies
/// whose centres it reads (the order to evaluate them in).
pub fn tree_joints(system: &System) -> Vec<TreeJoint> {
    let owners = Owners::new(system);
    let all = candidates(system, &owners);
    let rotors = system.rotors.len();
    let mut waiting: Vec<Vec<usize>> = vec![Vec::new(); rotors];
    let mut queue = VecDeque::new();
    for (i, c) in all.iter().enumerate() {
        c.reads.iter().for_each(|&o| waiting[o].push(i));
        if c.reads.is_empty() {
            queue.push_back(i);
        }
    }
    let mut placed = vec![Placed::No; rotors];
    let mut used = vec![false; system.constraints.len()];
    let mut joints = Vec::new();
    let mut next_root = 0;
    loop {
        while let Some(i) = queue.pop_front() {
            let c = &all[i];
            if used[c.constraint] || placed[c.body] != Placed::No {
                continue;
            }
            let Some(f) = fan(system, &owners, c, &placed).filter(|f| f.len() <= FAN_LIMIT) else {
                continue;
            };
            placed[c.body] = Placed::By(f);
            used[c.constraint] = true;
            joints.push(TreeJoint {
                constraint: c.constraint,
                rows: c.rows.clone(),
            });
            queue.extend(&waiting[c.body]);
        }
        // Nothing more to place from what is placed: the next body not reached is a root.
        while next_root < rotors && placed[next_root] != Placed::No {
            next_root += 1;
        }
        if next_root == rotors {
            return joints;
        }
        placed[next_root] = Placed::Root;
        queue.extend(&waiting[next_root]);
    }
}
