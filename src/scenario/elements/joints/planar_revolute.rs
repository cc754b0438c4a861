//! Planar revolute joint (`[[joints]]`, `type = "revolute"`, the default): the two points
//! coincide, and the augmented angle Θ from the parent's reference vector to the child's
//! carries friction, torques and actuators (eq. 33).

use crate::math::num;
use nalgebra::Vector2;
use serde::Deserialize;

use super::{Joint, JointKind, angle_mismatch, same_angle};
use crate::model::bodies::planar::{PlanarPose, omega_cross, rotate};
use crate::model::joints::angle::AugmentedAngle;
use crate::model::joints::revolute::revolute;
use crate::model::mechanism::{BodyRef, CoordinateKind};
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// The keys of a planar revolute joint beyond its bodies and points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Revolute {
    /// The vector on the parent (world on the ground) from which Θ is measured (default d1).
    parent_reference: Option<[f64; 2]>,
    /// The vector on the child to which Θ is measured (default d1).
    child_reference: Option<[f64; 2]>,
    /// Initial Θ \[rad\]; places the child, or picks the branch of an explicit pose.
    angle: Option<f64>,
    /// Initial Θ in degrees.
    angle_deg: Option<f64>,
    /// Initial Θ̇ \[rad/s\].
    rate: Option<f64>,
}

const X: [f64; 2] = [1.0, 0.0];

impl Revolute {
    fn initial_angle(&self) -> Option<f64> {
        self.angle.or(self.angle_deg.map(f64::to_radians))
    }
}

impl JointKind for Revolute {
    fn coordinate(&self) -> Option<CoordinateKind> {
        Some(CoordinateKind::Angle)
    }

    fn check(&self, j: &Joint, cx: &Context) -> Result<(), ScenarioError> {
        let check = cx.check;
        let angle = check.angle(&j.key("angle"), self.angle, self.angle_deg)?;
        for (k, r) in [
            ("parent_reference", self.parent_reference),
            ("child_reference", self.child_reference),
        ] {
            if let Some(r) = r {
                check.finite_all(&j.key(k), &r)?;
                if r[0] == 0.0 && r[1] == 0.0 {
                    return Err(check.err(j.key(k), "the reference vector must not be zero"));
                }
            }
        }
        if let Some(r) = self.rate {
            check.finite(&j.key("rate"), r)?;
        }
        j.needs_coordinate(
            cx,
            &[("angle", angle.is_some()), ("rate", self.rate.is_some())],
        )
    }

    fn place(&self, j: &Joint, parent: &PlanarPose) -> Option<PlanarPose> {
        let theta = self.initial_angle()?;
        let rate = self.rate.unwrap_or(0.0);
        let u_parent = rotate(parent.angle, self.parent_reference.unwrap_or(X));
        let u_child = self.child_reference.unwrap_or(X);
        let angle = u_parent.y.atan2(u_parent.x) + theta - u_child[1].atan2(u_child[0]);
        let pp = [j.parent_point[0], j.parent_point[1]];
        let (point, point_velocity) = match j.parent {
            None => (Vector2::new(pp[0], pp[1]), Vector2::zeros()),
            Some(_) => {
                let r = rotate(parent.angle, pp);
                (
                    parent.position + r,
                    parent.velocity + omega_cross(parent.omega, r),
                )
            }
        };
        let omega = parent.omega + rate;
        let r = rotate(angle, [j.child_point[0], j.child_point[1]]);
        Some(PlanarPose {
            position: point - r,
            angle,
            velocity: point_velocity - omega_cross(omega, r),
            omega,
        })
    }

    fn assemble(&self, j: &Joint, cx: &mut Context) -> Result<(), ScenarioError> {
        let (a, b) = (j.parent_point(cx)?, j.child_point(cx)?);
        cx.sys.constraints.push(Box::new(revolute(&j.name, &a, &b)));
        let Some(theta) = j.coordinate else {
            return Ok(());
        };
        let u_parent = j.parent_vector(cx, &self.parent_reference.unwrap_or(X));
        let u_child = j.child_vector(cx, &self.child_reference.unwrap_or(X));
        let constraint = AugmentedAngle::between(&j.name, theta, &u_parent, &u_child);
        let alpha = constraint.geometric_angle(&cx.q0);
        let value = match self.initial_angle() {
            Some(given) if !same_angle(given, alpha) => {
                return Err(angle_mismatch(cx, j.key("angle"), given, alpha));
            }
            Some(given) => given,
            None => alpha,
        };
        cx.q0[theta] = value;
        // Θ̇ = ω_child − ω_parent.
        let omega = |b: Option<BodyRef>| match b {
            Some(BodyRef::Planar(i)) => cx.poses[i].as_ref().map_or(0.0, |p| p.omega),
            _ => 0.0,
        };
        let rate = omega(Some(j.child)) - omega(j.parent);
        if let Some(r) = self.rate
            && (r - rate).abs() > 1e-9 * (1.0 + rate.abs())
        {
            return Err(cx.err(
                j.key("rate"),
                format!(
                    "{} rad/s does not match the bodies' initial velocities, which give {} rad/s",
                    num(r),
                    num(rate)
                ),
            ));
        }
        cx.v0[theta] = rate;
        cx.sys.constraints.push(Box::new(constraint));
        Ok(())
    }
}
