//! Spherical joint (`[[spatial_joints]]`, `type = "spherical"`): the two points coincide.

use serde::Deserialize;

use super::{Joint, JointKind};
use crate::model::joints::spatial::spherical;
use crate::model::mechanism::CoordinateKind;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// A spherical joint has no keys beyond its bodies and points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Spherical {}

impl JointKind for Spherical {
    fn coordinate(&self) -> Option<CoordinateKind> {
        None
    }

    fn check(&self, _joint: &Joint, _cx: &Context) -> Result<(), ScenarioError> {
        Ok(())
    }

    fn assemble(&self, j: &Joint, cx: &mut Context) -> Result<(), ScenarioError> {
        let (a, b) = (j.parent_point(cx)?, j.child_point(cx)?);
        cx.sys
            .constraints
            .push(Box::new(spherical(&j.name, &a, &b)));
        Ok(())
    }
}
