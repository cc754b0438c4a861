//! Scenario files: TOML descriptions of a mechanism, its initial state and the integrator
//! settings (documented key by key in `trajectories/README.md`), and the `--set` overrides.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Rotation2, Rotation3, Vector2, Vector3};
use serde::Deserialize;

use crate::math::linalg::SolverKind;
use crate::math::quadratic::Quadratic;
use crate::model::bodies::particle::Particle;
use crate::model::bodies::planar::{PlanarBody, PlanarPose};
use crate::model::bodies::spatial::{Orthonormality, SpatialBody, SpatialPose, euler_from_inertia};
use crate::model::forces::damper::ViscousDamper;
use crate::model::forces::friction::{FrictionLaw, JointFriction};
use crate::model::forces::gravity::gravity;
use crate::model::forces::input::{PrescribedForce, TimeFunction};
use crate::model::forces::spring::{PointSpring, QuadraticPotential};
use crate::model::joints::angle::AugmentedAngle;
use crate::model::joints::revolute::revolute;
use crate::model::joints::spatial::{prismatic, revolute_axis, spherical};
use crate::model::mechanism::{JointAngle, Mechanism};
use crate::model::servo::path::{Path as ServoPath, Waypoint};
use crate::model::servo::{Actuator, PointServo};
use crate::model::{Constraint, System};
use crate::scheme::bem::NewtonSettings;
use crate::scheme::simulate::TimeGrid;
use crate::scheme::start::{Hold, consistent_start};

/// The name that stands for the fixed ground in joints, springs and dampers.
pub const GROUND: &str = "ground";

/// A scenario file as written; every key is documented in `trajectories/README.md`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// The top-level key `description` (see `trajectories/README.md`).
    #[serde(default)]
    pub description: Option<String>,
    /// Uniform gravity [gx, gy] in m/s²; none when absent.
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// The top-level key `time` (see `trajectories/README.md`).
    pub time: TimeSpec,
    /// The top-level key `newton` (see `trajectories/README.md`).
    #[serde(default)]
    pub newton: NewtonSpec,
    /// The top-level key `bodies` (see `trajectories/README.md`).
    #[serde(default)]
    pub bodies: Vec<BodySpec>,
    /// The top-level key `particles` (see `trajectories/README.md`).
    #[serde(default)]
    pub particles: Vec<ParticleSpec>,
    /// The top-level key `joints` (see `trajectories/README.md`).
    #[serde(default)]
    pub joints: Vec<JointSpec>,
    /// The top-level key `springs` (see `trajectories/README.md`).
    #[serde(default)]
    pub springs: Vec<SpringSpec>,
    /// The top-level key `dampers` (see `trajectories/README.md`).
    #[serde(default)]
    pub dampers: Vec<DamperSpec>,
    /// The top-level key `spatial_bodies` (see `trajectories/README.md`).
    #[serde(default)]
    pub spatial_bodies: Vec<SpatialBodySpec>,
    /// The top-level key `spatial_joints` (see `trajectories/README.md`).
    #[serde(default)]
    pub spatial_joints: Vec<SpatialJointSpec>,
    /// The top-level key `servos` (see `trajectories/README.md`).
    #[serde(default)]
    pub servos: Vec<ServoSpec>,
    /// The top-level key `actuators` (see `trajectories/README.md`).
    #[serde(default)]
    pub actuators: Vec<ActuatorSpec>,
    /// The top-level key `start` (see `trajectories/README.md`).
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
    /// Viscous friction d on every augmented joint angle, one run per value.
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
    /// The `[time]` key `start` (see `trajectories/README.md`).
    #[serde(default)]
    pub start: f64,
    /// The `[time]` key `end` (see `trajectories/README.md`).
    pub end: f64,
    /// The `[time]` key `dt` (see `trajectories/README.md`).
    pub dt: f64,
}

/// The `[newton]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewtonSpec {
    /// The `[newton]` key `tolerance` (see `trajectories/README.md`).
    pub tolerance: Option<f64>,
    /// The `[newton]` key `max_iterations` (see `trajectories/README.md`).
    pub max_iterations: Option<usize>,
    /// `auto` (default), `dense` or `sparse`.
    pub solver: Option<String>,
}

/// A uniform bar, `bar = { length, width }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarSpec {
    /// The `bar` key `length` (see `trajectories/README.md`).
    pub length: f64,
    /// The `bar` key `width` (see `trajectories/README.md`).
    pub width: f64,
}

/// A `[[bodies]]` entry: a planar rigid body.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[bodies]]` key `mass` (see `trajectories/README.md`).
    pub mass: f64,
    /// The `[[bodies]]` key `euler` (see `trajectories/README.md`).
    pub euler: Option<[f64; 2]>,
    /// The `[[bodies]]` key `bar` (see `trajectories/README.md`).
    pub bar: Option<BarSpec>,
    /// The `[[bodies]]` key `position` (see `trajectories/README.md`).
    pub position: Option<[f64; 2]>,
    /// The `[[bodies]]` key `angle` (see `trajectories/README.md`).
    pub angle: Option<f64>,
    /// The `[[bodies]]` key `angle_deg` (see `trajectories/README.md`).
    pub angle_deg: Option<f64>,
    /// The `[[bodies]]` key `velocity` (see `trajectories/README.md`).
    pub velocity: Option<[f64; 2]>,
    /// The `[[bodies]]` key `omega` (see `trajectories/README.md`).
    pub omega: Option<f64>,
}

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

/// A joint's `friction` table (see "Friction laws" in `trajectories/README.md`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSpec {
    /// `viscous`, `coulomb`, `stribeck`, or a sum such as `coulomb+viscous`.
    #[serde(default = "viscous")]
    pub law: String,
    /// Viscous coefficient d [N m s/rad].
    pub d: Option<f64>,
    /// Coulomb level τ_C [N m].
    pub coulomb: Option<f64>,
    /// Static peak τ_S ≥ τ_C [N m] (Stribeck).
    pub static_peak: Option<f64>,
    /// Stribeck rate ω_S [rad/s] (Stribeck).
    pub stribeck_rate: Option<f64>,
    /// Smoothing rate ε of the dry-friction sign [rad/s] (Coulomb, Stribeck).
    pub smoothing: Option<f64>,
}

fn viscous() -> String {
    "viscous".to_string()
}

fn yes() -> bool {
    true
}

/// A `[[joints]]` entry: a planar revolute joint, with its augmented angle.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[joints]]` key `type` (see `trajectories/README.md`).
    #[serde(rename = "type", default = "revolute_kind")]
    pub kind: String,
    /// The `[[joints]]` key `parent` (see `trajectories/README.md`).
    pub parent: String,
    /// The `[[joints]]` key `parent_point` (see `trajectories/README.md`).
    #[serde(default)]
    pub parent_point: [f64; 2],
    /// The `[[joints]]` key `child` (see `trajectories/README.md`).
    pub child: String,
    /// The `[[joints]]` key `child_point` (see `trajectories/README.md`).
    #[serde(default)]
    pub child_point: [f64; 2],
    /// The `[[joints]]` key `augmented` (see `trajectories/README.md`).
    #[serde(default = "yes")]
    pub augmented: bool,
    /// The `[[joints]]` key `parent_reference` (see `trajectories/README.md`).
    pub parent_reference: Option<[f64; 2]>,
    /// The `[[joints]]` key `child_reference` (see `trajectories/README.md`).
    pub child_reference: Option<[f64; 2]>,
    /// The `[[joints]]` key `angle` (see `trajectories/README.md`).
    pub angle: Option<f64>,
    /// The `[[joints]]` key `angle_deg` (see `trajectories/README.md`).
    pub angle_deg: Option<f64>,
    /// The `[[joints]]` key `rate` (see `trajectories/README.md`).
    pub rate: Option<f64>,
    /// The `[[joints]]` key `friction` (see `trajectories/README.md`).
    pub friction: Option<FrictionSpec>,
    /// The `[[joints]]` key `torque` (see `trajectories/README.md`).
    pub torque: Option<f64>,
}

fn revolute_kind() -> String {
    "revolute".to_string()
}

/// One end of a spring or damper.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndSpec {
    /// The key of a spring or damper end `body` (see `trajectories/README.md`).
    pub body: Option<String>,
    /// The key of a spring or damper end `point` (see `trajectories/README.md`).
    pub point: Option<[f64; 2]>,
    /// The key of a spring or damper end `particle` (see `trajectories/README.md`).
    pub particle: Option<String>,
    /// The key of a spring or damper end `ground` (see `trajectories/README.md`).
    pub ground: Option<Vec<f64>>,
}

/// A `[[springs]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[springs]]` key `stiffness` (see `trajectories/README.md`).
    pub stiffness: f64,
    /// The `[[springs]]` key `rest_length` (see `trajectories/README.md`).
    #[serde(default)]
    pub rest_length: f64,
    /// The `[[springs]]` key `a` (see `trajectories/README.md`).
    pub a: EndSpec,
    /// The `[[springs]]` key `b` (see `trajectories/README.md`).
    pub b: EndSpec,
}

/// A `[[dampers]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamperSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[dampers]]` key `coefficient` (see `trajectories/README.md`).
    pub coefficient: f64,
    /// The `[[dampers]]` key `a` (see `trajectories/README.md`).
    pub a: EndSpec,
    /// The `[[dampers]]` key `b` (see `trajectories/README.md`).
    pub b: EndSpec,
}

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

/// A joint between spatial bodies (or a spatial body and the ground).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialJointSpec {
    /// Name used in messages and output.
    pub name: String,
    /// `spherical` or `revolute`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The `[[spatial_joints]]` key `parent` (see `trajectories/README.md`).
    pub parent: String,
    /// The `[[spatial_joints]]` key `parent_point` (see `trajectories/README.md`).
    #[serde(default)]
    pub parent_point: [f64; 3],
    /// The `[[spatial_joints]]` key `child` (see `trajectories/README.md`).
    pub child: String,
    /// The `[[spatial_joints]]` key `child_point` (see `trajectories/README.md`).
    #[serde(default)]
    pub child_point: [f64; 3],
    /// Revolute: the axis, body-fixed on the parent (world on the ground).
    pub parent_axis: Option<[f64; 3]>,
    /// Revolute: the axis, body-fixed on the child.
    pub child_axis: Option<[f64; 3]>,
    /// Revolute: add the joint angle Θ about the axis as a coordinate (default true).
    #[serde(default = "yes")]
    pub augmented: bool,
    /// Revolute: vector perpendicular to the axis on the parent from which Θ is measured.
    pub parent_reference: Option<[f64; 3]>,
    /// Revolute: vector perpendicular to the axis on the child to which Θ is measured.
    pub child_reference: Option<[f64; 3]>,
    /// Revolute: the initial Θ \[rad\], to pick its branch (it must match the poses).
    pub angle: Option<f64>,
    /// Revolute: friction on Θ, as for planar joints.
    pub friction: Option<FrictionSpec>,
    /// Revolute: a constant prescribed torque on Θ [N m].
    pub torque: Option<f64>,
}

/// A servo constraint: a body point (or a particle) follows a path.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The `[[servos]]` key `body` (see `trajectories/README.md`).
    pub body: Option<String>,
    /// The `[[servos]]` key `point` (see `trajectories/README.md`).
    pub point: Option<Vec<f64>>,
    /// The `[[servos]]` key `particle` (see `trajectories/README.md`).
    pub particle: Option<String>,
    /// The `[[servos]]` key `path` (see `trajectories/README.md`).
    pub path: PathSpec,
    /// Weight of the servo equations in the torque-limited step (default 1).
    pub weight: Option<f64>,
}

/// A rest-to-rest path `from` → `to` on [t1, t2], or a chain of such segments through
/// `waypoints`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// The key of a servo `path` `from` (see `trajectories/README.md`).
    pub from: Option<Vec<f64>>,
    /// The key of a servo `path` `to` (see `trajectories/README.md`).
    pub to: Option<Vec<f64>>,
    /// The key of a servo `path` `t1` (see `trajectories/README.md`).
    pub t1: Option<f64>,
    /// The key of a servo `path` `t2` (see `trajectories/README.md`).
    pub t2: Option<f64>,
    /// The key of a servo `path` `waypoints` (see `trajectories/README.md`).
    pub waypoints: Option<Vec<WaypointSpec>>,
}

/// A waypoint `{ t, point }` of a path.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// The key of a waypoint `t` (see `trajectories/README.md`).
    pub t: f64,
    /// The key of a waypoint `point` (see `trajectories/README.md`).
    pub point: Vec<f64>,
}

/// An actuator: an unknown torque on a joint's augmented angle.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Name used in messages and output.
    pub name: String,
    /// The joint whose augmented angle (or slide) the actuator drives.
    pub joint: Option<String>,
    /// Instead of `joint`: a coordinate by name, e.g. `mass.x` (a particle coordinate).
    pub coordinate: Option<String>,
    /// Torque bounds: `limit = 500.0` for ±500 N m, or `limit = [lo, hi]`.
    pub limit: Option<LimitSpec>,
}

/// A symmetric limit ±L or a range [lo, hi].
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum LimitSpec {
    /// ±L.
    Symmetric(f64),
    /// [lo, hi].
    Range([f64; 2]),
}

/// Settings of the consistent-start solve of servo problems.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Joint names (their augmented angle is held) or body names (their orientation is held);
    /// default: every augmented angle without an actuator.
    pub hold: Option<Vec<String>>,
}

/// What went wrong with a scenario, with the file and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The scenario file.
        file: String,
        /// The system's reason.
        message: String,
    },
    /// Not TOML, or not the scenario's structure (toml's message with line and column).
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: String,
        /// What is wrong, and where.
        message: String,
    },
    /// A value outside its range, or references that do not fit together.
    #[error("{file}: {key}: {message}")]
    Invalid {
        /// The scenario file.
        file: String,
        /// The key path, e.g. `bodies[bar].mass`.
        key: String,
        /// What was expected and what was found.
        message: String,
    },
    /// A `--set` argument that cannot be applied.
    #[error("--set {arg}: {message}")]
    Override {
        /// The argument as given.
        arg: String,
        /// Why it cannot be applied.
        message: String,
    },
}

/// A loaded scenario: the mechanism, the time grid and the Newton settings.
pub struct Scenario {
    /// The file name, for messages.
    pub file: String,
    /// The file as parsed (after `extends` and `--set`).
    pub spec: ScenarioFile,
    /// The built mechanism and its initial state.
    pub mechanism: Mechanism,
    /// The time grid.
    pub grid: TimeGrid,
    /// The Newton settings.
    pub newton: NewtonSettings,
}

/// Reads a scenario file, applies `--set KEY=VALUE` overrides and builds the mechanism.
pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    from_str(&text, &file, overrides)
}

/// Like [`load`], from the file's text; `file` names it in messages.
pub fn from_str(text: &str, file: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let parse = |message: String| ScenarioError::Parse {
        file: file.to_string(),
        message: suggest_field(&message),
    };
    let table: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
    let extends = table.contains_key("extends");
    let spec: ScenarioFile = if overrides.is_empty() && !extends {
        // Straight from the text, so that errors point at the file's lines.
        toml::from_str(text).map_err(|e| parse(e.to_string()))?
    } else {
        let mut table = resolve_extends(table, Path::new(file), 0)?;
        for arg in overrides {
            apply_override(&mut table, arg)?;
        }
        let patched = toml::to_string(&table).map_err(|e| parse(e.to_string()))?;
        let what = match (extends, overrides.is_empty()) {
            (true, true) => "merged with the scenario it extends",
            (true, false) => "merged with the scenario it extends and with the --set overrides",
            _ => "with the --set overrides",
        };
        toml::from_str(&patched)
            .map_err(|e| parse(format!("{what} (lines count in the merged text): {e}")))?
    };
    let (mechanism, grid, newton) = build(&spec, file).map_err(|e| match e {
        ScenarioError::Invalid { file, key, message } => {
            let message = match locate(text, &key) {
                Some((line, column)) => format!("{message} (line {line}, column {column})"),
                None => message,
            };
            ScenarioError::Invalid { file, key, message }
        }
        other => other,
    })?;
    Ok(Scenario {
        file: file.to_string(),
        spec,
        mechanism,
        grid,
        newton,
    })
}

/// Levenshtein distance of two short strings.
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Adds "did you mean `x`?" to toml's "unknown field `y`, expected one of `a`, `b`" errors.
fn suggest_field(message: &str) -> String {
    let Some(start) = message.find("unknown field `") else {
        return message.to_string();
    };
    let rest = &message[start + "unknown field `".len()..];
    let Some(end) = rest.find('`') else {
        return message.to_string();
    };
    let unknown = &rest[..end];
    let Some(list) = rest.find("expected one of ").map(|i| &rest[i..]) else {
        return message.to_string();
    };
    let known: Vec<&str> = list.split('`').skip(1).step_by(2).collect();
    let best = known
        .iter()
        .map(|k| (edit_distance(unknown, k), *k))
        .min()
        .filter(|(d, k)| *d <= 2.max(k.len() / 3));
    match best {
        Some((_, k)) => format!("{}\ndid you mean `{k}`?", message.trim_end()),
        None => message.to_string(),
    }
}

/// The line of a key such as `bodies[bar].mass` or `time.dt` in the scenario text, found by
/// its table header or entry name and then the key's line; `None` when it is not written
/// there (a default, an override, or a key of an extended base).
fn locate(text: &str, key: &str) -> Option<(usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let (head, field) = match key.rsplit_once('.') {
        Some((h, f)) => (h, f),
        None => ("", key),
    };
    let field = field.split(['[', ',']).next()?.trim();
    // Where the enclosing table starts: `[head]`, or the entry `name = "x"` of `group[x]`.
    let start = if head.is_empty() {
        Some(0)
    } else if let Some((group, rest)) = head.split_once('[') {
        let name = rest.split(']').next()?;
        let header = format!("[[{group}]]");
        let mut found = None;
        let mut in_group = false;
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim();
            if t.starts_with("[[") || (t.starts_with('[') && !t.starts_with("[[")) {
                in_group = t == header;
            }
            let is_name = t.starts_with("name")
                && (t.contains(&format!("\"{name}\"")) || t.contains(&format!("'{name}'")));
            if in_group && is_name {
                found = Some(i);
                break;
            }
        }
        found
    } else {
        let header = format!("[{head}]");
        lines.iter().position(|l| l.trim() == header)
    }?;
    for (i, l) in lines.iter().enumerate().skip(start) {
        let t = l.trim_start();
        if i > start && (t.starts_with("[[") || t.starts_with('[')) && !t.starts_with("[ ") {
            break;
        }
        let key_here = t.split(['=', ' ']).next().unwrap_or("");
        if key_here == field
            || t.starts_with(&format!("{field} ="))
            || t.contains(&format!(" {field} ="))
            || t.contains(&format!("{{ {field} ="))
        {
            let column = l
                .find(&format!("{field} ="))
                .or_else(|| l.find(field))
                .unwrap_or(0)
                + 1;
            return Some((i + 1, column));
        }
    }
    None
}

/// Replaces `extends = "base.toml"` (relative to the file) by the base scenario with this
/// file's keys merged over it: tables merge key by key, arrays of named tables (bodies,
/// joints, …) merge entry by entry by `name` (new names are appended), other values replace.
fn resolve_extends(
    mut table: toml::Table,
    file: &Path,
    depth: usize,
) -> Result<toml::Table, ScenarioError> {
    let Some(base) = table.remove("extends") else {
        return Ok(table);
    };
    let invalid = |message: String| ScenarioError::Invalid {
        file: file.display().to_string(),
        key: "extends".into(),
        message,
    };
    let toml::Value::String(base) = base else {
        return Err(invalid(
            "expected the path of a scenario file (a string)".into(),
        ));
    };
    if depth >= 8 {
        return Err(invalid("more than 8 levels of `extends` (a cycle?)".into()));
    }
    let base_path = file.parent().unwrap_or(Path::new(".")).join(&base);
    let base_file = base_path.display().to_string();
    let text = std::fs::read_to_string(&base_path)
        .map_err(|e| invalid(format!("cannot read `{base_file}`: {e}")))?;
    let base_table: toml::Table = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
        file: base_file.clone(),
        message: e.to_string(),
    })?;
    let mut merged = resolve_extends(base_table, &base_path, depth + 1)?;
    merge(&mut merged, table);
    Ok(merged)
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (Some(toml::Value::Array(b)), toml::Value::Array(o))
                if o.iter().all(|v| v.get("name").is_some())
                    && b.iter().all(|v| v.get("name").is_some()) =>
            {
                for item in o {
                    let name = item.get("name").cloned();
                    match b.iter_mut().find(|x| x.get("name") == name.as_ref()) {
                        Some(toml::Value::Table(existing)) => {
                            if let toml::Value::Table(t) = item {
                                merge(existing, t);
                            }
                        }
                        _ => b.push(item),
                    }
                }
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// Arrays of named entries, which `--set` keys may address by entry name.
const NAMED_ARRAYS: [&str; 9] = [
    "bodies",
    "particles",
    "joints",
    "spatial_bodies",
    "spatial_joints",
    "springs",
    "dampers",
    "servos",
    "actuators",
];

/// A key may start with an entry name instead of its array: `joint3.friction.d` stands for
/// `joints.joint3.friction.d` when `joint3` is not a top-level key.
pub fn resolve_key(table: &toml::Table, key: &str) -> String {
    let first = key.split('.').next().unwrap_or("");
    if table.contains_key(first) {
        return key.to_string();
    }
    for array in NAMED_ARRAYS {
        if let Some(toml::Value::Array(items)) = table.get(array)
            && items
                .iter()
                .any(|v| v.get("name").and_then(|n| n.as_str()) == Some(first))
        {
            return format!("{array}.{key}");
        }
    }
    key.to_string()
}

/// Parses the value of `--set KEY=VALUE` as TOML, or as a bare string when it is not TOML.
fn parse_value(raw: &str) -> toml::Value {
    let raw = raw.trim();
    match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Sets a dotted key. In an array of tables a segment selects the element whose `name` is the
/// segment, or the element with that index.
pub fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ScenarioError> {
    let fail = |message: String| ScenarioError::Override {
        arg: arg.to_string(),
        message,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| fail("expected KEY=VALUE, e.g. joints.hinge.friction.d=0".into()))?;
    let key = resolve_key(table, key.trim());
    let segments: Vec<&str> = key.split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(fail(format!("`{key}` is not a dotted key path")));
    }
    let value = parse_value(raw);
    let mut current = table;
    let mut i = 0;
    while i < segments.len() {
        let seg = segments[i];
        let last = i + 1 == segments.len();
        if last {
            current.insert(seg.to_string(), value);
            return Ok(());
        }
        let entry = current
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(items) => {
                let selector = segments[i + 1];
                let names: Vec<String> = items
                    .iter()
                    .filter_map(|v| v.get("name").and_then(|n| n.as_str()).map(String::from))
                    .collect();
                let index = items
                    .iter()
                    .position(|v| v.get("name").and_then(|n| n.as_str()) == Some(selector))
                    .or_else(|| selector.parse::<usize>().ok().filter(|&k| k < items.len()))
                    .ok_or_else(|| {
                        fail(format!(
                            "`{seg}` has no entry named `{selector}` (names: {})",
                            names.join(", ")
                        ))
                    })?;
                i += 1;
                if i + 1 == segments.len() {
                    return Err(fail(format!("`{seg}.{selector}` is a table, not a value")));
                }
                match &mut items[index] {
                    toml::Value::Table(t) => t,
                    _ => return Err(fail(format!("`{seg}.{selector}` is not a table"))),
                }
            }
            _ => return Err(fail(format!("`{seg}` is a value, not a table"))),
        };
        i += 1;
    }
    Ok(())
}

/// Validation helper carrying the file name.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn err(&self, key: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.into(),
            message: message.into(),
        }
    }

    fn finite(&self, key: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected a finite number, got {x}")))
        }
    }

    fn positive(&self, key: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected a positive number, got {x}")))
        }
    }

    fn non_negative(&self, key: &str, x: f64) -> Result<f64, ScenarioError> {
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected a number ≥ 0, got {x}")))
        }
    }

    fn finite_all(&self, key: &str, xs: &[f64]) -> Result<(), ScenarioError> {
        for x in xs {
            self.finite(key, *x)?;
        }
        Ok(())
    }
}

/// An angle given in radians (`key`) or degrees (`key_deg`), at most one of them.
fn angle_of(
    check: &Check,
    key: &str,
    rad: Option<f64>,
    deg: Option<f64>,
) -> Result<Option<f64>, ScenarioError> {
    match (rad, deg) {
        (Some(_), Some(_)) => Err(check.err(
            format!("{key}, {key}_deg"),
            "give the angle once, in radians or in degrees",
        )),
        (Some(r), None) => Ok(Some(check.finite(key, r)?)),
        (None, Some(d)) => Ok(Some(check.finite(&format!("{key}_deg"), d)?.to_radians())),
        (None, None) => Ok(None),
    }
}

fn rotate(angle: f64, u: [f64; 2]) -> Vector2<f64> {
    Rotation2::new(angle) * Vector2::new(u[0], u[1])
}

/// Planar cross product ω × r = ω (−r_y, r_x).
fn omega_cross(omega: f64, r: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-r.y, r.x) * omega
}

fn direction_angle(v: Vector2<f64>) -> f64 {
    v.y.atan2(v.x)
}

/// Builds the mechanism, time grid and Newton settings of a parsed scenario.
pub fn build(
    spec: &ScenarioFile,
    file: &str,
) -> Result<(Mechanism, TimeGrid, NewtonSettings), ScenarioError> {
    let check = Check { file };

    // Time grid and Newton settings.
    let t = &spec.time;
    check.finite("time.start", t.start)?;
    check.positive("time.dt", t.dt)?;
    check.finite("time.end", t.end)?;
    if t.end <= t.start {
        return Err(check.err(
            "time.end",
            format!("must be after time.start = {}, got {}", t.start, t.end),
        ));
    }
    if t.dt > t.end - t.start {
        return Err(check.err(
            "time.dt",
            format!(
                "the step {} is longer than the run ({} s)",
                t.dt,
                t.end - t.start
            ),
        ));
    }
    const MAX_STEPS: f64 = 1e8;
    if (t.end - t.start) / t.dt > MAX_STEPS {
        return Err(check.err(
            "time.dt",
            format!(
                "{:.3e} steps from time.start to time.end; at most {MAX_STEPS:e} are allowed",
                (t.end - t.start) / t.dt
            ),
        ));
    }
    let grid = TimeGrid::new(t.start, t.end, t.dt);
    let mut newton = NewtonSettings::default();
    if let Some(tol) = spec.newton.tolerance {
        newton.tolerance = check.positive("newton.tolerance", tol)?;
    }
    if let Some(it) = spec.newton.max_iterations {
        if it == 0 {
            return Err(check.err("newton.max_iterations", "expected at least 1"));
        }
        newton.max_iterations = it;
    }
    if let Some(kind) = &spec.newton.solver {
        newton.solver = match kind.as_str() {
            "auto" => SolverKind::Auto,
            "dense" => SolverKind::Dense,
            "sparse" => SolverKind::Sparse,
            other => {
                return Err(check.err(
                    "newton.solver",
                    format!("unknown solver `{other}` (known: auto, dense, sparse)"),
                ));
            }
        };
    }

    // Names.
    let mut names: HashMap<&str, &str> = HashMap::new();
    let all = spec
        .bodies
        .iter()
        .map(|b| (b.name.as_str(), "bodies"))
        .chain(
            spec.particles
                .iter()
                .map(|p| (p.name.as_str(), "particles")),
        )
        .chain(spec.joints.iter().map(|j| (j.name.as_str(), "joints")))
        .chain(
            spec.spatial_bodies
                .iter()
                .map(|b| (b.name.as_str(), "spatial_bodies")),
        )
        .chain(
            spec.spatial_joints
                .iter()
                .map(|j| (j.name.as_str(), "spatial_joints")),
        )
        .chain(spec.springs.iter().map(|s| (s.name.as_str(), "springs")))
        .chain(spec.dampers.iter().map(|d| (d.name.as_str(), "dampers")))
        .chain(spec.servos.iter().map(|d| (d.name.as_str(), "servos")))
        .chain(
            spec.actuators
                .iter()
                .map(|d| (d.name.as_str(), "actuators")),
        );
    for (name, group) in all {
        let key = format!("{group}[{name}].name");
        if name.is_empty() || name.contains(['.', ',', '=', '"']) || name == GROUND {
            return Err(check.err(
                key,
                format!("`{name}` is not a usable name (non-empty, no . , = \", not `{GROUND}`)"),
            ));
        }
        if let Some(other) = names.insert(name, group) {
            return Err(check.err(
                key,
                format!("the name `{name}` is used twice (also in {other})"),
            ));
        }
    }

    let mut mech = Mechanism::default();
    let mut sys = System::default();

    // Bodies.
    for b in &spec.bodies {
        let key = |k: &str| format!("bodies[{}].{k}", b.name);
        let mass = check.positive(&key("mass"), b.mass)?;
        let euler = match (&b.euler, &b.bar) {
            (Some(e), None) => [
                check.positive(&key("euler"), e[0])?,
                check.positive(&key("euler"), e[1])?,
            ],
            (None, Some(bar)) => {
                let l = check.positive(&key("bar.length"), bar.length)?;
                let w = check.positive(&key("bar.width"), bar.width)?;
                // Uniform bar with its long axis along d2: E1 = M w²/12, E2 = M l²/12.
                [mass * w * w / 12.0, mass * l * l / 12.0]
            }
            (Some(_), Some(_)) => {
                return Err(check.err(key("euler"), "give either `euler` or `bar`, not both"));
            }
            (None, None) => {
                return Err(check.err(
                    key("euler"),
                    "missing: give the Euler tensor values `euler = [E1, E2]` or `bar = { length, width }`",
                ));
            }
        };
        let offset = sys.dim();
        let body = PlanarBody {
            name: b.name.clone(),
            offset,
            mass,
            euler,
        };
        sys.add_coordinates(&body.masses(), body.coordinate_names());
        mech.bodies.push(body);
    }

    // Particles.
    for p in &spec.particles {
        let key = |k: &str| format!("particles[{}].{k}", p.name);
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
        let offset = sys.dim();
        let particle = Particle {
            name: p.name.clone(),
            offset,
            dim,
            mass,
        };
        sys.add_coordinates(&particle.masses(), particle.coordinate_names());
        mech.particles.push(particle);
    }

    // Spatial bodies.
    for b in &spec.spatial_bodies {
        let key = |k: &str| format!("spatial_bodies[{}].{k}", b.name);
        let mass = check.positive(&key("mass"), b.mass)?;
        let euler = match (b.euler, b.inertia) {
            (Some(e), None) => {
                for x in e {
                    check.positive(&key("euler"), x)?;
                }
                e
            }
            (None, Some(j)) => {
                for x in j {
                    check.positive(&key("inertia"), x)?;
                }
                let e = euler_from_inertia(j);
                if e.iter().any(|x| *x < 0.0) {
                    return Err(check.err(
                        key("inertia"),
                        format!("{j:?} violates the triangle inequalities J_i ≤ J_j + J_k of a real body"),
                    ));
                }
                e
            }
            _ => {
                return Err(check.err(
                    key("euler"),
                    "give exactly one of `euler = [E1, E2, E3]` and `inertia = [J1, J2, J3]`",
                ));
            }
        };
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
        let body = SpatialBody {
            name: b.name.clone(),
            offset: sys.dim(),
            mass,
            euler,
            orthonormality,
        };
        sys.add_coordinates(&body.masses(), body.coordinate_names());
        mech.spatial.push(body);
    }

    let body_index: HashMap<&str, usize> = spec
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| (b.name.as_str(), i))
        .collect();
    let known_bodies = || {
        let mut v: Vec<&str> = spec.bodies.iter().map(|b| b.name.as_str()).collect();
        v.push(GROUND);
        v.join(", ")
    };

    // Joints: references, kinds, augmented coordinates.
    struct JointPlan {
        parent: Option<usize>,
        child: usize,
        theta: Option<usize>,
        angle: Option<f64>,
    }
    let mut plans = Vec::new();
    for j in &spec.joints {
        let key = |k: &str| format!("joints[{}].{k}", j.name);
        if j.kind != "revolute" {
            return Err(check.err(
                key("type"),
                format!("unknown joint type `{}` (known: revolute)", j.kind),
            ));
        }
        let lookup = |field: &str, name: &str| -> Result<Option<usize>, ScenarioError> {
            if name == GROUND {
                return Ok(None);
            }
            body_index.get(name).copied().map(Some).ok_or_else(|| {
                check.err(
                    key(field),
                    format!("no body named `{name}` (known: {})", known_bodies()),
                )
            })
        };
        let parent = lookup("parent", &j.parent)?;
        let child = lookup("child", &j.child)?.ok_or_else(|| {
            check.err(
                key("child"),
                "the child must be a body; put the ground as `parent`",
            )
        })?;
        if parent == Some(child) {
            return Err(check.err(key("child"), "a joint needs two different bodies"));
        }
        check.finite_all(&key("parent_point"), &j.parent_point)?;
        check.finite_all(&key("child_point"), &j.child_point)?;
        let angle = angle_of(&check, &key("angle"), j.angle, j.angle_deg)?;
        for (k, r) in [
            ("parent_reference", j.parent_reference),
            ("child_reference", j.child_reference),
        ] {
            if let Some(r) = r {
                check.finite_all(&key(k), &r)?;
                if r[0] == 0.0 && r[1] == 0.0 {
                    return Err(check.err(key(k), "the reference vector must not be zero"));
                }
            }
        }
        if let Some(r) = j.rate {
            check.finite(&key("rate"), r)?;
        }
        let theta = if j.augmented {
            let index = sys.add_coordinates(&[0.0], vec![format!("{}.theta", j.name)]);
            mech.angles.push(JointAngle {
                joint: j.name.clone(),
                coordinate: index,
            });
            Some(index)
        } else {
            for (k, present) in [
                ("friction", j.friction.is_some()),
                ("torque", j.torque.is_some()),
                ("angle", angle.is_some()),
                ("rate", j.rate.is_some()),
            ] {
                if present {
                    return Err(check.err(
                        key(k),
                        "needs the joint's augmented angle: remove `augmented = false`",
                    ));
                }
            }
            None
        };
        plans.push(JointPlan {
            parent,
            child,
            theta,
            angle,
        });
    }

    // Initial poses: explicit, or placed through a joint with an initial angle.
    let mut poses: Vec<Option<PlanarPose>> = Vec::with_capacity(spec.bodies.len());
    for b in &spec.bodies {
        let key = |k: &str| format!("bodies[{}].{k}", b.name);
        let angle = angle_of(&check, &key("angle"), b.angle, b.angle_deg)?;
        if let Some(p) = b.position {
            check.finite_all(&key("position"), &p)?;
            let v = b.velocity.unwrap_or([0.0; 2]);
            check.finite_all(&key("velocity"), &v)?;
            poses.push(Some(PlanarPose {
                position: Vector2::new(p[0], p[1]),
                angle: angle.unwrap_or(0.0),
                velocity: Vector2::new(v[0], v[1]),
                omega: check.finite(&key("omega"), b.omega.unwrap_or(0.0))?,
            }));
        } else {
            for (k, present) in [
                ("angle", angle.is_some()),
                ("velocity", b.velocity.is_some()),
                ("omega", b.omega.is_some()),
            ] {
                if present {
                    return Err(check.err(
                        key(k),
                        "only used with `position`; a body placed by a joint takes the joint's `angle` and `rate`",
                    ));
                }
            }
            poses.push(None);
        }
    }
    let ground_pose = PlanarPose {
        position: Vector2::zeros(),
        angle: 0.0,
        velocity: Vector2::zeros(),
        omega: 0.0,
    };
    loop {
        let mut progress = false;
        for (j, plan) in spec.joints.iter().zip(&plans) {
            let Some(theta) = plan.angle else { continue };
            if poses[plan.child].is_some() {
                continue;
            }
            let parent = match plan.parent {
                None => ground_pose,
                Some(p) => match poses[p] {
                    Some(pose) => pose,
                    None => continue,
                },
            };
            let rate = j.rate.unwrap_or(0.0);
            let u_parent = rotate(parent.angle, j.parent_reference.unwrap_or([1.0, 0.0]));
            let u_child = j.child_reference.unwrap_or([1.0, 0.0]);
            let angle = direction_angle(u_parent) + theta - u_child[1].atan2(u_child[0]);
            let (point, point_velocity) = match plan.parent {
                None => (
                    Vector2::new(j.parent_point[0], j.parent_point[1]),
                    Vector2::zeros(),
                ),
                Some(_) => {
                    let r = rotate(parent.angle, j.parent_point);
                    (
                        parent.position + r,
                        parent.velocity + omega_cross(parent.omega, r),
                    )
                }
            };
            let omega = parent.omega + rate;
            let r = rotate(angle, j.child_point);
            poses[plan.child] = Some(PlanarPose {
                position: point - r,
                angle,
                velocity: point_velocity - omega_cross(omega, r),
                omega,
            });
            progress = true;
        }
        if !progress {
            break;
        }
    }
    for (b, pose) in spec.bodies.iter().zip(&poses) {
        if pose.is_none() {
            return Err(check.err(
                format!("bodies[{}].position", b.name),
                "no initial pose: give `position` (and `angle`), or make the body the child of a joint with an initial `angle` whose parent is placed",
            ));
        }
    }

    let n = sys.dim();
    let mut q0 = vec![0.0; n];
    let mut v0 = vec![0.0; n];
    for (body, pose) in mech.bodies.iter().zip(&poses) {
        let (q, v) = body.state(pose.as_ref().expect("checked above"));
        q0[body.offset..body.offset + 6].copy_from_slice(&q);
        v0[body.offset..body.offset + 6].copy_from_slice(&v);
    }
    for (part, p) in mech.particles.iter().zip(&spec.particles) {
        let o = part.offset;
        q0[o..o + part.dim].copy_from_slice(&p.position);
        if let Some(v) = &p.velocity {
            v0[o..o + part.dim].copy_from_slice(v);
        }
    }
    for (body, b) in mech.spatial.iter().zip(&spec.spatial_bodies) {
        let v3 = |x: Option<[f64; 3]>| {
            let x = x.unwrap_or([0.0; 3]);
            Vector3::new(x[0], x[1], x[2])
        };
        let pose = SpatialPose {
            position: v3(Some(b.position)),
            rotation: Rotation3::new(v3(b.rotation)),
            velocity: v3(b.velocity),
            omega: v3(b.omega),
        };
        let (q, v) = body.state(&pose);
        q0[body.offset..body.offset + 12].copy_from_slice(&q);
        v0[body.offset..body.offset + 12].copy_from_slice(&v);
    }

    // Constraints: rigidity, joints, augmented angles.
    for body in &mech.bodies {
        sys.constraints.push(Box::new(body.internal_constraints()));
    }
    for (j, plan) in spec.joints.iter().zip(&plans) {
        let key = |k: &str| format!("joints[{}].{k}", j.name);
        let child = &mech.bodies[plan.child];
        let parent_point: Vec<Quadratic> = match plan.parent {
            None => j
                .parent_point
                .iter()
                .map(|&x| Quadratic::constant(x))
                .collect(),
            Some(p) => mech.bodies[p].point(j.parent_point).to_vec(),
        };
        sys.constraints.push(Box::new(revolute(
            &j.name,
            &parent_point,
            &child.point(j.child_point),
        )));
        let Some(theta) = plan.theta else { continue };
        let u_parent: Vec<Quadratic> = match plan.parent {
            None => j
                .parent_reference
                .unwrap_or([1.0, 0.0])
                .iter()
                .map(|&x| Quadratic::constant(x))
                .collect(),
            Some(p) => mech.bodies[p]
                .vector(j.parent_reference.unwrap_or([1.0, 0.0]))
                .to_vec(),
        };
        let u_child = child.vector(j.child_reference.unwrap_or([1.0, 0.0]));
        let constraint = AugmentedAngle::between(&j.name, theta, &u_parent, &u_child);
        let alpha = constraint.geometric_angle(&q0);
        let value = match plan.angle {
            Some(given) => {
                let gap = (given - alpha).sin().abs() + (1.0 - (given - alpha).cos()).max(0.0);
                if gap > 1e-9 {
                    return Err(check.err(
                        key("angle"),
                        format!(
                            "{given} rad does not match the bodies' initial poses, which give {alpha} rad (mod 2π)"
                        ),
                    ));
                }
                given
            }
            None => alpha,
        };
        q0[theta] = value;
        // Θ̇ = ω_child − ω_parent.
        let omega =
            |b: Option<usize>| b.map_or(0.0, |i| poses[i].as_ref().map_or(0.0, |p| p.omega));
        let rate = omega(Some(plan.child)) - omega(plan.parent);
        if let Some(r) = j.rate
            && (r - rate).abs() > 1e-9 * (1.0 + rate.abs())
        {
            return Err(check.err(
                key("rate"),
                format!("{r} rad/s does not match the bodies' initial velocities, which give {rate} rad/s"),
            ));
        }
        v0[theta] = rate;
        sys.constraints.push(Box::new(constraint));

        joint_loads(
            &check,
            &key,
            &j.name,
            theta,
            j.friction.as_ref(),
            j.torque,
            "torque",
            &mut sys,
        )?;
    }

    // Spatial bodies and joints.
    for body in &mech.spatial {
        sys.constraints.push(Box::new(body.internal_constraints()));
    }
    let spatial_index: HashMap<&str, usize> = spec
        .spatial_bodies
        .iter()
        .enumerate()
        .map(|(i, b)| (b.name.as_str(), i))
        .collect();
    for j in &spec.spatial_joints {
        let key = |k: &str| format!("spatial_joints[{}].{k}", j.name);
        let lookup = |field: &str, name: &str| -> Result<Option<usize>, ScenarioError> {
            if name == GROUND {
                return Ok(None);
            }
            spatial_index.get(name).copied().map(Some).ok_or_else(|| {
                let known: Vec<&str> = spec
                    .spatial_bodies
                    .iter()
                    .map(|b| b.name.as_str())
                    .collect();
                check.err(
                    key(field),
                    format!(
                        "no spatial body named `{name}` (known: {}, {GROUND})",
                        known.join(", ")
                    ),
                )
            })
        };
        let parent = lookup("parent", &j.parent)?;
        let child = lookup("child", &j.child)?.ok_or_else(|| {
            check.err(
                key("child"),
                "the child must be a body; put the ground as `parent`",
            )
        })?;
        if parent == Some(child) {
            return Err(check.err(key("child"), "a joint needs two different bodies"));
        }
        check.finite_all(&key("parent_point"), &j.parent_point)?;
        check.finite_all(&key("child_point"), &j.child_point)?;
        let cb = &mech.spatial[child];
        let (pa, pb): (Vec<Quadratic>, Vec<Quadratic>) = (
            match parent {
                None => j
                    .parent_point
                    .iter()
                    .map(|&x| Quadratic::constant(x))
                    .collect(),
                Some(p) => mech.spatial[p].point(j.parent_point).to_vec(),
            },
            cb.point(j.child_point).to_vec(),
        );
        match j.kind.as_str() {
            "spherical" => {
                for (k, present) in [
                    ("friction", j.friction.is_some()),
                    ("torque", j.torque.is_some()),
                    ("angle", j.angle.is_some()),
                    ("parent_reference", j.parent_reference.is_some()),
                    ("child_reference", j.child_reference.is_some()),
                ] {
                    if present {
                        return Err(check.err(key(k), "a spherical joint has no joint angle"));
                    }
                }
                for (k, present) in [
                    ("parent_axis", j.parent_axis.is_some()),
                    ("child_axis", j.child_axis.is_some()),
                ] {
                    if present {
                        return Err(check.err(key(k), "a spherical joint has no axis"));
                    }
                }
                sys.constraints.push(Box::new(spherical(&j.name, &pa, &pb)));
            }
            "revolute" => {
                let axis = |k: &str, a: Option<[f64; 3]>| -> Result<Vector3<f64>, ScenarioError> {
                    let a = a.ok_or_else(|| {
                        check.err(
                            key(k),
                            "missing: a revolute joint needs its axis on both sides",
                        )
                    })?;
                    check.finite_all(&key(k), &a)?;
                    let v = Vector3::new(a[0], a[1], a[2]);
                    if v.norm() == 0.0 {
                        return Err(check.err(key(k), "the axis must not be zero"));
                    }
                    Ok(v.normalize())
                };
                let (na, nb) = (
                    axis("parent_axis", j.parent_axis)?,
                    axis("child_axis", j.child_axis)?,
                );
                // Two body-fixed vectors of the child perpendicular to its axis.
                let helper = if nb.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                let m1 = nb.cross(&helper).normalize();
                let m2 = nb.cross(&m1);
                let axis_a: Vec<Quadratic> = match parent {
                    None => na.iter().map(|&x| Quadratic::constant(x)).collect(),
                    Some(p) => mech.spatial[p].vector([na.x, na.y, na.z]).to_vec(),
                };
                let (n1, n2) = (cb.vector([m1.x, m1.y, m1.z]), cb.vector([m2.x, m2.y, m2.z]));
                if j.augmented {
                    // Θ about the axis from u_A to u_B: a = u_A·u_B, b = u_A·(u_B × n_B), both
                    // bilinear because u_B × n_B is body-fixed on the child.
                    let reference = |k: &str,
                                     r: Option<[f64; 3]>,
                                     n: Vector3<f64>|
                     -> Result<Vector3<f64>, ScenarioError> {
                        let r = match r {
                            Some(r) => {
                                check.finite_all(&key(k), &r)?;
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
                            return Err(
                                check.err(key(k), "the reference must not be parallel to the axis")
                            );
                        }
                        Ok(perp.normalize())
                    };
                    let (ua_local, ub_local) = (
                        reference("parent_reference", j.parent_reference, na)?,
                        reference("child_reference", j.child_reference, nb)?,
                    );
                    let ua: Vec<Quadratic> = match parent {
                        None => ua_local.iter().map(|&x| Quadratic::constant(x)).collect(),
                        Some(p) => mech.spatial[p]
                            .vector([ua_local.x, ua_local.y, ua_local.z])
                            .to_vec(),
                    };
                    let ub = cb.vector([ub_local.x, ub_local.y, ub_local.z]);
                    let w = ub_local.cross(&nb);
                    let wb = cb.vector([w.x, w.y, w.z]);
                    let theta = sys.add_coordinates(&[0.0], vec![format!("{}.theta", j.name)]);
                    debug_assert_eq!(theta, q0.len());
                    q0.push(0.0);
                    v0.push(0.0);
                    let constraint = AugmentedAngle {
                        name: format!("{} (angle)", j.name),
                        theta,
                        a: Quadratic::dot(&ua, &ub),
                        b: Quadratic::dot(&ua, &wb),
                    };
                    let alpha = constraint.geometric_angle(&q0);
                    let value = match j.angle {
                        Some(given) => {
                            check.finite(&key("angle"), given)?;
                            if (given - alpha).sin().abs() + (1.0 - (given - alpha).cos()) > 1e-9 {
                                return Err(check.err(key("angle"), format!("{given} rad does not match the poses, which give {alpha} rad (mod 2π)")));
                            }
                            given
                        }
                        None => alpha,
                    };
                    q0[theta] = value;
                    // Θ̇ from the velocity form of the angle constraint: G_q v + G_Θ Θ̇ = 0.
                    let mut g = crate::math::linalg::DenseMatrix::zeros(1, q0.len());
                    constraint.jacobian(&q0, &mut g);
                    let gv: f64 = (0..q0.len())
                        .filter(|&k| k != theta)
                        .map(|k| g.get(0, k) * v0[k])
                        .sum();
                    v0[theta] = -gv / g.get(0, theta);
                    mech.angles.push(JointAngle {
                        joint: j.name.clone(),
                        coordinate: theta,
                    });
                    joint_loads(
                        &check,
                        &key,
                        &j.name,
                        theta,
                        j.friction.as_ref(),
                        j.torque,
                        "torque",
                        &mut sys,
                    )?;
                    sys.constraints.push(Box::new(constraint));
                } else {
                    for (k, present) in [
                        ("friction", j.friction.is_some()),
                        ("torque", j.torque.is_some()),
                        ("angle", j.angle.is_some()),
                    ] {
                        if present {
                            return Err(check.err(
                                key(k),
                                "needs the joint's augmented angle: remove `augmented = false`",
                            ));
                        }
                    }
                }
                sys.constraints.push(Box::new(revolute_axis(
                    &j.name,
                    &pa,
                    &pb,
                    &axis_a,
                    [&n1, &n2],
                )));
            }
            "prismatic" => {
                let a = j.parent_axis.ok_or_else(|| {
                    check.err(
                        key("parent_axis"),
                        "missing: a prismatic joint needs its sliding axis",
                    )
                })?;
                check.finite_all(&key("parent_axis"), &a)?;
                let na = Vector3::new(a[0], a[1], a[2]);
                if na.norm() == 0.0 {
                    return Err(check.err(key("parent_axis"), "the axis must not be zero"));
                }
                for (k, present) in [
                    ("child_axis", j.child_axis.is_some()),
                    ("angle", j.angle.is_some()),
                    ("parent_reference", j.parent_reference.is_some()),
                    ("child_reference", j.child_reference.is_some()),
                ] {
                    if present {
                        return Err(check.err(key(k), "not used by a prismatic joint"));
                    }
                }
                let na = na.normalize();
                let helper = if na.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                let m1 = na.cross(&helper).normalize();
                let m2 = na.cross(&m1);
                let parent_vector = |v: Vector3<f64>| -> Vec<Quadratic> {
                    match parent {
                        None => v.iter().map(|&x| Quadratic::constant(x)).collect(),
                        Some(p) => mech.spatial[p].vector([v.x, v.y, v.z]).to_vec(),
                    }
                };
                let axis_a = parent_vector(na);
                let (n1, n2) = (parent_vector(m1), parent_vector(m2));
                // Lock the relative orientation at its initial value.
                let orientation: Vec<(Vec<Quadratic>, Vec<Quadratic>, f64)> =
                    [(0, 1), (0, 2), (1, 2)]
                        .iter()
                        .map(|&(i, k)| {
                            let (ui, uk) = (Vector3::ith(i, 1.0), Vector3::<f64>::ith(k, 1.0));
                            let da = parent_vector(ui);
                            let db = cb.vector([uk.x, uk.y, uk.z]).to_vec();
                            let c = Quadratic::dot(&da, &db).value(&q0);
                            (da, db, c)
                        })
                        .collect();
                let slide = if j.augmented {
                    // The slide s = (x_B − x_A)·n_A as a coordinate, for friction and forces.
                    let offset: Vec<Quadratic> = pb
                        .iter()
                        .zip(&pa)
                        .map(|(x, y)| x.clone().plus(&y.clone().scaled(-1.0)))
                        .collect();
                    let along = Quadratic::dot(&offset, &axis_a);
                    let s = sys.add_coordinates(&[0.0], vec![format!("{}.s", j.name)]);
                    debug_assert_eq!(s, q0.len());
                    q0.push(0.0);
                    v0.push(0.0);
                    q0[s] = along.value(&q0);
                    let mut g = vec![0.0; q0.len()];
                    along.add_gradient(&q0, 1.0, &mut g);
                    v0[s] = g.iter().zip(&v0).map(|(a, b)| a * b).sum();
                    mech.angles.push(JointAngle {
                        joint: j.name.clone(),
                        coordinate: s,
                    });
                    joint_loads(
                        &check,
                        &key,
                        &j.name,
                        s,
                        j.friction.as_ref(),
                        j.torque,
                        "force",
                        &mut sys,
                    )?;
                    Some(s)
                } else {
                    None
                };
                sys.constraints.push(Box::new(prismatic(
                    &j.name,
                    &pa,
                    &pb,
                    &axis_a,
                    [&n1, &n2],
                    &orientation,
                    slide,
                )));
            }
            other => {
                return Err(check.err(
                    key("type"),
                    format!("unknown spatial joint type `{other}` (known: spherical, revolute, prismatic)"),
                ));
            }
        }
    }

    // Potentials.
    if let Some(g) = &spec.gravity {
        if g.len() != 2 && g.len() != 3 {
            return Err(check.err(
                "gravity",
                format!("expected [gx, gy] or [gx, gy, gz], got {} numbers", g.len()),
            ));
        }
        check.finite_all("gravity", g)?;
        let g3 = [g[0], g[1], g.get(2).copied().unwrap_or(0.0)];
        let body_points: Vec<(f64, Vec<Quadratic>)> = mech
            .bodies
            .iter()
            .map(|b| (b.mass, b.point([0.0, 0.0]).to_vec()))
            .chain(mech.particles.iter().map(|p| (p.mass, p.point())))
            .chain(
                mech.spatial
                    .iter()
                    .map(|b| (b.mass, b.point([0.0; 3]).to_vec())),
            )
            .collect();
        let g: &[f64] = &g3;
        sys.potentials.push(Box::new(gravity(
            g,
            body_points.iter().map(|(m, x)| (*m, x.as_slice())),
        )));
    }
    let end = |group: &str,
               name: &str,
               which: &str,
               e: &EndSpec|
     -> Result<Vec<Quadratic>, ScenarioError> {
        let key = format!("{group}[{name}].{which}");
        match (&e.body, &e.particle, &e.ground) {
            (Some(b), None, None) => {
                let i = body_index.get(b.as_str()).ok_or_else(|| {
                    check.err(
                        &key,
                        format!("no body named `{b}` (known: {})", known_bodies()),
                    )
                })?;
                let x = e.point.unwrap_or([0.0, 0.0]);
                check.finite_all(&format!("{key}.point"), &x)?;
                Ok(mech.bodies[*i].point(x).to_vec())
            }
            (None, Some(p), None) => {
                if e.point.is_some() {
                    return Err(check.err(format!("{key}.point"), "a particle end has no `point`"));
                }
                let part = mech
                    .particles
                    .iter()
                    .find(|x| &x.name == p)
                    .ok_or_else(|| check.err(&key, format!("no particle named `{p}`")))?;
                Ok(part.point())
            }
            (None, None, Some(x)) => {
                if e.point.is_some() {
                    return Err(check.err(
                        format!("{key}.point"),
                        "a ground end has no `point`; give the position as `ground = [..]`",
                    ));
                }
                check.finite_all(&format!("{key}.ground"), x)?;
                Ok(x.iter().map(|&c| Quadratic::constant(c)).collect())
            }
            _ => Err(check.err(
                &key,
                "give exactly one of `body` (with `point`), `particle`, or `ground = [..]`",
            )),
        }
    };
    let ends = |group: &str,
                name: &str,
                a: &EndSpec,
                b: &EndSpec|
     -> Result<(Vec<Quadratic>, Vec<Quadratic>), ScenarioError> {
        let (xa, xb) = (end(group, name, "a", a)?, end(group, name, "b", b)?);
        if xa.len() != xb.len() {
            return Err(check.err(
                format!("{group}[{name}].b"),
                format!("end b has {} coordinates, end a has {}", xb.len(), xa.len()),
            ));
        }
        Ok((xa, xb))
    };
    for s in &spec.springs {
        let key = |k: &str| format!("springs[{}].{k}", s.name);
        let k = check.non_negative(&key("stiffness"), s.stiffness)?;
        let rest = check.non_negative(&key("rest_length"), s.rest_length)?;
        let (a, b) = ends("springs", &s.name, &s.a, &s.b)?;
        if rest == 0.0 {
            let x: Vec<Quadratic> = a
                .iter()
                .zip(&b)
                .map(|(p, r)| p.clone().plus(&r.clone().scaled(-1.0)))
                .collect();
            sys.potentials.push(Box::new(QuadraticPotential {
                name: s.name.clone(),
                energy: Quadratic::dot(&x, &x).scaled(0.5 * k),
            }));
        } else {
            sys.potentials
                .push(Box::new(PointSpring::new(&s.name, &a, &b, k, rest)));
        }
    }
    for d in &spec.dampers {
        let key = |k: &str| format!("dampers[{}].{k}", d.name);
        let c = check.non_negative(&key("coefficient"), d.coefficient)?;
        let (a, b) = ends("dampers", &d.name, &d.a, &d.b)?;
        let components = a
            .iter()
            .zip(&b)
            .map(|(p, r)| {
                let mut terms = p.linear.clone();
                terms.extend(r.linear.iter().map(|&(k, w)| (k, -w)));
                terms
            })
            .collect();
        sys.dissipators.push(Box::new(ViscousDamper {
            name: d.name.clone(),
            components,
            d: c,
        }));
    }

    // Servo constraints and actuators.
    for a in &spec.actuators {
        let key = format!("actuators[{}].joint", a.name);
        let (coordinate, what) = match (&a.joint, &a.coordinate) {
            (Some(joint), None) => {
                let angle = mech.angle(joint).ok_or_else(|| {
                    let known: Vec<&str> = mech.angles.iter().map(|x| x.joint.as_str()).collect();
                    check.err(
                        &key,
                        format!(
                            "no joint with an augmented angle named `{joint}` (known: {})",
                            known.join(", ")
                        ),
                    )
                })?;
                (angle.coordinate, format!("joint `{joint}`"))
            }
            (None, Some(name)) => {
                let index = sys
                    .coordinate_names
                    .iter()
                    .position(|c| c == name)
                    .ok_or_else(|| {
                        check.err(
                            format!("actuators[{}].coordinate", a.name),
                            format!(
                                "no coordinate named `{name}` (e.g. {})",
                                sys.coordinate_names
                                    .iter()
                                    .take(4)
                                    .cloned()
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        )
                    })?;
                (index, format!("coordinate `{name}`"))
            }
            _ => {
                return Err(check.err(&key, "give exactly one of `joint` and `coordinate`"));
            }
        };
        if sys.actuators.iter().any(|x| x.coordinate == coordinate) {
            return Err(check.err(&key, format!("{what} has two actuators")));
        }
        let limit_key = format!("actuators[{}].limit", a.name);
        let limit = match a.limit {
            None => None,
            Some(LimitSpec::Symmetric(l)) => {
                if l.is_nan() || l <= 0.0 {
                    return Err(check.err(
                        &limit_key,
                        format!("a symmetric limit must be a positive number, got {l}"),
                    ));
                }
                Some([-l, l])
            }
            Some(LimitSpec::Range([lo, hi])) => {
                if lo.is_nan() || hi.is_nan() {
                    return Err(check.err(
                        &limit_key,
                        "the bounds must be numbers (±inf is allowed), got NaN",
                    ));
                }
                if lo > hi {
                    return Err(check.err(
                        &limit_key,
                        format!("the lower bound {lo} is above the upper bound {hi}"),
                    ));
                }
                Some([lo, hi])
            }
        };
        sys.actuators.push(Actuator {
            name: a.name.clone(),
            coordinate,
            limit,
        });
    }
    for sv in &spec.servos {
        let key = |k: &str| format!("servos[{}].{k}", sv.name);
        let point: Vec<Quadratic> = match (&sv.body, &sv.particle) {
            (Some(b), None) => {
                let x = sv.point.clone();
                if let Some(x) = &x {
                    check.finite_all(&key("point"), x)?;
                }
                let dim_error = |d: usize, n: usize| {
                    check.err(
                        key("point"),
                        format!("a point on `{b}` has {d} body-fixed coordinates, got {n}"),
                    )
                };
                if let Some(i) = body_index.get(b.as_str()) {
                    let x = x.unwrap_or(vec![0.0, 0.0]);
                    let x: [f64; 2] = x.as_slice().try_into().map_err(|_| dim_error(2, x.len()))?;
                    mech.bodies[*i].point(x).to_vec()
                } else if let Some(body) = mech.spatial.iter().find(|s| &s.name == b) {
                    let x = x.unwrap_or(vec![0.0; 3]);
                    let x: [f64; 3] = x.as_slice().try_into().map_err(|_| dim_error(3, x.len()))?;
                    body.point(x).to_vec()
                } else {
                    let spatial: Vec<&str> = mech.spatial.iter().map(|s| s.name.as_str()).collect();
                    return Err(check.err(
                        key("body"),
                        format!(
                            "no body named `{b}` (known: {}{}{})",
                            known_bodies(),
                            if spatial.is_empty() { "" } else { ", " },
                            spatial.join(", ")
                        ),
                    ));
                }
            }
            (None, Some(p)) => {
                if sv.point.is_some() {
                    return Err(check.err(key("point"), "a particle servo has no `point`"));
                }
                mech.particles
                    .iter()
                    .find(|x| &x.name == p)
                    .ok_or_else(|| check.err(key("particle"), format!("no particle named `{p}`")))?
                    .point()
            }
            _ => {
                return Err(check.err(
                    key("body"),
                    "give exactly one of `body` (with `point`) and `particle`",
                ));
            }
        };
        let here: Vec<f64> = point.iter().map(|x| x.value(&q0)).collect();
        let path = build_path(&check, &sv.name, &sv.path, &here)?;
        if path.dim() != point.len() {
            return Err(check.err(
                key("path"),
                format!(
                    "the path has {} coordinates, the servo point has {}",
                    path.dim(),
                    point.len()
                ),
            ));
        }
        let weight = check.positive(&key("weight"), sv.weight.unwrap_or(1.0))?;
        sys.servos.push(Box::new(PointServo {
            name: sv.name.clone(),
            point,
            path,
            weight,
        }));
    }
    if sys.servo_count() != sys.actuators.len() {
        return Err(check.err(
            "actuators",
            format!(
                "{} actuators for {} servo equations: each servo equation needs one actuator (a planar point servo has 2 equations)",
                sys.actuators.len(),
                sys.servo_count()
            ),
        ));
    }

    // The initial state must satisfy the constraints and their velocity form.
    let scale_q = q0.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let scale_v = v0.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let n = sys.dim();
    let mut g = crate::math::linalg::DenseMatrix::zeros(sys.constraint_count(), n);
    sys.add_jacobian(&q0, 0, 0, &mut g);
    let phi = sys.constraint_values(&q0);
    let gv = g.mul_vec(&v0);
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
    if let Some((name, rel, what)) = worst {
        return Err(check.err(
            "bodies",
            format!(
                "the initial {what}s violate the constraint `{name}` (relative violation {rel:.3e}); check the bodies' `position`/`angle`/`velocity` against the joints"
            ),
        ));
    }

    // Drawings: the equivalent uniform bar along the long axis (E_long = M l²/12), with
    // spokes from the centre of mass to joint points off that axis.
    for (i, body) in mech.bodies.iter().enumerate() {
        let [e1, e2] = body.euler;
        let (axis, e_long) = if e2 >= e1 { (1, e2) } else { (0, e1) };
        let half = 0.5 * (12.0 * e_long / body.mass).sqrt();
        let end = |sgn: f64| {
            let mut x = [0.0; 2];
            x[axis] = sgn * half;
            x
        };
        let mut outline = vec![vec![end(-1.0), end(1.0)]];
        let points = spec.joints.iter().zip(&plans).flat_map(|(j, plan)| {
            let mut v = Vec::new();
            if plan.parent == Some(i) {
                v.push(j.parent_point);
            }
            if plan.child == i {
                v.push(j.child_point);
            }
            v
        });
        for p in points {
            // Tables round E, so "on the axis" allows a small tolerance.
            let tol = 1e-3 * half + 1e-9;
            if p[1 - axis].abs() > tol || p[axis].abs() > half + tol {
                outline.push(vec![[0.0, 0.0], p]);
            }
        }
        mech.outlines.push(outline);
    }

    // Servo problems: a consistent start on the path.
    if !sys.servos.is_empty() {
        let holds = match &spec.start.hold {
            Some(names) => {
                let mut holds = Vec::new();
                for name in names {
                    if let Some(a) = mech.angle(name) {
                        holds.push(Hold {
                            name: name.clone(),
                            function: Quadratic::coordinate(a.coordinate, 1.0),
                        });
                    } else if let Some(&i) = body_index.get(name.as_str()) {
                        // Hold the orientation: w⊥·d1 = 0 with w the initial direction of d1.
                        let b = &mech.bodies[i];
                        let (c, s) = (q0[b.offset + 2], q0[b.offset + 3]);
                        let d1 = b.vector([1.0, 0.0]);
                        holds.push(Hold {
                            name: name.clone(),
                            function: d1[0].clone().scaled(-s).plus(&d1[1].clone().scaled(c)),
                        });
                    } else {
                        return Err(check.err(
                            "start.hold",
                            format!(
                                "`{name}` is neither a joint with an augmented angle nor a body"
                            ),
                        ));
                    }
                }
                holds
            }
            None => mech
                .angles
                .iter()
                .filter(|a| !sys.actuators.iter().any(|x| x.coordinate == a.coordinate))
                .map(|a| Hold {
                    name: a.joint.clone(),
                    function: Quadratic::coordinate(a.coordinate, 1.0),
                })
                .collect(),
        };
        let before: Vec<f64> = mech.angles.iter().map(|a| q0[a.coordinate]).collect();
        consistent_start(&sys, &mut q0, &mut v0, grid.start, &holds)
            .map_err(|e| check.err("servos", e))?;
        mech.start_moves = mech
            .angles
            .iter()
            .zip(before)
            .map(|(a, b)| (a.joint.clone(), b, q0[a.coordinate]))
            .collect();
    }

    mech.system = sys;
    mech.q0 = q0;
    mech.v0 = v0;
    Ok((mech, grid, newton))
}

/// Friction laws and a prescribed torque (or, on a slide, a force) on a joint's coordinate.
#[allow(clippy::too_many_arguments)]
fn joint_loads(
    check: &Check,
    key: &dyn Fn(&str) -> String,
    joint: &str,
    coordinate: usize,
    friction: Option<&FrictionSpec>,
    torque: Option<f64>,
    what: &str,
    sys: &mut System,
) -> Result<(), ScenarioError> {
    if let Some(f) = friction {
        let laws = friction_laws(check, &key("friction"), f)?;
        if !laws.is_empty() {
            sys.dissipators.push(Box::new(JointFriction {
                name: format!("{joint} friction"),
                terms: vec![(coordinate, 1.0)],
                laws,
            }));
        }
    }
    if let Some(value) = torque {
        sys.inputs.push(Box::new(PrescribedForce {
            name: format!("{joint} {what}"),
            coordinate,
            law: TimeFunction::Constant(check.finite(&key("torque"), value)?),
        }));
    }
    Ok(())
}

/// The friction laws of a joint's `friction` table; viscous friction with d = 0 gives none.
fn friction_laws(
    check: &Check,
    key: &str,
    f: &FrictionSpec,
) -> Result<Vec<FrictionLaw>, ScenarioError> {
    const KNOWN: &str = "viscous, coulomb, stribeck, or a sum like coulomb+viscous";
    let mut used = Vec::new();
    let mut get = |name: &str, value: Option<f64>, law: &str| -> Result<f64, ScenarioError> {
        used.push(name.to_string());
        value.ok_or_else(|| {
            check.err(
                format!("{key}.{name}"),
                format!("missing: the `{law}` law needs `{name}`"),
            )
        })
    };
    let mut laws = Vec::new();
    let names: Vec<&str> = f.law.split('+').map(str::trim).collect();
    for law in &names {
        match *law {
            "viscous" => {
                let d = check.non_negative(&format!("{key}.d"), get("d", f.d, law)?)?;
                if d > 0.0 {
                    laws.push(FrictionLaw::Viscous { d });
                }
            }
            "coulomb" => {
                let coulomb = check
                    .non_negative(&format!("{key}.coulomb"), get("coulomb", f.coulomb, law)?)?;
                let smoothing = check.positive(
                    &format!("{key}.smoothing"),
                    get("smoothing", f.smoothing, law)?,
                )?;
                laws.push(FrictionLaw::Coulomb { coulomb, smoothing });
            }
            "stribeck" => {
                let coulomb = check
                    .non_negative(&format!("{key}.coulomb"), get("coulomb", f.coulomb, law)?)?;
                let static_peak = check.non_negative(
                    &format!("{key}.static_peak"),
                    get("static_peak", f.static_peak, law)?,
                )?;
                if static_peak < coulomb {
                    return Err(check.err(
                        format!("{key}.static_peak"),
                        format!("the static peak {static_peak} must not be below the Coulomb level {coulomb}"),
                    ));
                }
                let stribeck_rate = check.positive(
                    &format!("{key}.stribeck_rate"),
                    get("stribeck_rate", f.stribeck_rate, law)?,
                )?;
                let smoothing = check.positive(
                    &format!("{key}.smoothing"),
                    get("smoothing", f.smoothing, law)?,
                )?;
                let d = check.non_negative(
                    &format!("{key}.d"),
                    get("d", Some(f.d.unwrap_or(0.0)), law)?,
                )?;
                laws.push(FrictionLaw::Stribeck {
                    coulomb,
                    static_peak,
                    stribeck_rate,
                    d,
                    smoothing,
                });
            }
            other => {
                return Err(check.err(
                    format!("{key}.law"),
                    format!("unknown friction law `{other}` (known: {KNOWN})"),
                ));
            }
        }
    }
    if names.iter().filter(|n| **n == "viscous").count() > 1
        || (names.contains(&"viscous") && names.contains(&"stribeck"))
    {
        return Err(check.err(format!("{key}.law"), "`d` can belong to one law only: use viscous once, and not next to stribeck (which has its own `d`)"));
    }
    for (name, given) in [
        ("d", f.d.is_some()),
        ("coulomb", f.coulomb.is_some()),
        ("static_peak", f.static_peak.is_some()),
        ("stribeck_rate", f.stribeck_rate.is_some()),
        ("smoothing", f.smoothing.is_some()),
    ] {
        if given && !used.iter().any(|u| u == name) {
            return Err(check.err(
                format!("{key}.{name}"),
                format!("not used by the law `{}`", f.law),
            ));
        }
    }
    Ok(laws)
}

/// The path of a servo: `from`/`to`/`t1`/`t2`, or `waypoints`; `from` defaults to the servo
/// point's initial position.
fn build_path(
    check: &Check,
    servo: &str,
    p: &PathSpec,
    here: &[f64],
) -> Result<ServoPath, ScenarioError> {
    let key = |k: &str| format!("servos[{servo}].path.{k}");
    let result = match (&p.waypoints, &p.to) {
        (Some(w), None) => {
            for (k, present) in [
                ("from", p.from.is_some()),
                ("t1", p.t1.is_some()),
                ("t2", p.t2.is_some()),
            ] {
                if present {
                    return Err(check.err(key(k), "not used with `waypoints`"));
                }
            }
            ServoPath::new(
                w.iter()
                    .map(|w| Waypoint {
                        t: w.t,
                        point: w.point.clone(),
                    })
                    .collect(),
            )
            .map_err(|e| check.err(key("waypoints"), e))?
        }
        (None, Some(to)) => {
            let t1 =
                p.t1.ok_or_else(|| check.err(key("t1"), "missing: the path's start time"))?;
            let t2 =
                p.t2.ok_or_else(|| check.err(key("t2"), "missing: the path's end time"))?;
            check.finite(&key("t1"), t1)?;
            check.finite(&key("t2"), t2)?;
            if t2 <= t1 {
                return Err(check.err(key("t2"), format!("must be after t1 = {t1}, got {t2}")));
            }
            let from = p.from.clone().unwrap_or_else(|| here.to_vec());
            check.finite_all(&key("from"), &from)?;
            check.finite_all(&key("to"), to)?;
            if from.len() != to.len() {
                return Err(check.err(
                    key("to"),
                    format!("{} coordinates, `from` has {}", to.len(), from.len()),
                ));
            }
            ServoPath::rest_to_rest(from, to.clone(), t1, t2)
                .map_err(|e| check.err(key("to"), e))?
        }
        _ => {
            return Err(check.err(
                format!("servos[{servo}].path"),
                "give `to` with `t1`, `t2` (and optionally `from`), or `waypoints = [{ t, point }, …]`",
            ));
        }
    };
    Ok(result)
}
