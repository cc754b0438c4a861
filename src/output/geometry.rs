//! `geometry.toml`: what a picture of a run needs beyond its `states.csv`, written beside it
//! so that a run directory alone can be animated (`servodyn animate`). Shapes and points are
//! in each body's director frame: a body point X is at x + X1 d1 + X2 d2 (+ X3 d3), with the
//! centre x and the directors d_i of every state in `states.csv`.

use serde::{Deserialize, Serialize};

use crate::model::mechanism::{BodyRef, Mechanism};

/// A body's outline: polylines in its director frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyShape {
    /// The body's name (its `states.csv` columns are `NAME.x`, `NAME.d1x`, …).
    pub name: String,
    /// Polylines of body points X (2 or 3 components).
    pub outline: Vec<Vec<Vec<f64>>>,
}

/// A joint drawn as a pin: where it sits on its parent (or the ground) and its child.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointMark {
    /// The joint's name.
    pub name: String,
    /// The parent body; none for the ground.
    pub parent: Option<String>,
    /// The point on the parent (a world point on the ground).
    pub parent_point: Vec<f64>,
    /// The child body.
    pub child: String,
    /// The point on the child.
    pub child_point: Vec<f64>,
}

/// A servo whose output is a body point following a path (`SERVO.target_x`, … in
/// `states.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoMark {
    /// The servo's name.
    pub name: String,
    /// The body carrying the point.
    pub body: String,
    /// The point in the body's frame.
    pub point: Vec<f64>,
}

/// An actuator, for its torque bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorMark {
    /// The actuator's name (its `torques.csv` column).
    pub name: String,
    /// `N m` or `N`.
    pub unit: String,
    /// Its limits [lo, hi], if any.
    pub limit: Option<[f64; 2]>,
}

/// The pictured geometry of a mechanism.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// The setting's label, in a comparison's setting directory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// 2 (planar) or 3 (spatial).
    pub dimension: usize,
    /// The bodies.
    pub bodies: Vec<BodyShape>,
    /// The particles' names (their `states.csv` columns are `NAME.x`, …).
    pub particles: Vec<String>,
    /// The joints between bodies.
    pub joints: Vec<JointMark>,
    /// The servos on body points.
    pub servos: Vec<ServoMark>,
    /// The actuators.
    pub actuators: Vec<ActuatorMark>,
}

/// The header line of `geometry.toml`.
const HEADER: &str = "# servodyn geometry: shapes and points in each body's director frame (a point X is at\n# x + X1 d1 + X2 d2 (+ X3 d3), x and d_i in states.csv); read by `servodyn animate`.\n";

impl Geometry {
    /// The geometry of `mech`: planar bodies by their outlines, spatial bodies as the
    /// equivalent uniform bar along the axis of their largest Euler value (E = M l²/12).
    pub fn of(mech: &Mechanism) -> Geometry {
        let name = |b: BodyRef| match b {
            BodyRef::Planar(i) => mech.bodies[i].name.clone(),
            BodyRef::Spatial(i) => mech.spatial[i].name.clone(),
        };
        let mut bodies: Vec<BodyShape> = mech
            .bodies
            .iter()
            .zip(&mech.outlines)
            .map(|(b, outline)| BodyShape {
                name: b.name.clone(),
                outline: outline
                    .iter()
                    .map(|line| line.iter().map(|p| p.to_vec()).collect())
                    .collect(),
            })
            .collect();
        bodies.extend(mech.spatial.iter().map(|b| {
            let axis = (0..3)
                .max_by(|&a, &c| b.euler[a].total_cmp(&b.euler[c]))
                .unwrap_or(2);
            let half = 0.5 * (12.0 * b.euler[axis] / b.mass).sqrt();
            let end = |sign: f64| {
                let mut x = vec![0.0; 3];
                x[axis] = sign * half;
                x
            };
            BodyShape {
                name: b.name.clone(),
                outline: vec![vec![end(-1.0), end(1.0)]],
            }
        }));
        let servos = mech
            .servo_records
            .iter()
            .zip(&mech.system.servos)
            .filter(|(_, s)| s.point(&mech.q0, 0.0).is_some())
            .filter_map(|(r, _)| {
                let (body, point) = r.body.as_ref()?;
                Some(ServoMark {
                    name: r.name.clone(),
                    body: name(*body),
                    point: point.clone(),
                })
            })
            .collect();
        Geometry {
            label: None,
            dimension: if mech.spatial.is_empty() && mech.particles.iter().all(|p| p.dim < 3) {
                2
            } else {
                3
            },
            bodies,
            particles: mech.particles.iter().map(|p| p.name.clone()).collect(),
            joints: mech
                .joints
                .iter()
                .map(|j| JointMark {
                    name: j.name.clone(),
                    parent: j.parent.map(name),
                    parent_point: j.parent_point.clone(),
                    child: name(j.child),
                    child_point: j.child_point.clone(),
                })
                .collect(),
            servos,
            actuators: mech
                .system
                .actuators
                .iter()
                .map(|a| ActuatorMark {
                    name: a.name.clone(),
                    unit: mech.load_unit(a.coordinate).to_string(),
                    limit: a.limit,
                })
                .collect(),
        }
    }

    /// The text of `geometry.toml`.
    pub fn to_toml(&self) -> String {
        format!("{HEADER}{}", toml::to_string(self).unwrap_or_default())
    }

    /// Reads `geometry.toml`; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Geometry, String> {
        toml::from_str(text)
            .map_err(|e| format!("{file}: not a servodyn geometry: {}", e.message()))
    }
}
