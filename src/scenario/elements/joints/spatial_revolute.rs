//! Spatial revolute joint (`[[spatial_joints]]`, `type = "revolute"`): the points coincide and
//! the parent's axis stays perpendicular to two vectors of the child perpendicular to its
//! axis; the augmented angle Θ about the axis is Φ = a sin Θ − b cos Θ with the bilinear
//! a = u_A·u_B and b = u_A·(u_B × n_B) (eq. 33 in space).

use nalgebra::Vector3;
use serde::Deserialize;

use super::{Joint, JointKind, angle_mismatch, same_angle};
use crate::math::linalg::DenseMatrix;
use crate::math::quadratic::Quadratic;
use crate::model::Constraint;
use crate::model::joints::angle::AugmentedAngle;
use crate::model::joints::spatial::revolute_axis;
use crate::model::mechanism::CoordinateKind;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// The keys of a spatial revolute joint beyond its bodies and points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Revolute {
    /// The axis, body-fixed on the parent (world on the ground).
    parent_axis: Option<[f64; 3]>,
    /// The axis, body-fixed on the child.
    child_axis: Option<[f64; 3]>,
    /// Vector perpendicular to the axis on the parent from which Θ is measured.
    parent_reference: Option<[f64; 3]>,
    /// Vector perpendicular to the axis on the child to which Θ is measured.
    child_reference: Option<[f64; 3]>,
    /// The initial Θ \[rad\], to pick its branch (it must match the poses).
    angle: Option<f64>,
}

/// A unit vector perpendicular to `n` (unit): n × x, or n × y when n is near x.
pub(crate) fn perpendicular(n: Vector3<f64>) -> Vector3<f64> {
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    n.cross(&helper).normalize()
}

fn array(v: Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A non-zero axis, normalised.
pub(crate) fn unit_axis(
    cx: &Context,
    key: String,
    a: Option<[f64; 3]>,
    missing: &str,
) -> Result<Vector3<f64>, ScenarioError> {
    let a = a.ok_or_else(|| cx.err(&key, format!("missing: {missing}")))?;
    cx.check.finite_all(&key, &a)?;
    let v = Vector3::new(a[0], a[1], a[2]);
    if v.norm() == 0.0 {
        return Err(cx.err(key, "the axis must not be zero"));
    }
    Ok(v.normalize())
}

impl Revolute {
    fn axes(&self, j: &Joint, cx: &Context) -> Result<(Vector3<f64>, Vector3<f64>), ScenarioError> {
        let need = "a revolute joint needs its axis on both sides";
        Ok((
            unit_axis(cx, j.key("parent_axis"), self.parent_axis, need)?,
            unit_axis(cx, j.key("child_axis"), self.child_axis, need)?,
        ))
    }

    /// A reference vector perpendicular to the axis `n` (given, or n × x), normalised.
    fn reference(
        cx: &Context,
        key: String,
        r: Option<[f64; 3]>,
        n: Vector3<f64>,
    ) -> Result<Vector3<f64>, ScenarioError> {
        let r = match r {
            Some(r) => {
                cx.check.finite_all(&key, &r)?;
                Vector3::new(r[0], r[1], r[2])
            }
            None => n.cross(&if n.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            }),
        };
        let perp = r - n * r.dot(&n);
        if perp.norm() < 1e-9 * (1.0 + r.norm()) {
            return Err(cx.err(key, "the reference must not be parallel to the axis"));
        }
        Ok(perp.normalize())
    }

    /// The augmented angle about the axis, its initial value and rate, and its loads.
    fn add_angle(
        &self,
        j: &Joint,
        theta: usize,
        (na, nb): (Vector3<f64>, Vector3<f64>),
        cx: &mut Context,
    ) -> Result<(), ScenarioError> {
        let ua_local = Self::reference(cx, j.key("parent_reference"), self.parent_reference, na)?;
        let ub_local = Self::reference(cx, j.key("child_reference"), self.child_reference, nb)?;
        let ua = j.parent_vector(cx, &array(ua_local));
        let ub = j.child_vector(cx, &array(ub_local));
        // u_B × n_B is body-fixed on the child, so b is bilinear.
        let wb = j.child_vector(cx, &array(ub_local.cross(&nb)));
        let constraint = AugmentedAngle {
            name: format!("{} (angle)", j.name),
            theta,
            a: Quadratic::dot(&ua, &ub),
            b: Quadratic::dot(&ua, &wb),
        };
        let alpha = constraint.geometric_angle(&cx.q0);
        let value = match self.angle {
            Some(given) => {
                cx.check.finite(&j.key("angle"), given)?;
                if !same_angle(given, alpha) {
                    return Err(angle_mismatch(cx, j.key("angle"), given, alpha));
                }
                given
            }
            None => alpha,
        };
        cx.q0[theta] = value;
        // Θ̇ from the velocity form of the angle constraint: G_q v + G_Θ Θ̇ = 0.
        let mut g = DenseMatrix::zeros(1, theta + 1);
        constraint.jacobian(&cx.q0[..=theta], &mut g);
        let gv: f64 = (0..theta).map(|k| g.get(0, k) * cx.v0[k]).sum();
        cx.v0[theta] = -gv / g.get(0, theta);
        cx.sys.constraints.push(Box::new(constraint));
        Ok(())
    }
}

impl JointKind for Revolute {
    fn coordinate(&self) -> Option<CoordinateKind> {
        Some(CoordinateKind::Angle)
    }

    fn check(&self, j: &Joint, cx: &Context) -> Result<(), ScenarioError> {
        self.axes(j, cx)?;
        j.needs_coordinate(cx, &[("angle", self.angle.is_some())])
    }

    fn assemble(&self, j: &Joint, cx: &mut Context) -> Result<(), ScenarioError> {
        let (pa, pb) = (j.parent_point(cx)?, j.child_point(cx)?);
        let (na, nb) = self.axes(j, cx)?;
        // Two body-fixed vectors of the child perpendicular to its axis.
        let m1 = perpendicular(nb);
        let m2 = nb.cross(&m1);
        let axis_a = j.parent_vector(cx, &array(na));
        let (n1, n2) = (
            j.child_vector(cx, &array(m1)),
            j.child_vector(cx, &array(m2)),
        );
        if let Some(theta) = j.coordinate {
            self.add_angle(j, theta, (na, nb), cx)?;
        }
        cx.sys.constraints.push(Box::new(revolute_axis(
            &j.name,
            &pa,
            &pb,
            &axis_a,
            [&n1, &n2],
        )));
        Ok(())
    }
}
