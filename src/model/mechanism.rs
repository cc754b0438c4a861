//! A built mechanism: the assembled [`System`] plus what is needed to report on it (which
//! coordinates belong to which body, particle and joint, how the joints and servos attach)
//! and its initial state.

use crate::model::System;
use crate::model::bodies::particle::Particle;
use crate::model::bodies::planar::PlanarBody;
use crate::model::bodies::spatial::SpatialBody;

/// The oblique view of spatial mechanisms in pictures: seen from azimuth 45°, elevation 30°
/// (screen x to the right, screen y up, z vertical).
pub fn view(p: &nalgebra::Vector3<f64>) -> (f64, f64) {
    let (az, el) = (45f64.to_radians(), 30f64.to_radians());
    let right = -az.sin() * p.x + az.cos() * p.y;
    let depth = az.cos() * p.x + az.sin() * p.y;
    (right, -el.sin() * depth + el.cos() * p.z)
}

/// What a joint's relative coordinate measures, and so its units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordinateKind {
    /// An augmented angle Θ \[rad\] (eq. 33): torques in N m, viscous friction in N m s/rad.
    Angle,
    /// A slide s \[m\] along a prismatic joint's axis: forces in N, viscous friction in N s/m.
    Slide,
}

impl CoordinateKind {
    /// The coordinate's unit: `rad` or `m`.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Angle => "rad",
            Self::Slide => "m",
        }
    }

    /// The unit in tables: degrees for angles, metres for slides.
    pub fn table_unit(self) -> &'static str {
        match self {
            Self::Angle => "deg",
            Self::Slide => "m",
        }
    }

    /// A value in its table unit (degrees or metres).
    pub fn in_table_unit(self, x: f64) -> f64 {
        match self {
            Self::Angle => x.to_degrees(),
            Self::Slide => x,
        }
    }

    /// The load acting on it: `torque` or `force`.
    pub fn load(self) -> &'static str {
        match self {
            Self::Angle => "torque",
            Self::Slide => "force",
        }
    }

    /// The unit of the load: `N m` or `N`.
    pub fn load_unit(self) -> &'static str {
        match self {
            Self::Angle => "N m",
            Self::Slide => "N",
        }
    }

    /// The unit of its rate: `rad/s` or `m/s`.
    pub fn rate_unit(self) -> &'static str {
        match self {
            Self::Angle => "rad/s",
            Self::Slide => "m/s",
        }
    }

    /// The unit of a viscous friction coefficient on it.
    pub fn damping_unit(self) -> &'static str {
        match self {
            Self::Angle => "N m s/rad",
            Self::Slide => "N s/m",
        }
    }
}

/// A joint's relative coordinate (augmented angle or slide) and the joint it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct JointCoordinate {
    /// The joint's name.
    pub joint: String,
    /// Index of the coordinate in q.
    pub coordinate: usize,
    /// Angle or slide.
    pub kind: CoordinateKind,
    /// The friction laws acting on it (none without friction).
    pub friction: Vec<crate::model::forces::friction::FrictionLaw>,
    /// Position limits [lo, hi], reported when a run leaves them (not enforced).
    pub range: Option<[f64; 2]>,
}

/// A body of the mechanism by kind and index, or the ground (`None` where a body may be the
/// ground).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyRef {
    /// `bodies[i]`, a planar director body.
    Planar(usize),
    /// `spatial[i]`, a spatial director body.
    Spatial(usize),
}

/// How a joint attaches: its bodies (`None` for the ground) and body-fixed points.
#[derive(Debug, Clone)]
pub struct JointRecord {
    /// The joint's name.
    pub name: String,
    /// The parent body, `None` for the ground.
    pub parent: Option<BodyRef>,
    /// The child body.
    pub child: BodyRef,
    /// The joint's point on the parent (body-fixed, or in the world on the ground).
    pub parent_point: Vec<f64>,
    /// The joint's point on the child (body-fixed).
    pub child_point: Vec<f64>,
}

/// Where a servo's output sits: a body point, or else a particle or a joint coordinate.
#[derive(Debug, Clone)]
pub struct ServoRecord {
    /// The servo's name.
    pub name: String,
    /// The body carrying the servo point, with the point (body-fixed), if on a body.
    pub body: Option<(BodyRef, Vec<f64>)>,
}

/// A joint coordinate before and after the consistent-start solve of a servo problem.
#[derive(Debug, Clone)]
pub struct StartMove {
    /// The coordinate.
    pub coordinate: JointCoordinate,
    /// Its value as given.
    pub before: f64,
    /// Its value on the path.
    pub after: f64,
}

/// The model of a run.
#[derive(Default)]
pub struct Mechanism {
    /// The assembled elements the BEM step sees.
    pub system: System,
    /// Planar director bodies.
    pub bodies: Vec<PlanarBody>,
    /// Point masses.
    pub particles: Vec<Particle>,
    /// Spatial director bodies.
    pub spatial: Vec<SpatialBody>,
    /// The joints' relative coordinates (augmented angles and slides), in q order.
    pub coordinates: Vec<JointCoordinate>,
    /// Every joint, planar and spatial, in the order of the scenario.
    pub joints: Vec<JointRecord>,
    /// Every servo constraint's attachment, in the order of `system.servos`.
    pub servo_records: Vec<ServoRecord>,
    /// Initial coordinates (after the consistent start of servo problems).
    pub q0: Vec<f64>,
    /// Initial velocities.
    pub v0: Vec<f64>,
    /// Joint coordinates before and after the consistent-start solve of a servo problem.
    pub start_moves: Vec<StartMove>,
    /// Each body's drawing: polylines of body-fixed points [X1, X2], in body order.
    pub outlines: Vec<Vec<Vec<[f64; 2]>>>,
}

impl Mechanism {
    /// Column names of `states.csv` after `t`: every joint coordinate, every body's centre of
    /// mass, every particle coordinate.
    pub fn state_columns(&self) -> Vec<String> {
        let mut cols: Vec<String> = self.coordinates.iter().map(|a| a.joint.clone()).collect();
        for b in &self.bodies {
            for c in ["x", "y", "d1x", "d1y", "d2x", "d2y"] {
                cols.push(format!("{}.{c}", b.name));
            }
        }
        for p in &self.particles {
            cols.extend(p.coordinate_names());
        }
        for b in &self.spatial {
            for c in ["x", "y", "z"] {
                cols.push(format!("{}.{c}", b.name));
            }
            for d in ["d1", "d2", "d3"] {
                for c in ["x", "y", "z"] {
                    cols.push(format!("{}.{d}{c}", b.name));
                }
            }
        }
        cols
    }

    /// The values of [`Mechanism::state_columns`] at q.
    pub fn state_values(&self, q: &[f64]) -> Vec<f64> {
        let mut row: Vec<f64> = self.coordinates.iter().map(|a| q[a.coordinate]).collect();
        for b in &self.bodies {
            row.extend_from_slice(&q[b.offset..b.offset + 6]);
        }
        for p in &self.particles {
            row.extend_from_slice(&q[p.offset..p.offset + p.dim]);
        }
        for b in &self.spatial {
            row.extend(b.centre(q).iter());
            for i in 0..3 {
                row.extend(b.director_value(q, i).iter());
            }
        }
        row
    }

    /// Total angular momentum of the spatial bodies about the origin.
    pub fn spatial_angular_momentum(&self, q: &[f64], v: &[f64]) -> nalgebra::Vector3<f64> {
        self.spatial
            .iter()
            .map(|b| b.angular_momentum(q, v))
            .fold(nalgebra::Vector3::zeros(), |a, b| a + b)
    }

    /// World polylines of every body at q, tagged with the body's index, for pictures.
    pub fn frame(&self, q: &[f64]) -> Vec<(usize, Vec<(f64, f64)>)> {
        let mut out = Vec::new();
        for (i, (b, outline)) in self.bodies.iter().zip(&self.outlines).enumerate() {
            for line in outline {
                let points = line
                    .iter()
                    .map(|&x| {
                        let p = b.point_position(q, x);
                        (p.x, p.y)
                    })
                    .collect();
                out.push((i, points));
            }
        }
        // Spatial bodies: the equivalent uniform bar along the axis of the largest Euler
        // value (E_long = M l²/12), in the oblique view of [`view`].
        for (i, b) in self.spatial.iter().enumerate() {
            let axis = (0..3)
                .max_by(|&a, &c| b.euler[a].total_cmp(&b.euler[c]))
                .unwrap_or(2);
            let half = 0.5 * (12.0 * b.euler[axis] / b.mass).sqrt();
            let end = |sgn: f64| {
                let mut x = [0.0; 3];
                x[axis] = sgn * half;
                view(&b.point_position(q, x))
            };
            out.push((self.bodies.len() + i, vec![end(-1.0), end(1.0)]));
        }
        out
    }

    /// The planar body of this name.
    pub fn body(&self, name: &str) -> Option<&PlanarBody> {
        self.bodies.iter().find(|b| b.name == name)
    }

    /// The relative coordinate (angle or slide) of the joint of this name.
    pub fn coordinate(&self, joint: &str) -> Option<&JointCoordinate> {
        self.coordinates.iter().find(|a| a.joint == joint)
    }

    /// The unit of a load on coordinate `k`: N m on a joint angle, N on a slide or a
    /// particle's coordinate.
    pub fn load_unit(&self, k: usize) -> &'static str {
        self.coordinates
            .iter()
            .find(|c| c.coordinate == k)
            .map_or("N", |c| c.kind.load_unit())
    }

    /// Whether an actuator drives this coordinate.
    pub fn is_actuated(&self, coordinate: usize) -> bool {
        self.system
            .actuators
            .iter()
            .any(|a| a.coordinate == coordinate)
    }

    /// Total linear momentum Σ M φ̇ + Σ m ẋ (planar parts).
    pub fn linear_momentum(&self, v: &[f64]) -> [f64; 2] {
        let mut p = [0.0; 2];
        for b in &self.bodies {
            let pb = b.linear_momentum(v);
            p[0] += pb.x;
            p[1] += pb.y;
        }
        for part in &self.particles {
            for (i, pi) in p.iter_mut().enumerate().take(part.dim) {
                *pi += part.mass * v[part.offset + i];
            }
        }
        p
    }

    /// Total angular momentum about the origin (bodies and planar particles).
    pub fn angular_momentum(&self, q: &[f64], v: &[f64]) -> f64 {
        let mut l: f64 = self.bodies.iter().map(|b| b.angular_momentum(q, v)).sum();
        for p in self.particles.iter().filter(|p| p.dim >= 2) {
            let o = p.offset;
            l += p.mass * (q[o] * v[o + 1] - q[o + 1] * v[o]);
        }
        l
    }
}
