//! Planar director bodies (`[[bodies]]`): their spec, their coordinates, their initial pose
//! (explicit, or placed later by a joint), and their drawing.

use nalgebra::Vector2;
use serde::Deserialize;

use crate::model::bodies::planar::{PlanarBody, PlanarPose};
use crate::model::mechanism::BodyRef;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// A uniform bar, `bar = { length, width }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarSpec {
    /// The `bar` key `length` (see `trajectories/README.md`).
    pub length: f64,
    /// The `bar` key `width` (see `trajectories/README.md`).
    pub width: f64,
}

/// A `[[bodies]]` entry: a planar rigid body.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[bodies]]` key `mass` (see `trajectories/README.md`).
    pub mass: f64,
    /// The `[[bodies]]` key `euler` (see `trajectories/README.md`).
    pub euler: Option<[f64; 2]>,
    /// The `[[bodies]]` key `bar` (see `trajectories/README.md`).
    pub bar: Option<BarSpec>,
    /// The `[[bodies]]` key `position` (see `trajectories/README.md`).
    pub position: Option<[f64; 2]>,
    /// The `[[bodies]]` key `angle` (see `trajectories/README.md`).
    pub angle: Option<f64>,
    /// The `[[bodies]]` key `angle_deg` (see `trajectories/README.md`).
    pub angle_deg: Option<f64>,
    /// The `[[bodies]]` key `velocity` (see `trajectories/README.md`).
    pub velocity: Option<[f64; 2]>,
    /// The `[[bodies]]` key `omega` (see `trajectories/README.md`).
    pub omega: Option<f64>,
}

/// Adds the body's coordinates: the Euler tensor values from `euler` or from a uniform bar.
pub(crate) fn declare(b: &BodySpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("bodies[{}].{k}", b.name);
    let check = cx.check;
    let mass = check.positive(&key("mass"), b.mass)?;
    let euler = match (&b.euler, &b.bar) {
        (Some(e), None) => [
            check.positive(&key("euler"), e[0])?,
            check.positive(&key("euler"), e[1])?,
        ],
        (None, Some(bar)) => {
            let l = check.positive(&key("bar.length"), bar.length)?;
            let w = check.positive(&key("bar.width"), bar.width)?;
            // Uniform bar with its long axis along d2: E1 = M w²/12, E2 = M l²/12.
            [mass * w * w / 12.0, mass * l * l / 12.0]
        }
        (Some(_), Some(_)) => {
            return Err(check.err(key("euler"), "give either `euler` or `bar`, not both"));
        }
        (None, None) => {
            return Err(check.err(
                key("euler"),
                "missing: give the Euler tensor values `euler = [E1, E2]` or `bar = { length, width }`",
            ));
        }
    };
    cx.add_planar(PlanarBody {
        name: b.name.clone(),
        offset: cx.sys.dim(),
        mass,
        euler,
    });
    Ok(())
}

/// The body's explicit initial pose, if it has a `position`; without one its pose comes from
/// a joint, and `angle`, `velocity` and `omega` are refused.
pub(crate) fn explicit_pose(
    b: &BodySpec,
    cx: &Context,
) -> Result<Option<PlanarPose>, ScenarioError> {
    let key = |k: &str| format!("bodies[{}].{k}", b.name);
    let check = cx.check;
    let angle = check.angle(&key("angle"), b.angle, b.angle_deg)?;
    let Some(p) = b.position else {
        for (k, present) in [
            ("angle", angle.is_some()),
            ("velocity", b.velocity.is_some()),
            ("omega", b.omega.is_some()),
        ] {
            if present {
                return Err(check.err(
                    key(k),
                    "only used with `position`; a body placed by a joint takes the joint's initial value and rate",
                ));
            }
        }
        return Ok(None);
    };
    check.finite_all(&key("position"), &p)?;
    let v = b.velocity.unwrap_or([0.0; 2]);
    check.finite_all(&key("velocity"), &v)?;
    Ok(Some(PlanarPose {
        position: Vector2::new(p[0], p[1]),
        angle: angle.unwrap_or(0.0),
        velocity: Vector2::new(v[0], v[1]),
        omega: check.finite(&key("omega"), b.omega.unwrap_or(0.0))?,
    }))
}

/// Writes every planar body's initial pose into (q0, v0); each must have been placed.
pub(crate) fn set_states(specs: &[BodySpec], cx: &mut Context) -> Result<(), ScenarioError> {
    for (i, b) in specs.iter().enumerate() {
        let Some(pose) = cx.poses[i] else {
            return Err(cx.err(
                format!("bodies[{}].position", b.name),
                "no initial pose: give `position` (and `angle`), or make the body the child of a joint with an initial value whose parent is placed",
            ));
        };
        let body = &cx.mech.bodies[i];
        let (q, v) = body.state(&pose);
        let o = body.offset;
        cx.q0[o..o + 6].copy_from_slice(&q);
        cx.v0[o..o + 6].copy_from_slice(&v);
    }
    Ok(())
}

/// Every planar body's drawing: the equivalent uniform bar along its long axis
/// (E_long = M l²/12), with spokes from the centre of mass to joint points off that axis.
pub(crate) fn draw_outlines(cx: &mut Context) {
    for (i, body) in cx.mech.bodies.iter().enumerate() {
        let [e1, e2] = body.euler;
        let (axis, e_long) = if e2 >= e1 { (1, e2) } else { (0, e1) };
        let half = 0.5 * (12.0 * e_long / body.mass).sqrt();
        let end = |sgn: f64| {
            let mut x = [0.0; 2];
            x[axis] = sgn * half;
            x
        };
        let mut outline = vec![vec![end(-1.0), end(1.0)]];
        let here = Some(BodyRef::Planar(i));
        let points = cx.mech.joints.iter().flat_map(|j| {
            let mut v = Vec::new();
            if j.parent == here {
                v.push([j.parent_point[0], j.parent_point[1]]);
            }
            if Some(j.child) == here {
                v.push([j.child_point[0], j.child_point[1]]);
            }
            v
        });
        for p in points {
            // Tables round E, so "on the axis" allows a small tolerance.
            let tol = 1e-3 * half + 1e-9;
            if p[1 - axis].abs() > tol || p[axis].abs() > half + tol {
                outline.push(vec![[0.0, 0.0], p]);
            }
        }
        cx.mech.outlines.push(outline);
    }
}
