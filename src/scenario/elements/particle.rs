//! Particles (`[[particles]]`): point masses with 1, 2 or 3 coordinates.

use serde::Deserialize;

use crate::model::bodies::particle::Particle;
use crate::scenario::context::Context;
use crate::scenario::error::ScenarioError;

/// A `[[particles]]` entry: a point mass.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[particles]]` key `mass` (see `trajectories/README.md`).
    pub mass: f64,
    /// The `[[particles]]` key `position` (see `trajectories/README.md`).
    pub position: Vec<f64>,
    /// The `[[particles]]` key `velocity` (see `trajectories/README.md`).
    pub velocity: Option<Vec<f64>>,
}

/// Adds the particle's coordinates.
pub(crate) fn declare(p: &ParticleSpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("particles[{}].{k}", p.name);
    let check = cx.check;
    let mass = check.positive(&key("mass"), p.mass)?;
    let dim = p.position.len();
    if !(1..=3).contains(&dim) {
        return Err(check.err(
            key("position"),
            format!("expected 1, 2 or 3 coordinates, got {dim}"),
        ));
    }
    check.finite_all(&key("position"), &p.position)?;
    if let Some(v) = &p.velocity {
        if v.len() != dim {
            return Err(check.err(
                key("velocity"),
                format!("expected {dim} components like `position`, got {}", v.len()),
            ));
        }
        check.finite_all(&key("velocity"), v)?;
    }
    let particle = Particle {
        name: p.name.clone(),
        offset: cx.sys.dim(),
        dim,
        mass,
    };
    cx.sys
        .add_coordinates(&particle.masses(), particle.coordinate_names());
    cx.mech.particles.push(particle);
    Ok(())
}

/// Writes every particle's initial position and velocity into (q0, v0).
pub(crate) fn set_states(specs: &[ParticleSpec], cx: &mut Context) {
    for (part, p) in cx.mech.particles.iter().zip(specs) {
        let o = part.offset;
        cx.q0[o..o + part.dim].copy_from_slice(&p.position);
        if let Some(v) = &p.velocity {
            cx.v0[o..o + part.dim].copy_from_slice(v);
        }
    }
}
