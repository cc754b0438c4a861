//! Point-like servo outputs, y(q) − s(t) with y affine in q (eq. 42): a body point, a
//! particle, a joint coordinate, and a point's component along a direction or a subset of its
//! coordinates.

use crate::math::quadratic::Quadratic;
use crate::model::mechanism::{CoordinateKind, ServoRecord};
use crate::model::servo::{PointServo, point_columns};
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

use super::ServoSpec;
use super::path::build_path;

/// The point-like output, its record, and whether it is a whole point.
fn whole(
    sv: &ServoSpec,
    cx: &Context,
) -> Result<(Vec<Quadratic>, ServoRecord, &'static str), ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    let mut record = ServoRecord {
        name: sv.name.clone(),
        body: None,
    };
    let no_point = |what: &str| match sv.point {
        Some(_) => Err(cx.err(key("point"), format!("a {what} servo has no `point`"))),
        None => Ok(()),
    };
    let (point, unit) = match (&sv.body, &sv.particle, &sv.joint) {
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
            (point, "m")
        }
        (None, Some(p), None) => {
            no_point("particle")?;
            (cx.particle(&key("particle"), p)?, "m")
        }
        (None, None, Some(j)) => {
            no_point("joint")?;
            let c = cx.mech.coordinate(j).ok_or_else(|| {
                cx.err(
                    key("joint"),
                    format!("no joint with an augmented coordinate named `{j}`"),
                )
            })?;
            let unit = match c.kind {
                CoordinateKind::Angle => "rad",
                CoordinateKind::Slide => "m",
            };
            (vec![Quadratic::coordinate(c.coordinate, 1.0)], unit)
        }
        _ => {
            return Err(cx.err(
                key("body"),
                "give exactly one of `body` (with `point`), `particle` and `joint`",
            ));
        }
    };
    Ok((point, record, unit))
}

/// The rows of y: the whole point, its component along `direction` (normalised), or the
/// listed `components`; with their target columns.
fn rows(
    sv: &ServoSpec,
    point: Vec<Quadratic>,
    cx: &Context,
) -> Result<(Vec<Quadratic>, Vec<String>), ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    let dim = point.len();
    match (&sv.direction, &sv.components) {
        (None, None) if sv.joint.is_some() => Ok((point, vec!["target".into()])),
        (None, None) => Ok((point, point_columns(dim))),
        (Some(d), None) => {
            cx.check.finite_all(&key("direction"), d)?;
            let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            if d.len() != dim || norm == 0.0 {
                return Err(cx.err(
                    key("direction"),
                    format!("expected a non-zero vector with {dim} components, got {d:?}"),
                ));
            }
            let unit: Vec<Quadratic> = d.iter().map(|x| Quadratic::constant(x / norm)).collect();
            Ok((vec![Quadratic::dot(&unit, &point)], vec!["target".into()]))
        }
        (None, Some(names)) => {
            let all = ["x", "y", "z"];
            let mut picked = Vec::new();
            for name in names {
                let i = all[..dim].iter().position(|a| a == name).ok_or_else(|| {
                    cx.err(
                        key("components"),
                        format!(
                            "unknown component `{name}` (known: {})",
                            all[..dim].join(", ")
                        ),
                    )
                })?;
                if picked.contains(&i) {
                    return Err(cx.err(key("components"), format!("`{name}` is listed twice")));
                }
                picked.push(i);
            }
            if picked.is_empty() {
                return Err(cx.err(key("components"), "list at least one component"));
            }
            let columns = picked
                .iter()
                .map(|&i| format!("target_{}", all[i]))
                .collect();
            Ok((picked.iter().map(|&i| point[i].clone()).collect(), columns))
        }
        (Some(_), Some(_)) => Err(cx.err(
            key("components"),
            "give `direction` or `components`, not both",
        )),
    }
}

/// Adds a point-like servo.
pub(crate) fn build(sv: &ServoSpec, weight: f64, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    if sv.axis.is_some() {
        return Err(cx.err(key("axis"), "only an `orientation` servo has an axis"));
    }
    if sv.joint.is_some() && (sv.direction.is_some() || sv.components.is_some()) {
        return Err(cx.err(
            key("joint"),
            "a joint servo has one coordinate: no `direction` or `components`",
        ));
    }
    let (full, mut record, unit) = whole(sv, cx)?;
    let whole_point = sv.joint.is_none() && sv.direction.is_none() && sv.components.is_none();
    if !whole_point {
        // The centre-of-percussion analysis is for a whole body point.
        record.body = None;
    }
    let (point, columns) = rows(sv, full, cx)?;
    let here: Vec<f64> = point.iter().map(|x| x.value(&cx.q0)).collect();
    let path = build_path(&cx.check, &sv.name, &sv.path, &here, cx.span)?;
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
    cx.sys.servos.push(Box::new(PointServo {
        name: sv.name.clone(),
        point,
        path,
        weight,
        columns,
        unit,
        whole_point,
    }));
    cx.mech.servo_records.push(record);
    Ok(())
}
