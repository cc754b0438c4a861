//! Servo constraints (`[[servos]]`): a body point, a particle or a joint coordinate follows
//! a path (a rest-to-rest poly9 segment or a chain of them through waypoints).

use crate::math::num;
use serde::Deserialize;

use crate::math::quadratic::Quadratic;
use crate::model::mechanism::ServoRecord;
use crate::model::servo::PointServo;
use crate::model::servo::path::{Path as ServoPath, Waypoint};
use crate::scenario::context::Context;
use crate::scenario::error::{Check, ScenarioError};

/// A servo constraint: a body point, a particle or a joint coordinate follows a path.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[servos]]` key `body` (see `trajectories/README.md`).
    pub body: Option<String>,
    /// The `[[servos]]` key `point` (see `trajectories/README.md`).
    pub point: Option<Vec<f64>>,
    /// The `[[servos]]` key `particle` (see `trajectories/README.md`).
    pub particle: Option<String>,
    /// A joint whose relative coordinate (angle or slide) follows a one-dimensional path.
    pub joint: Option<String>,
    /// The `[[servos]]` key `path` (see `trajectories/README.md`).
    pub path: PathSpec,
    /// Weight of the servo equations in the torque-limited step (default 1).
    pub weight: Option<f64>,
}

/// A rest-to-rest path `from` → `to` on [t1, t2], or a chain of such segments through
/// `waypoints`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// The key of a servo `path` `from` (see `trajectories/README.md`).
    pub from: Option<Vec<f64>>,
    /// The key of a servo `path` `to` (see `trajectories/README.md`).
    pub to: Option<Vec<f64>>,
    /// The key of a servo `path` `t1` (see `trajectories/README.md`).
    pub t1: Option<f64>,
    /// The key of a servo `path` `t2` (see `trajectories/README.md`).
    pub t2: Option<f64>,
    /// The key of a servo `path` `waypoints` (see `trajectories/README.md`).
    pub waypoints: Option<Vec<WaypointSpec>>,
}

/// A waypoint `{ t, point }` of a path.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// The key of a waypoint `t` (see `trajectories/README.md`).
    pub t: f64,
    /// The key of a waypoint `point` (see `trajectories/README.md`).
    pub point: Vec<f64>,
}

/// The servo's output y(q) and where it sits.
fn output(sv: &ServoSpec, cx: &Context) -> Result<(Vec<Quadratic>, ServoRecord), ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    let mut record = ServoRecord {
        name: sv.name.clone(),
        body: None,
    };
    let no_point = |what: &str| match sv.point {
        Some(_) => Err(cx.err(key("point"), format!("a {what} servo has no `point`"))),
        None => Ok(()),
    };
    let point = match (&sv.body, &sv.particle, &sv.joint) {
        (Some(b), None, None) => {
            let body = cx.body(&key("body"), b)?.ok_or_else(|| {
                cx.err(
                    key("body"),
                    "the servo point must be on a body, not the ground",
                )
            })?;
            let zero = vec![0.0; Context::dimension(Some(body)).unwrap_or(0)];
            let x = sv.point.clone().unwrap_or(zero);
            let point = cx.point(&key("point"), Some(body), &x)?;
            record.body = Some((body, x));
            point
        }
        (None, Some(p), None) => {
            no_point("particle")?;
            cx.particle(&key("particle"), p)?
        }
        (None, None, Some(j)) => {
            no_point("joint")?;
            let c = cx.mech.coordinate(j).ok_or_else(|| {
                cx.err(
                    key("joint"),
                    format!("no joint with an augmented coordinate named `{j}`"),
                )
            })?;
            vec![Quadratic::coordinate(c.coordinate, 1.0)]
        }
        _ => {
            return Err(cx.err(
                key("body"),
                "give exactly one of `body` (with `point`), `particle` and `joint`",
            ));
        }
    };
    Ok((point, record))
}

/// Adds the servo constraint.
pub(crate) fn build(sv: &ServoSpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    let (point, record) = output(sv, cx)?;
    let here: Vec<f64> = point.iter().map(|x| x.value(&cx.q0)).collect();
    let path = build_path(&cx.check, &sv.name, &sv.path, &here)?;
    if path.dim() != point.len() {
        return Err(cx.err(
            key("path"),
            format!(
                "the path has {} coordinates, the servo output has {}",
                path.dim(),
                point.len()
            ),
        ));
    }
    let weight = cx
        .check
        .positive(&key("weight"), sv.weight.unwrap_or(1.0))?;
    cx.sys.servos.push(Box::new(PointServo {
        name: sv.name.clone(),
        point,
        path,
        weight,
        scalar: sv.joint.is_some(),
    }));
    cx.mech.servo_records.push(record);
    Ok(())
}

/// There must be one actuator per servo equation.
pub(crate) fn check_count(cx: &Context) -> Result<(), ScenarioError> {
    if cx.sys.servo_count() == cx.sys.actuators.len() {
        return Ok(());
    }
    Err(cx.err(
        "actuators",
        format!(
            "{} actuators for {} servo equations: each servo equation needs one actuator (a planar point servo has 2 equations)",
            cx.sys.actuators.len(),
            cx.sys.servo_count()
        ),
    ))
}

/// The path of a servo: `from`/`to`/`t1`/`t2`, or `waypoints`; `from` defaults to the servo
/// point's initial position.
fn build_path(
    check: &Check,
    servo: &str,
    p: &PathSpec,
    here: &[f64],
) -> Result<ServoPath, ScenarioError> {
    let key = |k: &str| format!("servos[{servo}].path.{k}");
    let result = match (&p.waypoints, &p.to) {
        (Some(w), None) => {
            for (k, present) in [
                ("from", p.from.is_some()),
                ("t1", p.t1.is_some()),
                ("t2", p.t2.is_some()),
            ] {
                if present {
                    return Err(check.err(key(k), "not used with `waypoints`"));
                }
            }
            ServoPath::new(
                w.iter()
                    .map(|w| Waypoint {
                        t: w.t,
                        point: w.point.clone(),
                    })
                    .collect(),
            )
            .map_err(|e| check.err(key("waypoints"), e))?
        }
        (None, Some(to)) => {
            let t1 =
                p.t1.ok_or_else(|| check.err(key("t1"), "missing: the path's start time"))?;
            let t2 =
                p.t2.ok_or_else(|| check.err(key("t2"), "missing: the path's end time"))?;
            check.finite(&key("t1"), t1)?;
            check.finite(&key("t2"), t2)?;
            if t2 <= t1 {
                return Err(check.err(
                    key("t2"),
                    format!("must be after t1 = {}, got {}", num(t1), num(t2)),
                ));
            }
            let from = p.from.clone().unwrap_or_else(|| here.to_vec());
            check.finite_all(&key("from"), &from)?;
            check.finite_all(&key("to"), to)?;
            if from.len() != to.len() {
                return Err(check.err(
                    key("to"),
                    format!("{} coordinates, `from` has {}", to.len(), from.len()),
                ));
            }
            ServoPath::rest_to_rest(from, to.clone(), t1, t2)
                .map_err(|e| check.err(key("to"), e))?
        }
        _ => {
            return Err(check.err(
                format!("servos[{servo}].path"),
                "give `to` with `t1`, `t2` (and optionally `from`), or `waypoints = [{ t, point }, …]`",
            ));
        }
    };
    Ok(result)
}
