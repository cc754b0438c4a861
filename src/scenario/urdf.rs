//! A scenario's mechanism from a URDF robot description (`[model] urdf = "robot.urdf"`, or
//! `servodyn run robot.urdf`), parsed by `urdf-rs` and mapped onto the scenario's own tables
//! (`spatial_bodies`, `spatial_joints`), over which the scenario's keys are merged like
//! `extends`. The mapping, at the URDF's zero configuration (every joint at 0):
//! - links joined by fixed joints form one rigid body (combined mass, centre of mass and
//!   inertia tensor); the body is named after its link nearest the root, its director frame is
//!   the principal frame of the combined inertia, and every joint point and axis is expressed
//!   in it;
//! - the root link's body is the ground (the robot's base is fixed);
//! - revolute and continuous joints become spatial revolute joints whose augmented angle is the
//!   URDF joint position (same zero: the reference vectors coincide at zero; same sign: about the
//!   axis), prismatic joints spatial prismatic joints with the URDF's position as the slide;
//! - `<dynamics damping friction>` becomes viscous and regularised Coulomb friction;
//!   `<limit effort>` the limit of an actuator the scenario puts on that joint (unless it gives
//!   its own); `<mimic>` a coupling Θ = m Θ_followed + offset (`[[couplings]]`);
//! - massless leaf bodies (tool frames) are dropped; floating, planar and spherical joints,
//!   massless bodies that carry others and robots that are not one tree are errors naming the
//!   element.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector3};
use toml::{Table, Value};

use super::error::ScenarioError;

/// The regularisation width [rad/s or m/s] of the Coulomb friction a URDF's `friction` gives.
pub const COULOMB_SMOOTHING: f64 = 0.01;

/// A rigid body of links joined by fixed joints, in the world at the zero configuration.
struct Group {
    name: String,
    mass: f64,
    centre: Vector3<f64>,
    /// Inertia tensor about the centre, world axes.
    inertia: Matrix3<f64>,
    /// Whether a movable joint hangs from it.
    carries: bool,
}

/// The robot at its zero configuration: every link's world rotation and origin.
struct Placed {
    rotation: Vec<Matrix3<f64>>,
    origin: Vec<Vector3<f64>>,
}

fn pose(p: &urdf_rs::Pose) -> (Matrix3<f64>, Vector3<f64>) {
    let [r, pi, y] = p.rpy.0;
    (
        *Rotation3::from_euler_angles(r, pi, y).matrix(),
        Vector3::from(p.xyz.0),
    )
}

fn vec3(v: Vector3<f64>) -> Value {
    Value::Array(v.iter().map(|x| Value::Float(*x)).collect())
}

/// Reads and maps the URDF at `path` (messages name `file`): the tables of its bodies and
/// joints, and the effort limits by joint name.
pub fn model_table(
    path: &Path,
    file: &str,
) -> Result<(Table, HashMap<String, f64>), ScenarioError> {
    let err = |key: &str, message: String| ScenarioError::Invalid {
        file: file.to_string(),
        key: key.to_string(),
        message,
    };
    let text = super::read_input(path).map_err(|message| ScenarioError::Io {
        file: file.to_string(),
        message,
    })?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| ScenarioError::Parse {
        file: file.to_string(),
        message: format!("not a URDF robot description: {e}"),
    })?;
    let links: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    let (parent_joint, root) = tree(&robot, &links, &err)?;
    let roots = [root];
    let placed = place(&robot, &links, &parent_joint, roots[0], &err)?;
    let (group_of, groups) = groups(&robot, &links, &parent_joint, &placed);
    let mut table = Table::new();
    let mut bodies = Vec::new();
    let mut frames: Vec<Option<Matrix3<f64>>> = vec![None; groups.len()];
    for (g, group) in groups.iter().enumerate() {
        if g == group_of[roots[0]] {
            continue;
        }
        if group.mass <= 0.0 {
            if group.carries {
                return Err(err(&format!("link[{}]", group.name), "has no mass but carries other links through a movable joint: give it an <inertial>".into()));
            }
            continue;
        }
        let (body, frame) = body_table(group);
        bodies.push(Value::Table(body));
        frames[g] = Some(frame);
    }
    let mut joints = Vec::new();
    let mut efforts = HashMap::new();
    for joint in &robot.joints {
        if joint.joint_type == urdf_rs::JointType::Fixed {
            continue;
        }
        let (p, c) = (
            links[joint.parent.link.as_str()],
            links[joint.child.link.as_str()],
        );
        let (gp, gc) = (group_of[p], group_of[c]);
        if frames[gc].is_none() {
            continue;
        }
        if joint.limit.effort > 0.0 {
            efforts.insert(joint.name.clone(), joint.limit.effort);
        }
        let parent = (gp != group_of[roots[0]]).then(|| {
            (
                groups[gp].name.clone(),
                frames[gp].expect("a kept body"),
                groups[gp].centre,
            )
        });
        let child = (
            groups[gc].name.clone(),
            frames[gc].expect("a kept body"),
            groups[gc].centre,
        );
        joints.push(Value::Table(joint_table(joint, &placed, p, parent, child)));
    }
    let couplings = couplings(&robot);
    if !couplings.is_empty() {
        table.insert("couplings".into(), Value::Array(couplings));
    }
    table.insert("spatial_bodies".into(), Value::Array(bodies));
    table.insert("spatial_joints".into(), Value::Array(joints));
    Ok((table, efforts))
}

type Err<'a> = &'a dyn Fn(&str, String) -> ScenarioError;

/// Each link's parent joint, and the root: one tree, every joint of a supported type between
/// links of the file.
fn tree(
    robot: &urdf_rs::Robot,
    links: &HashMap<&str, usize>,
    err: Err,
) -> Result<(Vec<Option<usize>>, usize), ScenarioError> {
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        let key = format!("joint[{}]", joint.name);
        use urdf_rs::JointType::*;
        match joint.joint_type {
            Floating | Planar | Spherical => {
                return Err(err(&key, format!("{:?} joints are not supported (only revolute, continuous, prismatic and fixed)", joint.joint_type).to_lowercase()));
            }
            _ => {}
        }
        let child = *links.get(joint.child.link.as_str()).ok_or_else(|| {
            err(
                &key,
                format!("its child link `{}` is not in the file", joint.child.link),
            )
        })?;
        if !links.contains_key(joint.parent.link.as_str()) {
            return Err(err(
                &key,
                format!("its parent link `{}` is not in the file", joint.parent.link),
            ));
        }
        if parent_joint[child].replace(j).is_some() {
            return Err(err(
                &key,
                format!(
                    "link `{}` has two parent joints: a closed loop, which URDF cannot describe and servodyn does not import",
                    joint.child.link
                ),
            ));
        }
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots
            .iter()
            .map(|&l| robot.links[l].name.as_str())
            .collect();
        return Err(err(
            "robot",
            format!(
                "expected one tree with one root link, found roots {}",
                names.join(", ")
            ),
        ));
    }
    Ok((parent_joint, roots[0]))
}

/// The `[[couplings]]` of the `<mimic>` joints.
fn couplings(robot: &urdf_rs::Robot) -> Vec<Value> {
    robot
        .joints
        .iter()
        .filter_map(|j| j.mimic.as_ref().map(|m| (j, m)))
        .map(|(j, m)| {
            let mut t = Table::new();
            t.insert("name".into(), Value::String(format!("{}.mimic", j.name)));
            t.insert("joint".into(), Value::String(j.name.clone()));
            t.insert("follows".into(), Value::String(m.joint.clone()));
            t.insert(
                "multiplier".into(),
                Value::Float(m.multiplier.unwrap_or(1.0)),
            );
            t.insert("offset".into(), Value::Float(m.offset.unwrap_or(0.0)));
            Value::Table(t)
        })
        .collect()
}

/// World rotations and origins of every link at the zero configuration, from the root.
fn place(
    robot: &urdf_rs::Robot,
    links: &HashMap<&str, usize>,
    parent_joint: &[Option<usize>],
    root: usize,
    err: Err,
) -> Result<Placed, ScenarioError> {
    let n = robot.links.len();
    let mut placed = Placed {
        rotation: vec![Matrix3::identity(); n],
        origin: vec![Vector3::zeros(); n],
    };
    let mut done = vec![false; n];
    done[root] = true;
    // Links in an order where every parent comes first (at most n sweeps).
    for _ in 0..n {
        for l in 0..n {
            if done[l] {
                continue;
            }
            let joint = &robot.joints[parent_joint[l].expect("only the root has no parent")];
            let p = links[joint.parent.link.as_str()];
            if done[p] {
                let (r, x) = pose(&joint.origin);
                placed.origin[l] = placed.origin[p] + placed.rotation[p] * x;
                placed.rotation[l] = placed.rotation[p] * r;
                done[l] = true;
            }
        }
    }
    match done.iter().position(|d| !d) {
        Some(l) => Err(err(
            &format!("link[{}]", robot.links[l].name),
            "is not connected to the root".into(),
        )),
        None => Ok(placed),
    }
}

/// The rigid groups (links joined by fixed joints) with their combined inertia, and each
/// link's group.
fn groups(
    robot: &urdf_rs::Robot,
    links: &HashMap<&str, usize>,
    parent_joint: &[Option<usize>],
    placed: &Placed,
) -> (Vec<usize>, Vec<Group>) {
    let n = robot.links.len();
    // A link's group is that of its parent when its joint is fixed.
    let mut top: Vec<usize> = (0..n).collect();
    for _ in 0..n {
        for l in 0..n {
            if let Some(j) = parent_joint[l] {
                let joint = &robot.joints[j];
                if joint.joint_type == urdf_rs::JointType::Fixed {
                    top[l] = top[links[joint.parent.link.as_str()]];
                }
            }
        }
    }
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut groups: Vec<Group> = Vec::new();
    let mut group_of = vec![0; n];
    for l in 0..n {
        let g = *index.entry(top[l]).or_insert_with(|| {
            groups.push(Group {
                name: robot.links[top[l]].name.clone(),
                mass: 0.0,
                centre: Vector3::zeros(),
                inertia: Matrix3::zeros(),
                carries: false,
            });
            groups.len() - 1
        });
        group_of[l] = g;
    }
    // First moments, then inertia about each group's centre (parallel axes).
    let inertial = |l: usize| {
        let i = &robot.links[l].inertial;
        let (r, x) = pose(&i.origin);
        let t = &i.inertia;
        let local = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let rot = placed.rotation[l] * r;
        (
            i.mass.value,
            placed.origin[l] + placed.rotation[l] * x,
            rot * local * rot.transpose(),
        )
    };
    for l in 0..n {
        let (m, c, _) = inertial(l);
        let g = &mut groups[group_of[l]];
        g.mass += m;
        g.centre += m * c;
    }
    for g in &mut groups {
        if g.mass > 0.0 {
            g.centre /= g.mass;
        }
    }
    for l in 0..n {
        let (m, c, i) = inertial(l);
        let g = &mut groups[group_of[l]];
        let r = c - g.centre;
        g.inertia += i + m * (Matrix3::identity() * r.dot(&r) - r * r.transpose());
    }
    for joint in &robot.joints {
        if joint.joint_type != urdf_rs::JointType::Fixed {
            groups[group_of[links[joint.parent.link.as_str()]]].carries = true;
        }
    }
    (group_of, groups)
}

/// A body's `[[spatial_bodies]]` table and its director frame (the principal axes, columns,
/// right-handed).
fn body_table(g: &Group) -> (Table, Matrix3<f64>) {
    let eig = SymmetricEigen::new(g.inertia);
    let mut frame = eig.eigenvectors;
    if frame.determinant() < 0.0 {
        frame.set_column(2, &(-frame.column(2)));
    }
    let rotation = Rotation3::from_matrix_unchecked(frame).scaled_axis();
    let mut t = Table::new();
    t.insert("name".into(), Value::String(g.name.clone()));
    t.insert("mass".into(), Value::Float(g.mass));
    t.insert("inertia".into(), vec3(eig.eigenvalues));
    t.insert("position".into(), vec3(g.centre));
    t.insert("rotation".into(), vec3(rotation));
    (t, frame)
}

/// A movable joint's `[[spatial_joints]]` table: its origin, axis and a reference vector
/// perpendicular to the axis, in the parent's and the child's director frames (the world for
/// the ground), so that the angle is zero at the URDF's zero.
fn joint_table(
    joint: &urdf_rs::Joint,
    placed: &Placed,
    parent_link: usize,
    parent: Option<(String, Matrix3<f64>, Vector3<f64>)>,
    (child, child_frame, child_centre): (String, Matrix3<f64>, Vector3<f64>),
) -> Table {
    let (r, x) = pose(&joint.origin);
    let origin = placed.origin[parent_link] + placed.rotation[parent_link] * x;
    let axis = (placed.rotation[parent_link] * r * Vector3::from(joint.axis.xyz.0)).normalize();
    let reference = crate::scenario::elements::joints::spatial_revolute::perpendicular(axis);
    let (parent_name, parent_frame, parent_centre) = parent.unwrap_or((
        super::GROUND.to_string(),
        Matrix3::identity(),
        Vector3::zeros(),
    ));
    let mut t = Table::new();
    let revolute = joint.joint_type != urdf_rs::JointType::Prismatic;
    t.insert("name".into(), Value::String(joint.name.clone()));
    t.insert(
        "type".into(),
        Value::String(if revolute { "revolute" } else { "prismatic" }.into()),
    );
    t.insert("parent".into(), Value::String(parent_name));
    t.insert("child".into(), Value::String(child));
    t.insert(
        "parent_point".into(),
        vec3(parent_frame.transpose() * (origin - parent_centre)),
    );
    t.insert(
        "child_point".into(),
        vec3(child_frame.transpose() * (origin - child_centre)),
    );
    t.insert("parent_axis".into(), vec3(parent_frame.transpose() * axis));
    if revolute {
        t.insert("child_axis".into(), vec3(child_frame.transpose() * axis));
        t.insert(
            "parent_reference".into(),
            vec3(parent_frame.transpose() * reference),
        );
        t.insert(
            "child_reference".into(),
            vec3(child_frame.transpose() * reference),
        );
    }
    let limited = joint.joint_type != urdf_rs::JointType::Continuous;
    if limited && joint.limit.lower < joint.limit.upper {
        t.insert(
            "range".into(),
            Value::Array(vec![
                Value::Float(joint.limit.lower),
                Value::Float(joint.limit.upper),
            ]),
        );
    }
    if let Some(d) = &joint.dynamics {
        let mut f = Table::new();
        match (d.damping > 0.0, d.friction > 0.0) {
            (true, true) => {
                f.insert("law".into(), Value::String("coulomb+viscous".into()));
                f.insert("d".into(), Value::Float(d.damping));
                f.insert("coulomb".into(), Value::Float(d.friction));
                f.insert("smoothing".into(), Value::Float(COULOMB_SMOOTHING));
            }
            (true, false) => {
                f.insert("d".into(), Value::Float(d.damping));
            }
            (false, true) => {
                f.insert("law".into(), Value::String("coulomb".into()));
                f.insert("coulomb".into(), Value::Float(d.friction));
                f.insert("smoothing".into(), Value::Float(COULOMB_SMOOTHING));
            }
            (false, false) => {}
        }
        if !f.is_empty() {
            t.insert("friction".into(), Value::Table(f));
        }
    }
    t
}
