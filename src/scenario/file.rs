//! The scenario file as written: its top-level keys, each documented in
//! `trajectories/README.md`. Element entries are the spec structs of their element kinds
//! (`super::elements`); joint entries stay tables until their `type` picks the spec.

use serde::Deserialize;

use super::elements::actuator::ActuatorSpec;
use super::elements::damper::DamperSpec;
use super::elements::particle::ParticleSpec;
use super::elements::planar_body::BodySpec;
use super::elements::servo::ServoSpec;
use super::elements::spatial_body::SpatialBodySpec;
use super::elements::spring::SpringSpec;
use super::elements::start::StartSpec;

/// A scenario file as written; every key is documented in `trajectories/README.md`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// One line on what the scenario is.
    #[serde(default)]
    pub description: Option<String>,
    /// Uniform gravity [gx, gy] (or [gx, gy, gz]) in m/s²; none when absent.
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// The time grid.
    pub time: TimeSpec,
    /// Newton settings.
    #[serde(default)]
    pub newton: NewtonSpec,
    /// Planar director bodies.
    #[serde(default)]
    pub bodies: Vec<BodySpec>,
    /// Point masses.
    #[serde(default)]
    pub particles: Vec<ParticleSpec>,
    /// Planar joints, one table each; `type` (default `revolute`) chooses the joint type.
    #[serde(default)]
    pub joints: Vec<toml::Table>,
    /// Springs.
    #[serde(default)]
    pub springs: Vec<SpringSpec>,
    /// Viscous dampers between points.
    #[serde(default)]
    pub dampers: Vec<DamperSpec>,
    /// Spatial director bodies.
    #[serde(default)]
    pub spatial_bodies: Vec<SpatialBodySpec>,
    /// Spatial joints, one table each; `type` chooses the joint type.
    #[serde(default)]
    pub spatial_joints: Vec<toml::Table>,
    /// Servo constraints.
    #[serde(default)]
    pub servos: Vec<ServoSpec>,
    /// Actuators realising the servo constraints.
    #[serde(default)]
    pub actuators: Vec<ActuatorSpec>,
    /// The consistent start of servo problems.
    #[serde(default)]
    pub start: StartSpec,
    /// Settings that `servodyn compare` runs when given none on the command line.
    #[serde(default)]
    pub compare: Option<CompareSpec>,
}

/// The comparisons of a scenario file: damping values and/or sweeps over keys.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareSpec {
    /// Viscous friction d on every joint coordinate, one run per value.
    pub damping: Option<Vec<f64>>,
    /// Sweeps over scenario keys; several sweeps give every combination.
    #[serde(default)]
    pub sweep: Vec<SweepSpec>,
}

/// One swept key and its values.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The swept key (dotted path; may start with an entry's name).
    pub key: String,
    /// The values, any TOML values.
    pub values: Vec<toml::Value>,
}

/// The `[time]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// t_0 \[s\] (default 0).
    #[serde(default)]
    pub start: f64,
    /// The end of the run \[s\].
    pub end: f64,
    /// The step Δt \[s\].
    pub dt: f64,
}

/// The `[newton]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewtonSpec {
    /// Convergence tolerance of the scaled residual.
    pub tolerance: Option<f64>,
    /// Most iterations per step.
    pub max_iterations: Option<usize>,
    /// `auto` (default), `dense` or `sparse`.
    pub solver: Option<String>,
}
