//! Joints, planar (`[[joints]]`) and spatial (`[[spatial_joints]]`): the keys every joint has
//! (name, type, the two bodies and their points), the registry of joint types, and the three
//! phases a joint takes part in: declaring its coordinate, placing its child, and assembling
//! its constraints and loads. A joint type is one file implementing [`JointKind`] and one line
//! in [`PLANAR`] or [`SPATIAL`].

mod planar_prismatic;
mod planar_revolute;
mod spatial_prismatic;
pub(crate) mod spatial_revolute;
mod spherical;

use crate::math::num;
use serde::Deserialize;
use serde::de::DeserializeOwned;

use crate::math::quadratic::Quadratic;
use crate::model::bodies::planar::PlanarPose;
use crate::model::mechanism::{BodyRef, CoordinateKind, JointRecord};
use crate::scenario::context::Context;
use crate::scenario::elements::friction::{FrictionSpec, JointLoads};
use crate::scenario::error::ScenarioError;
use crate::scenario::locate::suggest_field;

/// A joint type's own keys and how it builds.
pub(crate) trait JointKind {
    /// The relative coordinate of the joint type (angle or slide), if it has one.
    fn coordinate(&self) -> Option<CoordinateKind>;
    /// Checks the type's own keys (before any body is placed); the joint's coordinate is
    /// declared already (`None` with `augmented = false`).
    fn check(&self, joint: &Joint, cx: &Context) -> Result<(), ScenarioError>;
    /// The child's initial pose from the parent's, when the joint gives an initial value
    /// (planar joints).
    fn place(&self, _joint: &Joint, _parent: &PlanarPose) -> Option<PlanarPose> {
        None
    }
    /// Adds the joint's constraints, its coordinate's initial value and rate, and its loads.
    fn assemble(&self, joint: &Joint, cx: &mut Context) -> Result<(), ScenarioError>;
}

type Parse = fn(toml::Table) -> Result<Box<dyn JointKind>, toml::de::Error>;

fn parse<T: JointKind + DeserializeOwned + 'static>(
    table: toml::Table,
) -> Result<Box<dyn JointKind>, toml::de::Error> {
    Ok(Box::new(toml::Value::Table(table).try_into::<T>()?))
}

/// The planar joint types by their `type` (the first is the default).
const PLANAR: &[(&str, Parse)] = &[
    ("revolute", parse::<planar_revolute::Revolute>),
    ("prismatic", parse::<planar_prismatic::Prismatic>),
];

/// The spatial joint types by their `type`.
const SPATIAL: &[(&str, Parse)] = &[
    ("spherical", parse::<spherical::Spherical>),
    ("revolute", parse::<spatial_revolute::Revolute>),
    ("prismatic", parse::<spatial_prismatic::Prismatic>),
];

/// The keys every joint has; the rest of its table belongs to its type.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointEnds {
    name: String,
    #[serde(rename = "type")]
    kind: Option<String>,
    parent: String,
    parent_point: Option<Vec<f64>>,
    child: String,
    child_point: Option<Vec<f64>>,
}

const COMMON_KEYS: [&str; 6] = [
    "name",
    "type",
    "parent",
    "parent_point",
    "child",
    "child_point",
];

/// The keys of a joint's relative coordinate, the same for every joint type that has one
/// (`torque` on an angle, `force` on a slide).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CoordinateSpec {
    /// Add the coordinate (default true).
    augmented: Option<bool>,
    /// Friction on it.
    friction: Option<FrictionSpec>,
    /// A constant prescribed torque (on an angle) \[N m\].
    torque: Option<f64>,
    /// A constant prescribed force (on a slide) \[N\].
    force: Option<f64>,
    /// The coordinate's own inertia (a rotor or a carriage moving with it): kg m² on an
    /// angle, kg on a slide; kinetic energy ½ I θ̇².
    inertia: Option<f64>,
    /// The coordinate's position limits [lo, hi]: reported by the summary when a run leaves
    /// them, not enforced (a URDF's `<limit lower upper>`).
    range: Option<[f64; 2]>,
}

const COORDINATE_KEYS: [&str; 6] = [
    "augmented",
    "friction",
    "torque",
    "force",
    "inertia",
    "range",
];

/// Moves the `keys` of `table` into a table of their own.
fn take_keys(table: &mut toml::Table, keys: &[&str]) -> toml::Table {
    let mut taken = toml::Table::new();
    for k in keys {
        if let Some(v) = table.remove(*k) {
            taken.insert(k.to_string(), v);
        }
    }
    taken
}

/// A joint with its bodies resolved, its type, and its coordinate once declared.
pub(crate) struct Joint {
    pub name: String,
    /// `joints` or `spatial_joints`, for keys in messages.
    pub group: &'static str,
    pub parent: Option<BodyRef>,
    pub child: BodyRef,
    pub parent_point: Vec<f64>,
    pub child_point: Vec<f64>,
    /// Index of the joint's coordinate in q.
    pub coordinate: Option<usize>,
    loads: CoordinateSpec,
    kind: Box<dyn JointKind>,
}

impl Joint {
    /// Refuses keys that only make sense with the joint's coordinate when it has none.
    pub fn needs_coordinate(
        &self,
        cx: &Context,
        present: &[(&str, bool)],
    ) -> Result<(), ScenarioError> {
        match self.coordinate {
            Some(_) => Ok(()),
            None => cx.check.needs_coordinate(&|k| self.key(k), present),
        }
    }

    /// The key `group[name].k`.
    pub fn key(&self, k: &str) -> String {
        format!("{}[{}].{k}", self.group, self.name)
    }

    /// The parent's point as functions of q.
    pub fn parent_point(&self, cx: &Context) -> Result<Vec<Quadratic>, ScenarioError> {
        cx.point(&self.key("parent_point"), self.parent, &self.parent_point)
    }

    /// The child's point as functions of q.
    pub fn child_point(&self, cx: &Context) -> Result<Vec<Quadratic>, ScenarioError> {
        cx.point(
            &self.key("child_point"),
            Some(self.child),
            &self.child_point,
        )
    }

    /// A vector fixed on the parent (or the world) as functions of q.
    pub fn parent_vector(&self, cx: &Context, x: &[f64]) -> Vec<Quadratic> {
        cx.vector("", self.parent, x)
            .expect("a vector of the parent's dimension")
    }

    /// A vector fixed on the child as functions of q.
    pub fn child_vector(&self, cx: &Context, x: &[f64]) -> Vec<Quadratic> {
        cx.vector("", Some(self.child), x)
            .expect("a vector of the child's dimension")
    }
}

/// Parses one joint table: the common keys, then the type's own keys.
fn parse_joint(
    mut table: toml::Table,
    index: usize,
    spatial: bool,
    cx: &Context,
) -> Result<(JointEnds, Box<dyn JointKind>, CoordinateSpec), ScenarioError> {
    let group = if spatial { "spatial_joints" } else { "joints" };
    let name = match table.get("name").and_then(|n| n.as_str()) {
        Some(n) => n.to_string(),
        None => index.to_string(),
    };
    let fail = |e: toml::de::Error, known: &[&str]| {
        let message = e.to_string();
        let field = message
            .split('`')
            .nth(1)
            .filter(|_| message.contains("unknown field") || message.contains("\nin `"))
            .unwrap_or("name");
        let listed = message.replace(
            "expected one of ",
            &format!("expected one of `{}`, ", known.join("`, `")),
        );
        cx.err(
            format!("{group}[{name}].{field}"),
            suggest_field(&listed).trim_end().to_string(),
        )
    };
    let ends: JointEnds = toml::Value::Table(take_keys(&mut table, &COMMON_KEYS))
        .try_into()
        .map_err(|e| fail(e, &[]))?;
    let coordinate_keys = take_keys(&mut table, &COORDINATE_KEYS);
    let types = if spatial { SPATIAL } else { PLANAR };
    let kind = ends
        .kind
        .as_deref()
        .unwrap_or(if spatial { "" } else { types[0].0 });
    let known: Vec<&str> = types.iter().map(|t| t.0).collect();
    let Some((_, parse)) = types.iter().find(|t| t.0 == kind) else {
        let what = if spatial {
            "spatial joint type"
        } else {
            "joint type"
        };
        return Err(cx.err(
            format!("{group}[{name}].type"),
            format!("unknown {what} `{kind}` (known: {})", known.join(", ")),
        ));
    };
    let known: Vec<&str> = COMMON_KEYS
        .iter()
        .chain(&COORDINATE_KEYS)
        .copied()
        .collect();
    let kind = parse(table).map_err(|e| fail(e, &known))?;
    let loads: CoordinateSpec = toml::Value::Table(coordinate_keys.clone())
        .try_into()
        .map_err(|e| fail(e, &known))?;
    if kind.coordinate().is_none()
        && let Some(k) = coordinate_keys.keys().next()
    {
        return Err(cx.err(
            format!("{group}[{name}].{k}"),
            "this joint type has no coordinate (no angle, no slide) to carry it",
        ));
    }
    Ok((ends, kind, loads))
}

/// Phase 1: every joint's bodies resolved, its own keys checked, and its coordinate added
/// (planar joints first, then spatial ones, each in the order of the file).
pub(crate) fn declare(
    planar: &[toml::Table],
    spatial: &[toml::Table],
    cx: &mut Context,
) -> Result<Vec<Joint>, ScenarioError> {
    let mut joints = Vec::new();
    let tagged = planar
        .iter()
        .map(|t| (t, false))
        .chain(spatial.iter().map(|t| (t, true)));
    for (index, (table, is_spatial)) in tagged.enumerate() {
        let (ends, kind, loads) = parse_joint(table.clone(), index, is_spatial, cx)?;
        let group = if is_spatial {
            "spatial_joints"
        } else {
            "joints"
        };
        let key = |k: &str| format!("{group}[{}].{k}", ends.name);
        let parent = cx.body_in(&key("parent"), &ends.parent, is_spatial)?;
        let child = cx
            .body_in(&key("child"), &ends.child, is_spatial)?
            .ok_or_else(|| {
                cx.err(
                    key("child"),
                    "the child must be a body; put the ground as `parent`",
                )
            })?;
        if parent == Some(child) {
            return Err(cx.err(key("child"), "a joint needs two different bodies"));
        }
        let dim = if is_spatial { 3 } else { 2 };
        for (k, p) in [
            ("parent_point", &ends.parent_point),
            ("child_point", &ends.child_point),
        ] {
            if let Some(p) = p.as_ref().filter(|p| p.len() != dim) {
                return Err(cx.err(
                    key(k),
                    format!("expected {dim} coordinates, got {}", p.len()),
                ));
            }
        }
        let mut joint = Joint {
            parent_point: ends.parent_point.clone().unwrap_or(vec![0.0; dim]),
            child_point: ends.child_point.clone().unwrap_or(vec![0.0; dim]),
            name: ends.name,
            group,
            parent,
            child,
            coordinate: None,
            loads,
            kind,
        };
        joint.parent_point(cx)?;
        joint.child_point(cx)?;
        joint.declare_coordinate(cx)?;
        joint.kind.check(&joint, cx)?;
        cx.mech.joints.push(JointRecord {
            name: joint.name.clone(),
            parent,
            child,
            parent_point: joint.parent_point.clone(),
            child_point: joint.child_point.clone(),
        });
        joints.push(joint);
    }
    Ok(joints)
}

/// Phase 2: planar bodies without an explicit pose placed through the joints, from the
/// ground outwards, until no joint places another body.
pub(crate) fn place(joints: &[Joint], cx: &mut Context) {
    let ground = PlanarPose {
        position: nalgebra::Vector2::zeros(),
        angle: 0.0,
        velocity: nalgebra::Vector2::zeros(),
        omega: 0.0,
    };
    loop {
        let mut progress = false;
        for j in joints {
            let BodyRef::Planar(child) = j.child else {
                continue;
            };
            if cx.poses[child].is_some() {
                continue;
            }
            let parent = match j.parent {
                None => ground,
                Some(BodyRef::Planar(p)) => match cx.poses[p] {
                    Some(pose) => pose,
                    None => continue,
                },
                Some(BodyRef::Spatial(_)) => continue,
            };
            if let Some(pose) = j.kind.place(j, &parent) {
                cx.poses[child] = Some(pose);
                progress = true;
            }
        }
        if !progress {
            break;
        }
    }
}

/// Phase 3: every joint's constraints, coordinate values and loads.
pub(crate) fn assemble(joints: &[Joint], cx: &mut Context) -> Result<(), ScenarioError> {
    for j in joints {
        j.kind.assemble(j, cx)?;
        j.add_loads(cx)?;
    }
    Ok(())
}

impl Joint {
    /// Adds the joint's coordinate unless `augmented = false`, whose coordinate keys are then
    /// refused; the load key fits the coordinate (`torque` on an angle, `force` on a slide).
    fn declare_coordinate(&mut self, cx: &mut Context) -> Result<(), ScenarioError> {
        let Some(kind) = self.kind.coordinate() else {
            return Ok(());
        };
        let l = &self.loads;
        // On a slide `torque` is taken for the force too (written so before `force` existed).
        let wrong = match kind {
            CoordinateKind::Angle => l.force.is_some(),
            CoordinateKind::Slide => l.force.is_some() && l.torque.is_some(),
        };
        if wrong {
            return Err(cx.err(
                self.key("force"),
                format!(
                    "give the {} on the joint's coordinate once, as `{}`",
                    kind.load(),
                    kind.load()
                ),
            ));
        }
        if l.augmented.unwrap_or(true) {
            let c = cx.add_joint_coordinate(&self.name, kind);
            if let Some(i) = l.inertia {
                cx.sys.mass[c] += cx.check.non_negative(&self.key("inertia"), i)?;
            }
            if let Some([lo, hi]) = l.range {
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(cx.err(self.key("range"), "expected [lo, hi] with lo ≤ hi"));
                }
                cx.mech.coordinates.last_mut().expect("just added").range = Some([lo, hi]);
            }
            self.coordinate = Some(c);
            return Ok(());
        }
        let present = [
            ("friction", l.friction.is_some()),
            (kind.load(), l.torque.or(l.force).is_some()),
            ("inertia", l.inertia.is_some()),
            ("range", l.range.is_some()),
        ];
        cx.check.needs_coordinate(&|k| self.key(k), &present)
    }

    /// Friction and the prescribed load on the joint's coordinate.
    fn add_loads(&self, cx: &mut Context) -> Result<(), ScenarioError> {
        let (Some(c), Some(kind)) = (self.coordinate, self.kind.coordinate()) else {
            return Ok(());
        };
        let loads = JointLoads {
            friction: self.loads.friction.as_ref(),
            load: self
                .loads
                .torque
                .or(self.loads.force)
                .map(|v| (kind.load(), v)),
        };
        loads.add(cx, &|k| self.key(k), &self.name, c, kind)
    }
}

/// Whether a given angle is the geometric one up to whole turns.
pub(crate) fn same_angle(given: f64, alpha: f64) -> bool {
    (given - alpha).sin().abs() + (1.0 - (given - alpha).cos()).max(0.0) <= 1e-9
}

/// The error for a given angle that the poses do not give.
pub(crate) fn angle_mismatch(cx: &Context, key: String, given: f64, alpha: f64) -> ScenarioError {
    cx.err(
        key,
        format!(
            "{} rad does not match the bodies' initial poses, which give {} rad (mod 2π)",
            num(given),
            num(alpha)
        ),
    )
}
