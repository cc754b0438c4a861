//! Actuators (`[[actuators]]`): an unknown torque (or force) on a joint coordinate, or on any
//! coordinate by name, optionally bounded.

use crate::math::num;
use serde::Deserialize;

use crate::model::servo::Actuator;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// An actuator: an unknown torque on a joint's augmented angle (a force on a slide).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Name used in messages, in the torque table's header and in `--torque-limit NAME=…`.
    pub name: String,
    /// The joint whose coordinate (augmented angle or slide) the actuator drives.
    pub joint: Option<String>,
    /// Instead of `joint`: a coordinate by name, e.g. `mass.x` (a particle coordinate).
    pub coordinate: Option<String>,
    /// Bounds: `limit = 500.0` for ±500 (N m on an angle, N on a slide), or
    /// `limit = [lo, hi]` (either may be ±inf).
    pub limit: Option<LimitSpec>,
    /// A drive: the gear ratio r (joint torque = r × motor torque; default 1).
    pub gear: Option<f64>,
    /// A drive: the rotor's inertia J about its axis, seen at the joint as J r² (kinetic
    /// energy ½ J (r θ̇)², part of H).
    pub rotor_inertia: Option<f64>,
    /// Instead of `limit`: the bounds of the motor's torque, r times them at the joint.
    pub motor_limit: Option<LimitSpec>,
}

/// A symmetric limit ±L or a range [lo, hi].
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum LimitSpec {
    /// ±L.
    Symmetric(f64),
    /// [lo, hi].
    Range([f64; 2]),
}

/// The coordinate an actuator drives, and how to name it in messages.
fn driven(a: &ActuatorSpec, cx: &Context) -> Result<(usize, String), ScenarioError> {
    let key = format!("actuators[{}].joint", a.name);
    match (&a.joint, &a.coordinate) {
        (Some(joint), None) => {
            let c = cx.mech.coordinate(joint).ok_or_else(|| {
                let known: Vec<&str> = cx
                    .mech
                    .coordinates
                    .iter()
                    .map(|x| x.joint.as_str())
                    .collect();
                cx.err(
                    &key,
                    format!(
                        "no joint with an augmented coordinate named `{joint}` (known: {})",
                        known.join(", ")
                    ),
                )
            })?;
            Ok((c.coordinate, format!("joint `{joint}`")))
        }
        (None, Some(name)) => {
            let names = &cx.sys.coordinate_names;
            let index = names.iter().position(|c| c == name).ok_or_else(|| {
                let some: Vec<&str> = names.iter().take(4).map(String::as_str).collect();
                cx.err(
                    format!("actuators[{}].coordinate", a.name),
                    format!("no coordinate named `{name}` (e.g. {})", some.join(", ")),
                )
            })?;
            Ok((index, format!("coordinate `{name}`")))
        }
        _ => Err(cx.err(&key, "give exactly one of `joint` and `coordinate`")),
    }
}

/// The joint-side bounds [lo, hi]: of `limit`, or r times those of `motor_limit`.
fn bounds(a: &ActuatorSpec, gear: f64, cx: &Context) -> Result<Option<[f64; 2]>, ScenarioError> {
    match (&a.limit, &a.motor_limit) {
        (Some(_), Some(_)) => Err(cx.err(
            format!("actuators[{}].motor_limit", a.name),
            "give the bounds once: `limit` at the joint or `motor_limit` at the motor",
        )),
        (None, Some(m)) => Ok(
            limit_bounds(m, &format!("actuators[{}].motor_limit", a.name), cx)?
                .map(|[lo, hi]| [gear * lo, gear * hi]),
        ),
        (l, None) => match l {
            Some(l) => limit_bounds(l, &format!("actuators[{}].limit", a.name), cx),
            None => Ok(None),
        },
    }
}

/// The bounds [lo, hi] of a limit: ±L, or a range.
fn limit_bounds(
    limit: &LimitSpec,
    key: &str,
    cx: &Context,
) -> Result<Option<[f64; 2]>, ScenarioError> {
    match *limit {
        LimitSpec::Symmetric(l) => {
            if l.is_nan() || l <= 0.0 {
                return Err(cx.err(
                    key,
                    format!(
                        "a symmetric limit must be a positive number, got {}",
                        num(l)
                    ),
                ));
            }
            Ok(Some([-l, l]))
        }
        LimitSpec::Range([lo, hi]) => {
            if lo.is_nan() || hi.is_nan() {
                return Err(cx.err(key, "the bounds must be numbers (±inf is allowed), got NaN"));
            }
            if lo > hi {
                return Err(cx.err(
                    key,
                    format!(
                        "the lower bound {} is above the upper bound {}",
                        num(lo),
                        num(hi)
                    ),
                ));
            }
            Ok(Some([lo, hi]))
        }
    }
}

/// Adds the actuator.
pub(crate) fn build(a: &ActuatorSpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let (coordinate, what) = driven(a, cx)?;
    if cx.sys.actuators.iter().any(|x| x.coordinate == coordinate) {
        return Err(cx.err(
            format!("actuators[{}].joint", a.name),
            format!("{what} has two actuators"),
        ));
    }
    let key = |k: &str| format!("actuators[{}].{k}", a.name);
    let gear = cx.check.positive(&key("gear"), a.gear.unwrap_or(1.0))?;
    let rotor = cx
        .check
        .non_negative(&key("rotor_inertia"), a.rotor_inertia.unwrap_or(0.0))?;
    // The rotor turns at r θ̇: its kinetic energy is that of an inertia J r² on θ.
    cx.sys.mass[coordinate] += rotor * gear * gear;
    let limit = bounds(a, gear, cx)?;
    cx.sys.actuators.push(Actuator {
        name: a.name.clone(),
        coordinate,
        limit,
        gear,
    });
    Ok(())
}
