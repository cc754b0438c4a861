//! The stable range of servo points on a link carried by a passive revolute joint: from the
//! joint up to the link's centre of percussion, r_P = (J_c + M r_c²)/(M r_c) from the joint,
//! with r_c the distance from the joint to the centre of mass (planar bodies).

use nalgebra::Vector2;

use crate::model::mechanism::{BodyRef, CoordinateKind, Mechanism};

/// A servo point on a link that a passive revolute joint carries.
#[derive(Debug, Clone, PartialEq)]
pub struct PassiveLink {
    /// The passive joint.
    pub joint: String,
    /// The link it carries.
    pub body: String,
    /// The servo whose point sits on the link.
    pub servo: String,
    /// Distance from the joint to the centre of percussion along the line through the centre
    /// of mass \[m\].
    pub centre_of_percussion: f64,
    /// The servo point's distance along that line \[m\].
    pub along: f64,
    /// Its distance off that line \[m\].
    pub off: f64,
}

impl PassiveLink {
    /// Whether the servo point lies inside the stable range (before the centre of percussion).
    pub fn inside(&self) -> bool {
        self.along < self.centre_of_percussion
    }
}

/// Every servo point on a planar link carried by a passive revolute joint (an augmented angle
/// without an actuator), with the link's centre of percussion.
pub fn passive_links(mech: &Mechanism) -> Vec<PassiveLink> {
    let mut out = Vec::new();
    for servo in &mech.servo_records {
        let Some((BodyRef::Planar(i), point)) = &servo.body else {
            continue;
        };
        let body = &mech.bodies[*i];
        for j in mech
            .joints
            .iter()
            .filter(|j| j.child == BodyRef::Planar(*i))
        {
            let passive = mech.coordinate(&j.name).is_some_and(|c| {
                c.kind == CoordinateKind::Angle && !mech.is_actuated(c.coordinate)
            });
            let xj = Vector2::new(j.child_point[0], j.child_point[1]);
            let rc = xj.norm();
            if !passive || rc == 0.0 {
                continue;
            }
            let inertia = body.euler[0] + body.euler[1];
            let towards = -xj / rc;
            let xp = Vector2::new(point[0], point[1]);
            let along = (xp - xj).dot(&towards);
            out.push(PassiveLink {
                joint: j.name.clone(),
                body: body.name.clone(),
                servo: servo.name.clone(),
                centre_of_percussion: (inertia + body.mass * rc * rc) / (body.mass * rc),
                along,
                off: ((xp - xj) - towards * along).norm(),
            });
        }
    }
    out
}
