//! Couplings (`[[couplings]]`): one joint coordinate tied linearly to another,
//! Θ_joint = m Θ_follows + offset (a URDF `<mimic>`: gripper fingers, belt drives). The
//! constraint is linear in q, so its discrete Jacobian is exact and it does no work.

use serde::Deserialize;

use crate::math::quadratic::Quadratic;
use crate::model::holonomic::QuadraticConstraint;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// A coupling: `joint`'s coordinate = `multiplier` × `follows`'s coordinate + `offset`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSpec {
    /// Name used in messages.
    pub name: String,
    /// The joint whose coordinate is tied.
    pub joint: String,
    /// The joint it follows.
    pub follows: String,
    /// m (default 1).
    pub multiplier: Option<f64>,
    /// The offset [rad or m] (default 0).
    pub offset: Option<f64>,
}

/// Adds the coupling's constraint Θ_joint − m Θ_follows − offset = 0.
pub(crate) fn build(c: &CouplingSpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("couplings[{}].{k}", c.name);
    let coordinate = |name: &str, k: &str| {
        cx.mech
            .coordinate(name)
            .map(|x| x.coordinate)
            .ok_or_else(|| cx.err(key(k), format!("no joint with a coordinate named `{name}`")))
    };
    let (a, b) = (
        coordinate(&c.joint, "joint")?,
        coordinate(&c.follows, "follows")?,
    );
    if a == b {
        return Err(cx.err(key("follows"), "a joint cannot follow itself"));
    }
    let m = cx
        .check
        .finite(&key("multiplier"), c.multiplier.unwrap_or(1.0))?;
    let offset = cx.check.finite(&key("offset"), c.offset.unwrap_or(0.0))?;
    let f = Quadratic::coordinate(a, 1.0)
        .plus(&Quadratic::coordinate(b, -m))
        .plus(&Quadratic::constant(-offset));
    cx.sys.constraints.push(Box::new(QuadraticConstraint {
        name: c.name.clone(),
        functions: vec![f],
    }));
    Ok(())
}
