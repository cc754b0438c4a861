//! Spatial prismatic joint (`[[spatial_joints]]`, `type = "prismatic"`): the child slides
//! along the parent's axis without turning relative to it; the slide s = (x_B − x_A)·n_A is a
//! coordinate for friction, forces and actuators.

use nalgebra::Vector3;
use serde::Deserialize;

use super::spatial_revolute::{perpendicular, unit_axis};
use super::{Joint, JointKind};
use crate::math::quadratic::Quadratic;
use crate::model::joints::prismatic::prismatic;
use crate::model::joints::spatial::difference;
use crate::model::mechanism::CoordinateKind;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// The keys of a spatial prismatic joint beyond its bodies and points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Prismatic {
    /// The sliding axis, body-fixed on the parent (world on the ground).
    parent_axis: Option<[f64; 3]>,
}

impl Prismatic {
    fn axis(&self, j: &Joint, cx: &Context) -> Result<Vector3<f64>, ScenarioError> {
        let need = "a prismatic joint needs its sliding axis";
        unit_axis(cx, j.key("parent_axis"), self.parent_axis, need)
    }
}

/// The prismatic constraint of `j` between its points `pa` and `pb` (plane or space), with
/// its slide's initial value and rate, s = (x_B − x_A)·n_A, when it has one.
pub(crate) fn add_prismatic(
    j: &Joint,
    cx: &mut Context,
    (pa, pb): (&[Quadratic], &[Quadratic]),
    (axis_a, normals_a): (&[Quadratic], &[&[Quadratic]]),
    orientation: &[(Vec<Quadratic>, Vec<Quadratic>, f64)],
) {
    if let Some(s) = j.coordinate {
        let along = Quadratic::dot(&difference(pb, pa), axis_a);
        cx.q0[s] = along.value(&cx.q0);
        let mut g = vec![0.0; s + 1];
        along.add_gradient(&cx.q0[..=s], 1.0, &mut g);
        cx.v0[s] = g.iter().zip(&cx.v0).map(|(a, b)| a * b).sum();
    }
    cx.sys.constraints.push(Box::new(prismatic(
        &j.name,
        pa,
        pb,
        axis_a,
        normals_a,
        orientation,
        j.coordinate,
    )));
}

impl JointKind for Prismatic {
    fn coordinate(&self) -> Option<CoordinateKind> {
        Some(CoordinateKind::Slide)
    }

    fn check(&self, j: &Joint, cx: &Context) -> Result<(), ScenarioError> {
        self.axis(j, cx).map(|_| ())
    }

    fn assemble(&self, j: &Joint, cx: &mut Context) -> Result<(), ScenarioError> {
        let (pa, pb) = (j.parent_point(cx)?, j.child_point(cx)?);
        let na = self.axis(j, cx)?;
        let m1 = perpendicular(na);
        let m2 = na.cross(&m1);
        let vector = |v: Vector3<f64>| j.parent_vector(cx, &[v.x, v.y, v.z]);
        let axis_a = vector(na);
        let (n1, n2) = (vector(m1), vector(m2));
        // Lock the relative orientation at its initial value.
        let orientation: Vec<(Vec<Quadratic>, Vec<Quadratic>, f64)> = [(0, 1), (0, 2), (1, 2)]
            .iter()
            .map(|&(i, k)| {
                let mut e = [0.0; 3];
                e[k] = 1.0;
                let da = vector(Vector3::ith(i, 1.0));
                let db = j.child_vector(cx, &e);
                let c = Quadratic::dot(&da, &db).value(&cx.q0);
                (da, db, c)
            })
            .collect();
        add_prismatic(j, cx, (&pa, &pb), (&axis_a, &[&n1, &n2]), &orientation);
        Ok(())
    }
}
