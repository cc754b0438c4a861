//! Planar prismatic joint (`[[joints]]`, `type = "prismatic"`): the child slides along an
//! axis n fixed on the parent (in the world on the ground) without turning relative to it.
//! The offset of the joint points stays on the axis, (x_B − x_A)·m_A = 0 with m_A ⟂ n_A, the
//! relative rotation stays as it was (u_A·w_B = c with u_A the parent's d1 and w_B the child's
//! body-fixed vector along the parent's d2 at the start), and the slide
//! s = (x_B − x_A)·n_A is a coordinate for friction, forces, actuators and servos.

use crate::math::num;
use nalgebra::{Rotation2, Vector2};
use serde::Deserialize;

use super::spatial_prismatic::add_prismatic;
use super::{Joint, JointKind};
use crate::math::quadratic::Quadratic;
use crate::model::bodies::planar::{PlanarPose, omega_cross};
use crate::model::mechanism::{BodyRef, CoordinateKind};
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// The keys of a planar prismatic joint beyond its bodies and points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Prismatic {
    /// The sliding direction, body-fixed on the parent (world on the ground).
    axis: [f64; 2],
    /// Initial s \[m\]; places the child (turned as the parent), or must match its pose.
    slide: Option<f64>,
    /// Initial ṡ \[m/s\].
    rate: Option<f64>,
}

impl Prismatic {
    fn unit_axis(&self) -> Vector2<f64> {
        Vector2::new(self.axis[0], self.axis[1]).normalize()
    }
}

impl JointKind for Prismatic {
    fn coordinate(&self) -> Option<CoordinateKind> {
        Some(CoordinateKind::Slide)
    }

    fn check(&self, j: &Joint, cx: &Context) -> Result<(), ScenarioError> {
        let check = cx.check;
        check.finite_all(&j.key("axis"), &self.axis)?;
        if self.axis == [0.0, 0.0] {
            return Err(check.err(j.key("axis"), "the axis must not be zero"));
        }
        for (k, x) in [("slide", self.slide), ("rate", self.rate)] {
            if let Some(x) = x {
                check.finite(&j.key(k), x)?;
            }
        }
        j.needs_coordinate(
            cx,
            &[
                ("slide", self.slide.is_some()),
                ("rate", self.rate.is_some()),
            ],
        )
    }

    fn place(&self, j: &Joint, parent: &PlanarPose) -> Option<PlanarPose> {
        let s = self.slide?;
        let rate = self.rate.unwrap_or(0.0);
        let turn = Rotation2::new(parent.angle);
        let (pp, cp) = (
            Vector2::new(j.parent_point[0], j.parent_point[1]),
            Vector2::new(j.child_point[0], j.child_point[1]),
        );
        let (r, n) = match j.parent {
            None => (pp, self.unit_axis()),
            Some(_) => (turn * pp, turn * self.unit_axis()),
        };
        let origin = if j.parent.is_some() {
            parent.position
        } else {
            Vector2::zeros()
        };
        // The joint point on the child, moving with the parent and along the axis.
        let point = origin + r + n * s;
        let point_velocity = parent.velocity + omega_cross(parent.omega, r + n * s) + n * rate;
        let rc = turn * cp;
        Some(PlanarPose {
            position: point - rc,
            angle: parent.angle,
            velocity: point_velocity - omega_cross(parent.omega, rc),
            omega: parent.omega,
        })
    }

    fn assemble(&self, j: &Joint, cx: &mut Context) -> Result<(), ScenarioError> {
        let (pa, pb) = (j.parent_point(cx)?, j.child_point(cx)?);
        let n = self.unit_axis();
        let axis_a = j.parent_vector(cx, &[n.x, n.y]);
        let normal_a = j.parent_vector(cx, &[-n.y, n.x]);
        // w_B: the child's body-fixed vector that is the parent's d2 at the start.
        let d2 = j.parent_vector(cx, &[0.0, 1.0]);
        let d2_now: Vec<f64> = d2.iter().map(|x| x.value(&cx.q0)).collect();
        let BodyRef::Planar(child) = j.child else {
            unreachable!("a planar joint's child is planar")
        };
        let o = cx.mech.bodies[child].offset;
        let local = |k: usize| cx.q0[o + k] * d2_now[0] + cx.q0[o + k + 1] * d2_now[1];
        let wb = j.child_vector(cx, &[local(2), local(4)]);
        let d1 = j.parent_vector(cx, &[1.0, 0.0]);
        let c = Quadratic::dot(&d1, &wb).value(&cx.q0);
        add_prismatic(j, cx, (&pa, &pb), (&axis_a, &[&normal_a]), &[(d1, wb, c)]);
        match j.coordinate {
            Some(s) => self.check_initial(j, cx, s),
            None => Ok(()),
        }
    }
}

impl Prismatic {
    /// A given `slide` and `rate` must be those of the bodies' initial poses.
    fn check_initial(&self, j: &Joint, cx: &Context, s: usize) -> Result<(), ScenarioError> {
        for (k, given, actual, unit) in [
            ("slide", self.slide, cx.q0[s], "m"),
            ("rate", self.rate, cx.v0[s], "m/s"),
        ] {
            if let Some(g) = given
                && (g - actual).abs() > 1e-9 * (1.0 + actual.abs())
            {
                return Err(cx.err(
                    j.key(k),
                    format!(
                        "{} {unit} does not match the bodies' initial poses, which give {} {unit}",
                        num(g),
                        num(actual)
                    ),
                ));
            }
        }
        Ok(())
    }
}
