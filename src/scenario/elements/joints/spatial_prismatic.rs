//! Spatial prismatic joint (`[[spatial_joints]]`, `type = "prismatic"`): the child slides
//! along the parent's axis without turning relative to it; the slide s = (x_B − x_A)·n_A is a
//! coordinate for friction, forces and actuators.

use nalgebra::Vector3;
use serde::Deserialize;

use super::spatial_revolute::{perpendicular, unit_axis};
use super::{Joint, JointKind};
use crate::math::quadratic::Quadratic;
use crate::model::joints::prismatic::prismatic;
use crate::model::mechanism::CoordinateKind;
use crate::scenario::context::Context;
use crate::scenario::elements::friction::{FrictionSpec, JointLoads};
use crate::scenario::error::ScenarioError;

fn yes() -> bool {
    true
}

/// The keys of a spatial prismatic joint beyond its bodies and points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Prismatic {
    /// The sliding axis, body-fixed on the parent (world on the ground).
    parent_axis: Option<[f64; 3]>,
    /// Add the slide s as a coordinate (default true).
    #[serde(default = "yes")]
    augmented: bool,
    /// Friction on s.
    friction: Option<FrictionSpec>,
    /// A constant prescribed force on s \[N\].
    #[serde(alias = "force")]
    torque: Option<f64>,
}

impl Prismatic {
    fn axis(&self, j: &Joint, cx: &Context) -> Result<Vector3<f64>, ScenarioError> {
        let need = "a prismatic joint needs its sliding axis";
        unit_axis(cx, j.key("parent_axis"), self.parent_axis, need)
    }
}

/// Sets the slide coordinate `s` to the value and rate of `along` at the initial state.
pub(crate) fn initial_slide(cx: &mut Context, s: usize, along: &Quadratic) {
    cx.q0[s] = along.value(&cx.q0);
    let mut g = vec![0.0; s + 1];
    along.add_gradient(&cx.q0[..=s], 1.0, &mut g);
    cx.v0[s] = g.iter().zip(&cx.v0).map(|(a, b)| a * b).sum();
}

impl JointKind for Prismatic {
    fn coordinate(&self) -> Option<CoordinateKind> {
        self.augmented.then_some(CoordinateKind::Slide)
    }

    fn check(&self, j: &Joint, cx: &Context) -> Result<(), ScenarioError> {
        self.axis(j, cx)?;
        if self.augmented {
            return Ok(());
        }
        cx.check.needs_coordinate(
            &|k| j.key(k),
            &[
                ("friction", self.friction.is_some()),
                ("torque", self.torque.is_some()),
            ],
        )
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
        if let Some(s) = j.coordinate {
            let offset: Vec<Quadratic> = pb
                .iter()
                .zip(&pa)
                .map(|(x, y)| x.clone().plus(&y.clone().scaled(-1.0)))
                .collect();
            initial_slide(cx, s, &Quadratic::dot(&offset, &axis_a));
            let loads = JointLoads {
                friction: self.friction.as_ref(),
                load: self.torque.map(|t| ("torque", t)),
            };
            loads.add(cx, &|k| j.key(k), &j.name, s, CoordinateKind::Slide)?;
        }
        cx.sys.constraints.push(Box::new(prismatic(
            &j.name,
            &pa,
            &pb,
            &axis_a,
            &[&n1, &n2],
            &orientation,
            j.coordinate,
        )));
        Ok(())
    }
}
