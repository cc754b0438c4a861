//! Spatial director bodies (`[[spatial_bodies]]`): 12 coordinates, the Euler tensor from
//! `euler` or the principal moments of inertia, and an explicit initial pose.

use nalgebra::{Rotation3, Vector3};
use serde::Deserialize;

use crate::model::bodies::spatial::{Orthonormality, SpatialBody, SpatialPose, euler_from_inertia};
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// A spatial rigid body (12 director coordinates).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialBodySpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[spatial_bodies]]` key `mass` (see `trajectories/README.md`).
    pub mass: f64,
    /// Euler tensor values [E1, E2, E3].
    pub euler: Option<[f64; 3]>,
    /// Principal moments of inertia [J1, J2, J3] about the centre of mass (instead of `euler`).
    pub inertia: Option<[f64; 3]>,
    /// The `[[spatial_bodies]]` key `position` (see `trajectories/README.md`).
    pub position: [f64; 3],
    /// Rotation vector \[rad\] taking the world axes to the directors.
    pub rotation: Option<[f64; 3]>,
    /// The `[[spatial_bodies]]` key `velocity` (see `trajectories/README.md`).
    pub velocity: Option<[f64; 3]>,
    /// Angular velocity, world components [rad/s].
    pub omega: Option<[f64; 3]>,
    /// `columns` (default) or `rows`: which form of the orthonormality constraints.
    pub orthonormality: Option<String>,
}

/// The Euler tensor values from `euler`, or from the principal moments `inertia`.
fn euler(b: &SpatialBodySpec, cx: &Context) -> Result<[f64; 3], ScenarioError> {
    let key = |k: &str| format!("spatial_bodies[{}].{k}", b.name);
    let check = cx.check;
    match (b.euler, b.inertia) {
        (Some(e), None) => {
            for x in e {
                check.positive(&key("euler"), x)?;
            }
            Ok(e)
        }
        (None, Some(j)) => {
            for x in j {
                check.positive(&key("inertia"), x)?;
            }
            let e = euler_from_inertia(j);
            if e.iter().any(|x| *x < 0.0) {
                return Err(check.err(
                    key("inertia"),
                    format!(
                        "{j:?} violates the triangle inequalities J_i ≤ J_j + J_k of a real body"
                    ),
                ));
            }
            // A flat body (J_i = J_j + J_k) has E_i = 0: no mass on its director i, a singular
            // step.
            if e.contains(&0.0) {
                return Err(check.err(
                    key("inertia"),
                    format!(
                        "{j:?} is a flat body (one J_i equals the sum of the other two): its Euler tensor has a zero entry and the director formulation cannot move it; give it some thickness"
                    ),
                ));
            }
            Ok(e)
        }
        _ => Err(check.err(
            key("euler"),
            "give exactly one of `euler = [E1, E2, E3]` and `inertia = [J1, J2, J3]`",
        )),
    }
}

/// Adds the body's coordinates.
pub(crate) fn declare(b: &SpatialBodySpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("spatial_bodies[{}].{k}", b.name);
    let check = cx.check;
    let mass = check.positive(&key("mass"), b.mass)?;
    let euler = euler(b, cx)?;
    for (k, v) in [
        ("position", Some(b.position)),
        ("rotation", b.rotation),
        ("velocity", b.velocity),
        ("omega", b.omega),
    ] {
        if let Some(v) = v {
            check.finite_all(&key(k), &v)?;
        }
    }
    let orthonormality = match b.orthonormality.as_deref() {
        None | Some("columns") => Orthonormality::Columns,
        Some("rows") => Orthonormality::Rows,
        Some(other) => {
            return Err(check.err(
                key("orthonormality"),
                format!("\"{other}\" is not a form: expected \"columns\" (d_i·d_j = δ_ij) or \"rows\" (D Dᵀ = I)"),
            ));
        }
    };
    cx.add_spatial(SpatialBody {
        name: b.name.clone(),
        offset: cx.sys.dim(),
        mass,
        euler,
        orthonormality,
    });
    Ok(())
}

/// Writes every spatial body's initial pose into (q0, v0).
pub(crate) fn set_states(specs: &[SpatialBodySpec], cx: &mut Context) {
    let v3 = |x: Option<[f64; 3]>| {
        let x = x.unwrap_or([0.0; 3]);
        Vector3::new(x[0], x[1], x[2])
    };
    for (body, b) in cx.mech.spatial.iter().zip(specs) {
        let pose = SpatialPose {
            position: v3(Some(b.position)),
            rotation: Rotation3::new(v3(b.rotation)),
            velocity: v3(b.velocity),
            omega: v3(b.omega),
        };
        let (q, v) = body.state(&pose);
        let o = body.offset;
        cx.q0[o..o + 12].copy_from_slice(&q);
        cx.v0[o..o + 12].copy_from_slice(&v);
    }
}
