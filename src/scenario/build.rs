//! Building a mechanism from a parsed scenario: a driver over the element kinds' build steps,
//! phase by phase.

use std::collections::HashMap;

use super::GROUND;
use super::context::Context;
use super::elements::{
    actuator, damper, joints, particle, planar_body, servo, spatial_body, spring, start,
};
use super::error::{Check, ScenarioError};
use super::file::ScenarioFile;
use super::settings;
use crate::math::linalg::DenseMatrix;
use crate::model::mechanism::Mechanism;
use crate::scheme::bem::NewtonSettings;
use crate::scheme::simulate::TimeGrid;

/// Builds the mechanism, time grid and Newton settings of a parsed scenario.
pub(crate) fn build(
    spec: &ScenarioFile,
    file: &str,
) -> Result<(Mechanism, TimeGrid, NewtonSettings), ScenarioError> {
    let check = Check { file };
    let grid = settings::time_grid(&check, &spec.time)?;
    let newton = settings::newton(&check, &spec.newton)?;
    unique_names(spec, &check)?;
    let mut cx = Context::new(check);
    // Bodies, then the joints' coordinates: the order of q.
    each(&spec.bodies, &mut cx, planar_body::declare)?;
    each(&spec.particles, &mut cx, particle::declare)?;
    each(&spec.spatial_bodies, &mut cx, spatial_body::declare)?;
    let joints = joints::declare(&spec.joints, &spec.spatial_joints, &mut cx)?;
    // The initial state: explicit poses, then bodies placed through joints.
    cx.poses = spec
        .bodies
        .iter()
        .map(|b| planar_body::explicit_pose(b, &cx))
        .collect::<Result<_, _>>()?;
    joints::place(&joints, &mut cx);
    cx.q0 = vec![0.0; cx.sys.dim()];
    cx.v0 = vec![0.0; cx.sys.dim()];
    planar_body::set_states(&spec.bodies, &mut cx)?;
    particle::set_states(&spec.particles, &mut cx);
    spatial_body::set_states(&spec.spatial_bodies, &mut cx);
    // Constraints, forces, actuators and servos.
    for b in &cx.mech.bodies {
        cx.sys.constraints.push(Box::new(b.internal_constraints()));
    }
    for b in &cx.mech.spatial {
        cx.sys.constraints.push(Box::new(b.internal_constraints()));
    }
    joints::assemble(&joints, &mut cx)?;
    if let Some(g) = &spec.gravity {
        spring::build_gravity(g, &mut cx)?;
    }
    each(&spec.springs, &mut cx, spring::build)?;
    each(&spec.dampers, &mut cx, damper::build)?;
    each(&spec.actuators, &mut cx, actuator::build)?;
    each(&spec.servos, &mut cx, servo::build)?;
    servo::check_count(&cx)?;
    initial_state_consistent(&cx)?;
    planar_body::draw_outlines(&mut cx);
    start::solve(&spec.start, grid.start, &mut cx)?;
    let Context {
        mut mech,
        sys,
        q0,
        v0,
        ..
    } = cx;
    (mech.system, mech.q0, mech.v0) = (sys, q0, v0);
    Ok((mech, grid, newton))
}

/// Runs an element kind's build step on each of its entries, in order.
fn each<T>(
    entries: &[T],
    cx: &mut Context,
    step: fn(&T, &mut Context) -> Result<(), ScenarioError>,
) -> Result<(), ScenarioError> {
    entries.iter().try_for_each(|e| step(e, cx))
}

/// Every entry's name is usable and unique across all kinds.
fn unique_names(spec: &ScenarioFile, check: &Check) -> Result<(), ScenarioError> {
    let table_name = |t: &toml::Table| {
        t.get("name")
            .and_then(|n| n.as_str())
            .unwrap_or_default()
            .to_string()
    };
    let all = [
        (
            "bodies",
            spec.bodies
                .iter()
                .map(|b| b.name.clone())
                .collect::<Vec<_>>(),
        ),
        (
            "particles",
            spec.particles.iter().map(|p| p.name.clone()).collect(),
        ),
        ("joints", spec.joints.iter().map(table_name).collect()),
        (
            "spatial_bodies",
            spec.spatial_bodies.iter().map(|b| b.name.clone()).collect(),
        ),
        (
            "spatial_joints",
            spec.spatial_joints.iter().map(table_name).collect(),
        ),
        (
            "springs",
            spec.springs.iter().map(|s| s.name.clone()).collect(),
        ),
        (
            "dampers",
            spec.dampers.iter().map(|d| d.name.clone()).collect(),
        ),
        (
            "servos",
            spec.servos.iter().map(|s| s.name.clone()).collect(),
        ),
        (
            "actuators",
            spec.actuators.iter().map(|a| a.name.clone()).collect(),
        ),
    ];
    let mut names: HashMap<&str, &str> = HashMap::new();
    for (group, list) in &all {
        for name in list {
            let key = format!("{group}[{name}].name");
            if name.is_empty() || name.contains(['.', ',', '=', '"']) || name == GROUND {
                return Err(check.err(
                    key,
                    format!(
                        "`{name}` is not a usable name (non-empty, no . , = \", not `{GROUND}`)"
                    ),
                ));
            }
            if let Some(other) = names.insert(name, group) {
                return Err(check.err(
                    key,
                    format!("the name `{name}` is used twice (also in {other})"),
                ));
            }
        }
    }
    Ok(())
}

/// The initial state must satisfy the constraints and their velocity form.
fn initial_state_consistent(cx: &Context) -> Result<(), ScenarioError> {
    let (sys, q0, v0) = (&cx.sys, &cx.q0, &cx.v0);
    let scale_q = q0.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let scale_v = v0.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let mut g = DenseMatrix::zeros(sys.constraint_count(), sys.dim());
    sys.add_jacobian(q0, 0, 0, &mut g);
    let phi = sys.constraint_values(q0);
    let gv = g.mul_vec(v0);
    let mut worst: Option<(String, f64, &str)> = None;
    sys.for_each_constraint(|row, c| {
        for k in row..row + c.rows() {
            for (value, scale, what) in
                [(phi[k], scale_q, "position"), (gv[k], scale_v, "velocity")]
            {
                let rel = value.abs() / scale;
                if rel > 1e-9 && worst.as_ref().is_none_or(|w| rel > w.1) {
                    worst = Some((c.name().to_string(), rel, what));
                }
            }
        }
    });
    match worst {
        Some((name, rel, what)) => Err(cx.err(
            "bodies",
            format!(
                "the initial {what}s violate the constraint `{name}` (relative violation {rel:.3e}); check the bodies' `position`/`angle`/`velocity` against the joints"
            ),
        )),
        None => Ok(()),
    }
}
