//! Orientation servo outputs: a planar body's angle (`output = "angle"`) or a spatial body's
//! orientation rotating about a fixed `axis` (`output = "orientation"`), each following a
//! path of the angle θ(t) in rad ([`crate::model::servo::orientation`]).

use crate::model::mechanism::{BodyRef, ServoRecord};
use crate::model::servo::{AngleServo, OrientationServo, Servo};
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

use super::ServoSpec;
use super::path::build_path;

/// The controlled body of an orientation servo.
fn body(sv: &ServoSpec, cx: &Context) -> Result<BodyRef, ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    cx.check.refuse_given(
        &key,
        &[
            ("point", sv.point.is_some()),
            ("particle", sv.particle.is_some()),
            ("joint", sv.joint.is_some()),
            ("direction", sv.direction.is_some()),
            ("components", sv.components.is_some()),
        ],
        "not used with an `angle` or `orientation` output",
    )?;
    let name = sv.body.as_ref().ok_or_else(|| {
        cx.err(
            key("body"),
            "missing: the body whose orientation follows the path",
        )
    })?;
    cx.body(&key("body"), name)?
        .ok_or_else(|| cx.err(key("body"), "the ground cannot follow a path"))
}

/// The unit axis of a spatial orientation path.
fn axis(sv: &ServoSpec, cx: &Context) -> Result<[f64; 3], ScenarioError> {
    let key = format!("servos[{}].axis", sv.name);
    let a = sv
        .axis
        .as_ref()
        .ok_or_else(|| cx.err(&key, "missing: the fixed axis the orientation turns about"))?;
    cx.check.finite_all(&key, a)?;
    let norm = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    if a.len() != 3 || norm == 0.0 {
        return Err(cx.err(
            &key,
            format!("expected a non-zero vector [x, y, z], got {a:?}"),
        ));
    }
    Ok([a[0] / norm, a[1] / norm, a[2] / norm])
}

/// Adds an angle or orientation servo.
pub(crate) fn build(sv: &ServoSpec, weight: f64, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("servos[{}].{k}", sv.name);
    let wanted = sv.output.as_deref().unwrap_or("angle");
    let servo: Box<dyn Servo> = match (body(sv, cx)?, wanted) {
        (BodyRef::Planar(i), "angle") => {
            if sv.axis.is_some() {
                return Err(cx.err(key("axis"), "a planar body turns about z: no `axis`"));
            }
            let d = cx.mech.bodies[i].vector([1.0, 0.0]);
            let here = d[1].value(&cx.q0).atan2(d[0].value(&cx.q0));
            let path = build_path(&cx.check, &sv.name, &sv.path, &[here], cx.span)?;
            Box::new(AngleServo {
                name: sv.name.clone(),
                director: [d[0].clone(), d[1].clone()],
                path,
                weight,
            })
        }
        (BodyRef::Spatial(i), "orientation") => {
            let axis = axis(sv, cx)?;
            let b = &cx.mech.spatial[i];
            let e = |k: usize| std::array::from_fn(|c| if c == k { 1.0 } else { 0.0 });
            let directors = std::array::from_fn(|k| {
                let v = b.vector(e(k));
                [v[0].clone(), v[1].clone(), v[2].clone()]
            });
            let reference = std::array::from_fn(|k| {
                let d = b.director_value(&cx.q0, k);
                [d[0], d[1], d[2]]
            });
            let path = build_path(&cx.check, &sv.name, &sv.path, &[0.0], cx.span)?;
            Box::new(OrientationServo {
                name: sv.name.clone(),
                directors,
                axis,
                reference,
                path,
                weight,
            })
        }
        (BodyRef::Planar(_), _) => {
            return Err(cx.err(key("output"), "a planar body's orientation is its `angle`"));
        }
        (BodyRef::Spatial(_), _) => {
            return Err(cx.err(
                key("output"),
                "a spatial body's orientation is `orientation` (with an `axis`)",
            ));
        }
    };
    if servo.target(cx.span[0]).len() != 1 {
        return Err(cx.err(
            key("path"),
            "an angle path has one coordinate (the angle in rad)",
        ));
    }
    cx.sys.servos.push(servo);
    cx.mech.servo_records.push(ServoRecord {
        name: sv.name.clone(),
        body: None,
    });
    Ok(())
}
