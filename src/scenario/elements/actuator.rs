//! Actuators (`[[actuators]]`): an unknown torque (or force) on a joint coordinate, or on any
//! coordinate by name, optionally bounded.

use crate::math::num;
use serde::Deserialize;

use crate::model::servo::{Actuator, Envelope};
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
    /// The motor's torque-speed envelope, on the motor side (torque μ / r against speed
    /// r ω): `{ stall, no_load_speed }` for a DC motor's line or `{ speed, torque }` points.
    pub envelope: Option<EnvelopeSpec>,
    /// With more actuators than servo equations: the weight w in Σ (μ / w)² (default 1).
    pub weight: Option<f64>,
}

/// A torque-speed envelope on the motor side: the DC line from the stall torque at rest to
/// zero at the no-load speed, or points (speed, largest torque), linear between them and
/// held beyond the last.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeSpec {
    /// The DC line's stall torque (N m at the motor).
    pub stall: Option<f64>,
    /// The DC line's no-load speed (rad/s at the motor).
    pub no_load_speed: Option<f64>,
    /// Points: motor speeds, rising from 0.
    pub speed: Option<Vec<f64>>,
    /// Points: the largest motor torque at each speed (≥ 0).
    pub torque: Option<Vec<f64>>,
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
    let envelope = match &a.envelope {
        Some(e) => Some(envelope(e, gear, &key("envelope"), cx)?),
        None => None,
    };
    if let (Some(_), Some([lo, hi])) = (&envelope, limit)
        && (lo > 0.0 || hi < 0.0)
    {
        return Err(cx.err(
            key("limit"),
            format!(
                "with an envelope the limits must contain zero torque, got [{}, {}]",
                num(lo),
                num(hi)
            ),
        ));
    }
    cx.sys.actuators.push(Actuator {
        name: a.name.clone(),
        coordinate,
        limit,
        gear,
        envelope,
        weight: cx.check.positive(&key("weight"), a.weight.unwrap_or(1.0))?,
    });
    Ok(())
}

/// The motor-side points of an envelope: the DC line or the listed points.
fn envelope_points(
    e: &EnvelopeSpec,
    key: &str,
    cx: &Context,
) -> Result<(Vec<f64>, Vec<f64>), ScenarioError> {
    match (e.stall, e.no_load_speed, &e.speed, &e.torque) {
        (Some(stall), Some(w0), None, None) => {
            let stall = cx.check.positive(&format!("{key}.stall"), stall)?;
            let w0 = cx.check.positive(&format!("{key}.no_load_speed"), w0)?;
            Ok((vec![0.0, w0], vec![stall, 0.0]))
        }
        (None, None, Some(speed), Some(torque)) => Ok((speed.clone(), torque.clone())),
        _ => Err(cx.err(
            key,
            "give `stall` and `no_load_speed` (a DC motor's line) or `speed` and `torque` (points)",
        )),
    }
}

/// The envelope at the joint: speeds divided by the gear ratio r, torques times r.
fn envelope(
    e: &EnvelopeSpec,
    gear: f64,
    key: &str,
    cx: &Context,
) -> Result<Envelope, ScenarioError> {
    let (speed, torque) = envelope_points(e, key, cx)?;
    if speed.len() != torque.len() || speed.len() < 2 {
        return Err(cx.err(
            format!("{key}.speed"),
            format!(
                "`speed` and `torque` need the same number of points, at least two (got {} and {})",
                speed.len(),
                torque.len()
            ),
        ));
    }
    if speed[0] != 0.0
        || speed
            .windows(2)
            .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        || !speed[speed.len() - 1].is_finite()
    {
        return Err(cx.err(
            format!("{key}.speed"),
            "the speeds must start at 0 and rise strictly, finite",
        ));
    }
    if torque.iter().any(|t| !(t.is_finite() && *t >= 0.0)) {
        return Err(cx.err(
            format!("{key}.torque"),
            "the torques must be finite and non-negative",
        ));
    }
    Ok(Envelope {
        speed: speed.iter().map(|w| w / gear).collect(),
        torque: torque.iter().map(|t| t * gear).collect(),
    })
}
