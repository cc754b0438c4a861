//! Springs, dampers and start holds on spatial bodies (one resolver of body + point for every
//! element): a spatial body hung from the ground by a spring with a damper keeps its energy
//! balance at round-off and dissipates; holding a spatial body's orientation in the consistent
//! start keeps its directors.

mod common;

use common::*;

#[test]
fn a_spatial_body_on_a_spring_and_a_damper_keeps_its_energy_balance() {
    let s = from_text(
        r#"
gravity = [0.0, 0.0, -9.81]
[time]
dt = 0.01
end = 3.0
[[spatial_bodies]]
name = "box"
mass = 2.0
euler = [0.02, 0.03, 0.04]
position = [0.1, 0.0, -1.0]
rotation = [0.2, 0.1, 0.0]
omega = [0.0, 0.5, 1.0]
[[springs]]
name = "cord"
stiffness = 40.0
rest_length = 0.5
a = { ground = [0.0, 0.0, 0.0] }
b = { body = "box", point = [0.0, 0.0, 0.1] }
[[dampers]]
name = "drag"
coefficient = 0.8
a = { ground = [0.0, 0.0, 0.0] }
b = { body = "box" }
"#,
    );
    let traj = run(&s);
    let e = traj.energy_scale();
    assert!(
        traj.max_abs_residual() <= 1e-12 * e,
        "{}",
        traj.max_abs_residual()
    );
    assert!(traj.max_constraint_violation() <= 1e-10);
    let last = traj.energy.last().unwrap();
    let first = &traj.energy[0];
    assert!(last.dissipated > 1e-3, "the damper dissipates");
    // H + A_D is constant: the balance closes over the run, not only step by step.
    let drift = (last.hamiltonian() + last.dissipated - first.hamiltonian()).abs();
    assert!(drift <= 1e-11 * e, "H + A_D drifts by {drift}");
    // The spring acts on the body point: the box swings and turns.
    let d3_start = s.mechanism.spatial[0].director_value(&traj.q[0], 2);
    let d3_end = s.mechanism.spatial[0].director_value(traj.q.last().unwrap(), 2);
    assert!((d3_end - d3_start).norm() > 1e-2);
}

/// The products d_i·d_j⁰ (i < j) of a spatial body's directors at `q` with its given ones:
/// all zero while its orientation is the given one.
fn turned(s: &servodyn::scenario::Scenario, body: usize, q: &[f64]) -> Vec<f64> {
    let r = s.spec.spatial_bodies[body].rotation.unwrap_or([0.0; 3]);
    let given = nalgebra::Rotation3::new(nalgebra::Vector3::new(r[0], r[1], r[2]));
    let b = &s.mechanism.spatial[body];
    [(0, 1), (0, 2), (1, 2)]
        .iter()
        .map(|&(i, j)| b.director_value(q, i).dot(&given.matrix().column(j)))
        .collect()
}

#[test]
fn holding_a_spatial_body_keeps_its_free_orientation_in_the_consistent_start() {
    // The arm's guess off the path, so that the start solve moves the joints.
    let from = "servos.hand_com.path.from=[0.55, 0.05, 0.5]";
    let default = shipped("spatial_arm.toml", &[from]);
    let held = shipped("spatial_arm.toml", &[from, "start.hold=[\"hand\"]"]);
    let hand = held
        .mechanism
        .spatial
        .iter()
        .position(|b| b.name == "hand")
        .unwrap();
    assert!(
        held.mechanism
            .start_moves
            .iter()
            .any(|m| (m.after - m.before).abs() > 1e-3)
    );
    // By default (the wrist's angle held) the hand turns; held, the part of its orientation
    // that the joints and the servo leave free (about the wrist) stays as given.
    let by_default = turned(&default, hand, &default.mechanism.q0);
    let when_held = turned(&held, hand, &held.mechanism.q0);
    // The products the joints do not fix change by default; holding the hand keeps one.
    let free: Vec<usize> = (0..3).filter(|&k| by_default[k].abs() > 1e-4).collect();
    assert!(!free.is_empty(), "{by_default:?}");
    assert!(
        free.iter().any(|&k| when_held[k].abs() <= 1e-12),
        "default {by_default:?}, held {when_held:?}"
    );
}
