//! The consistent start of servo problems (`[start]`): which quantities are held while the
//! initial state is moved onto the path, and the solve itself.

use serde::Deserialize;

use crate::math::linalg::{DenseMatrix, extend_orthonormal};
use crate::math::quadratic::Quadratic;
use crate::model::mechanism::{BodyRef, StartMove};
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;
use crate::scheme::start::{Hold, consistent_start};

/// Settings of the consistent-start solve of servo problems.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Joint names (their coordinate is held) or body names (their orientation is held);
    /// default: every joint coordinate without an actuator that the constraints, the servo
    /// equations and the holds before it leave free.
    pub hold: Option<Vec<String>>,
}

/// The orientation of a body held: w⊥·d1 = 0 in the plane (w the initial d1), and
/// d1·d2⁰ = d1·d3⁰ = d2·d3⁰ = 0 in space (d_i⁰ the initial directors).
fn orientation_holds(name: &str, body: BodyRef, cx: &Context) -> Vec<Hold> {
    let hold = |function: Quadratic| Hold {
        name: name.to_string(),
        function,
    };
    match body {
        BodyRef::Planar(i) => {
            let b = &cx.mech.bodies[i];
            let (c, s) = (cx.q0[b.offset + 2], cx.q0[b.offset + 3]);
            let d1 = b.vector([1.0, 0.0]);
            vec![hold(
                d1[0].clone().scaled(-s).plus(&d1[1].clone().scaled(c)),
            )]
        }
        BodyRef::Spatial(i) => {
            let b = &cx.mech.spatial[i];
            let director = |k: usize| {
                let mut e = [0.0; 3];
                e[k] = 1.0;
                b.vector(e)
            };
            let initial = |k: usize| -> Vec<Quadratic> {
                director(k)
                    .iter()
                    .map(|x| Quadratic::constant(x.value(&cx.q0)))
                    .collect()
            };
            [(0, 1), (0, 2), (1, 2)]
                .iter()
                .map(|&(i, k)| hold(Quadratic::dot(&director(i), &initial(k))))
                .collect()
        }
    }
}

/// The rows of the start solve's Jacobian at q0: constraints, then servo equations.
fn start_rows(cx: &Context) -> Vec<Vec<f64>> {
    let t0 = cx.span[0];
    let (n, m, k) = (
        cx.sys.dim(),
        cx.sys.constraint_count(),
        cx.sys.servo_count(),
    );
    let mut j = DenseMatrix::zeros(m + k, n);
    cx.sys.add_jacobian(&cx.q0, 0, 0, &mut j);
    cx.sys.add_servo_jacobian(&cx.q0, t0, m, &mut j);
    (0..m + k)
        .map(|r| (0..n).map(|c| j.get(r, c)).collect())
        .collect()
}

/// The default holds: every coordinate without an actuator, in order, as long as it is
/// independent of the constraints, the servo equations and the holds before it (a closed
/// loop or a servo on a joint coordinate already fixes some of them).
fn default_holds(cx: &Context) -> Vec<Hold> {
    let mut basis = Vec::new();
    for row in start_rows(cx) {
        extend_orthonormal(&mut basis, row);
    }
    let mut holds = Vec::new();
    for a in &cx.mech.coordinates {
        if cx
            .sys
            .actuators
            .iter()
            .any(|x| x.coordinate == a.coordinate)
        {
            continue;
        }
        let mut row = vec![0.0; cx.sys.dim()];
        row[a.coordinate] = 1.0;
        if extend_orthonormal(&mut basis, row) {
            holds.push(Hold {
                name: a.joint.clone(),
                function: Quadratic::coordinate(a.coordinate, 1.0),
            });
        }
    }
    holds
}

/// The held quantities: as listed (a body's orientation by those of its equations that the
/// constraints, the servo equations and the holds before it leave free), or the default ones.
fn holds(spec: &StartSpec, cx: &Context) -> Result<Vec<Hold>, ScenarioError> {
    let Some(names) = &spec.hold else {
        return Ok(default_holds(cx));
    };
    let mut basis = Vec::new();
    for row in start_rows(cx) {
        extend_orthonormal(&mut basis, row);
    }
    let mut free = |h: &Hold| {
        let mut g = vec![0.0; cx.sys.dim()];
        h.function.add_gradient(&cx.q0, 1.0, &mut g);
        extend_orthonormal(&mut basis, g)
    };
    let mut holds = Vec::new();
    for (i, name) in names.iter().enumerate() {
        if names[..i].contains(name) {
            return Err(cx.err("start.hold", format!("`{name}` is held twice")));
        }
        let candidates = if let Some(a) = cx.mech.coordinate(name) {
            vec![Hold {
                name: name.clone(),
                function: Quadratic::coordinate(a.coordinate, 1.0),
            }]
        } else if let Ok(Some(body)) = cx.body("start.hold", name) {
            orientation_holds(name, body, cx)
        } else {
            return Err(cx.err(
                "start.hold",
                format!("`{name}` is neither a joint with an augmented coordinate nor a body"),
            ));
        };
        let kept: Vec<Hold> = candidates.into_iter().filter(|h| free(h)).collect();
        if kept.is_empty() {
            return Err(cx.err(
                "start.hold",
                format!("`{name}` is fixed already by the joints, the servo equations and the holds before it: hold something else, or nothing"),
            ));
        }
        holds.extend(kept);
    }
    Ok(holds)
}

/// Moves the initial state of a servo problem onto the path, the held quantities kept.
pub(crate) fn solve(spec: &StartSpec, t0: f64, cx: &mut Context) -> Result<(), ScenarioError> {
    if cx.sys.servos.is_empty() {
        return Ok(());
    }
    let holds = holds(spec, cx)?;
    let before: Vec<f64> = cx
        .mech
        .coordinates
        .iter()
        .map(|a| cx.q0[a.coordinate])
        .collect();
    consistent_start(&cx.sys, &mut cx.q0, &mut cx.v0, t0, &holds)
        .map_err(|e| cx.check.err("servos", e))?;
    cx.mech.start_moves = cx
        .mech
        .coordinates
        .iter()
        .zip(before)
        .map(|(a, before)| StartMove {
            coordinate: a.clone(),
            before,
            after: cx.q0[a.coordinate],
        })
        .collect();
    Ok(())
}
