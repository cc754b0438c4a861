//! The figures servodyn draws from runs: torque comparisons (paper Figs. 7/8), energy
//! components (Figs. 3-4), displacement (Fig. 2) and stroboscopic pictures of the mechanism.

use std::path::Path;

use crate::analysis::summary::servo_errors;
use crate::model::mechanism::Mechanism;
use crate::output::plot::{Panel, Series, Strobe, panels, strobe};
use crate::scheme::simulate::Trajectory;

/// A labelled run, one curve in a comparison.
pub struct Labelled<'a> {
    /// Legend label.
    pub label: String,
    /// The run's mechanism.
    pub mechanism: &'a Mechanism,
    /// The run.
    pub trajectory: &'a Trajectory,
}

/// One panel per actuator, one curve per run; torques at the step mid-points t_{n+1/2}.
pub fn torque_comparison(path: &Path, title: &str, runs: &[Labelled]) -> Result<(), String> {
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let actuators = &first.mechanism.system.actuators;
    let mut list = Vec::new();
    for (j, a) in actuators.iter().enumerate() {
        let series = runs
            .iter()
            .enumerate()
            .map(|(k, r)| Series {
                label: r.label.clone(),
                points: r
                    .trajectory
                    .torques
                    .iter()
                    .enumerate()
                    .map(|(n, mu)| {
                        let e = &r.trajectory.energy;
                        (0.5 * (e[n].t + e[n + 1].t), mu[j])
                    })
                    .collect(),
                color: k,
                dashed: false,
            })
            .collect();
        list.push(Panel {
            title: format!("actuator {}", a.name),
            x_label: "t [s]".into(),
            y_label: format!("{} [{}]", a.name, first.mechanism.load_unit(a.coordinate)),
            series,
        });
    }
    panels(path, title, &list)
}

/// Energy components of one run: T, V, H, A_D, W and the balance H + A_D − W.
pub fn energy_panel(run: &Labelled) -> Panel {
    let e = &run.trajectory.energy;
    let curve =
        |label: &str,
         color: usize,
         dashed: bool,
         f: &dyn Fn(&crate::scheme::simulate::EnergyRecord) -> f64| Series {
            label: label.into(),
            points: e.iter().map(|r| (r.t, f(r))).collect(),
            color,
            dashed,
        };
    let mut series = vec![
        curve("kinetic T", 5, false, &|r| r.kinetic),
        curve("potential V", 4, false, &|r| r.potential),
        curve("H = T + V", 0, false, &|r| r.hamiltonian()),
        curve("dissipated A_D", 1, false, &|r| r.dissipated),
    ];
    if e.iter().any(|r| r.input_work != 0.0) {
        series.push(curve("input work W", 2, false, &|r| r.input_work));
    }
    series.push(curve("H + A_D − W", 7, true, &|r| {
        r.hamiltonian() + r.dissipated - r.input_work
    }));
    Panel {
        title: run.label.clone(),
        x_label: "t [s]".into(),
        y_label: "energy [J]".into(),
        series,
    }
}

/// One energy panel per run.
pub fn energy_comparison(path: &Path, title: &str, runs: &[Labelled]) -> Result<(), String> {
    let list: Vec<Panel> = runs.iter().map(energy_panel).collect();
    panels(path, title, &list)
}

/// The residual R_n of every step.
pub fn residual_figure(path: &Path, title: &str, run: &Labelled) -> Result<(), String> {
    let e = &run.trajectory.energy;
    panels(
        path,
        title,
        &[Panel {
            title: format!("{}: H_(n+1) − H_n + ΔD_n − ΔW_n", run.label),
            x_label: "t [s]".into(),
            y_label: "residual R [J]".into(),
            series: vec![Series {
                label: "R_n".into(),
                points: e.iter().map(|r| (r.t, r.residual)).collect(),
                color: 0,
                dashed: false,
            }],
        }],
    )
}

/// One coordinate of the run over time, with an optional reference curve.
pub fn coordinate_figure(
    path: &Path,
    title: &str,
    y_label: &str,
    series: Vec<Series>,
) -> Result<(), String> {
    panels(
        path,
        title,
        &[Panel {
            title: String::new(),
            x_label: "t [s]".into(),
            y_label: y_label.into(),
            series,
        }],
    )
}

/// The mechanism at about `frames` regular times, the final position, the servo path (if
/// any) and the path the servo point took.
pub fn strobe_figure(
    path: &Path,
    title: &str,
    run: &Labelled,
    frames: usize,
) -> Result<(), String> {
    let (mech, traj) = (run.mechanism, run.trajectory);
    let every = (traj.len() / frames.max(1)).max(1);
    let mut pictures: Vec<_> = traj
        .q
        .iter()
        .step_by(every)
        .map(|q| mech.frame(q))
        .collect();
    pictures.push(mech.frame(traj.q.last().expect("a run has a first state")));
    let (mut target, mut followed) = (Vec::new(), Vec::new());
    let to_screen = |x: &[f64]| match x.len() {
        2 => Some((x[0], x[1])),
        3 => Some(crate::model::mechanism::view(&nalgebra::Vector3::new(
            x[0], x[1], x[2],
        ))),
        _ => None,
    };
    if let Some(s) = mech.system.servos.first() {
        for (q, e) in traj.q.iter().zip(&traj.energy) {
            if let Some((y, t)) = s.point(q, e.t)
                && let (Some(t), Some(y)) = (to_screen(&t), to_screen(&y))
            {
                target.push(t);
                followed.push(y);
            }
        }
    }
    let spatial = !mech.spatial.is_empty();
    strobe(
        path,
        &Strobe {
            title: if spatial {
                format!(
                    "{title} ({}; view from azimuth 45°, elevation 30°)",
                    run.label
                )
            } else {
                format!("{title} ({})", run.label)
            },
            frames: pictures,
            target,
            followed,
            followed_label: "servo point, as computed".into(),
            axes: if spatial {
                (
                    "in the view plane, horizontal [m]".into(),
                    "in the view plane, vertical [m]".into(),
                )
            } else {
                ("x [m]".into(), "y [m]".into())
            },
        },
    )
}

/// The servo error |y − s| of every run over time, one panel per servo.
pub fn servo_error_figure(path: &Path, title: &str, runs: &[Labelled]) -> Result<(), String> {
    let errors: Vec<Vec<Vec<f64>>> = runs
        .iter()
        .map(|r| servo_errors(&r.mechanism.system.servos, r.trajectory))
        .collect();
    servo_error_figure_of(path, title, runs, &errors)
}

/// [`servo_error_figure`] with the errors given: `errors[k][n][j]` of run k at its state n
/// for servo j (as read back from `states.csv`).
pub fn servo_error_figure_of(
    path: &Path,
    title: &str,
    runs: &[Labelled],
    errors: &[Vec<Vec<f64>>],
) -> Result<(), String> {
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let list: Vec<Panel> = first
        .mechanism
        .system
        .servos
        .iter()
        .enumerate()
        .map(|(j, servo)| Panel {
            title: format!("servo {}", servo.name()),
            x_label: "t [s]".into(),
            y_label: "|y − s| [m]".into(),
            series: runs
                .iter()
                .zip(errors)
                .enumerate()
                .map(|(k, (r, errors))| Series {
                    label: r.label.clone(),
                    points: r
                        .trajectory
                        .energy
                        .iter()
                        .zip(errors)
                        .map(|(e, err)| (e.t, err[j]))
                        .collect(),
                    color: k,
                    dashed: false,
                })
                .collect(),
        })
        .collect();
    panels(path, title, &list)
}

/// The director `axis` of spatial body `body` as a unit vector seen from above (its x and y
/// components; the origin is the vertical): at about `frames` regular times (faint), at the
/// end (bold), and the path of its tip — for a top, precession with nutation.
pub fn director_trace_figure(
    path: &Path,
    title: &str,
    run: &Labelled,
    body: usize,
    axis: usize,
    frames: usize,
) -> Result<(), String> {
    let b = &run.mechanism.spatial[body];
    let traj = run.trajectory;
    let seen = |q: &[f64]| {
        let d = b.director_value(q, axis);
        (d.x, d.y)
    };
    let every = (traj.len() / frames.max(1)).max(1);
    let mut pictures: Vec<_> = traj.q.iter().step_by(every).collect();
    pictures.push(traj.q.last().expect("a run has a first state"));
    strobe(
        path,
        &Strobe {
            title: format!("{title} ({})", run.label),
            frames: pictures
                .into_iter()
                .map(|q| vec![(body, vec![(0.0, 0.0), seen(q)])])
                .collect(),
            target: Vec::new(),
            // Thick lines through many tiny segments draw ragged: about 2000 points.
            followed: traj
                .q
                .iter()
                .step_by((traj.len() / 2000).max(1))
                .chain(traj.q.last())
                .map(|q| seen(q))
                .collect(),
            followed_label: format!("tip of d{} ({})", axis + 1, b.name),
            axes: (format!("d{}·e_x", axis + 1), format!("d{}·e_y", axis + 1)),
        },
    )
}

/// The relative change (X − X₀)/|X₀| of the energy H, of the vertical angular momentum L_z
/// and of the angular momentum along the director `axis` of spatial body `body`, one panel
/// each, one curve per run: what a symmetric top conserves.
pub fn integrals_figure(
    path: &Path,
    title: &str,
    runs: &[Labelled],
    body: usize,
    axis: usize,
) -> Result<(), String> {
    type Integral<'f> = Box<dyn Fn(&Labelled, usize) -> f64 + 'f>;
    let quantities: [(String, Integral); 3] = [
        (
            "energy H".into(),
            Box::new(|r: &Labelled, n: usize| r.trajectory.energy[n].hamiltonian()),
        ),
        (
            "vertical angular momentum L_z".into(),
            Box::new(|r: &Labelled, n: usize| {
                let t = r.trajectory;
                r.mechanism.spatial_angular_momentum(&t.q[n], &t.v[n]).z
            }),
        ),
        (
            format!("angular momentum along d{}", axis + 1),
            Box::new(move |r: &Labelled, n: usize| {
                let t = r.trajectory;
                let d = r.mechanism.spatial[body].director_value(&t.q[n], axis);
                r.mechanism
                    .spatial_angular_momentum(&t.q[n], &t.v[n])
                    .dot(&d)
            }),
        ),
    ];
    let list: Vec<Panel> = quantities
        .iter()
        .map(|(name, f)| Panel {
            title: format!("{name}: relative change"),
            x_label: "t [s]".into(),
            y_label: "(X − X₀)/|X₀|".into(),
            series: runs
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    let x0 = f(r, 0);
                    Series {
                        label: r.label.clone(),
                        points: (0..r.trajectory.len())
                            .map(|n| (r.trajectory.energy[n].t, (f(r, n) - x0) / x0.abs()))
                            .collect(),
                        color: k,
                        dashed: k > 0,
                    }
                })
                .collect(),
        })
        .collect();
    panels(path, title, &list)
}

/// The motor's torque-speed plane of each limited actuator or drive: the run's (motor speed,
/// motor torque) of every step against the bounds at that speed (dashed: the envelope and
/// the limits, [`crate::model::servo::Actuator::bounds_at`]), one curve per run.
pub fn torque_speed_figure(path: &Path, title: &str, runs: &[Labelled]) -> Result<(), String> {
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let actuators = &first.mechanism.system.actuators;
    let mut list = Vec::new();
    for (j, a) in actuators.iter().enumerate() {
        if !a.is_limited() && !a.is_drive() {
            continue;
        }
        let c = a.coordinate;
        let mut series: Vec<Series> = runs
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let t = r.trajectory;
                let points = (0..t.torques.len())
                    .map(|n| {
                        let dt = t.energy[n + 1].t - t.energy[n].t;
                        let rate = (t.q[n + 1][c] - t.q[n][c]) / dt;
                        (a.gear * rate, a.motor_torque(t.torques[n][j]))
                    })
                    .collect();
                Series {
                    label: r.label.clone(),
                    points,
                    color: k,
                    dashed: false,
                }
            })
            .collect();
        let reach = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0.abs()))
            .fold(0.0_f64, f64::max);
        series.extend(bound_curves(a, 1.2 * reach.max(1e-9)));
        let unit = first.mechanism.load_unit(c);
        let speed_unit = if unit == "N m" { "rad/s" } else { "m/s" };
        list.push(Panel {
            title: format!(
                "{}: motor torque against motor speed (gear {})",
                a.name, a.gear
            ),
            x_label: format!("motor speed [{speed_unit}]"),
            y_label: format!("motor torque [{unit}]"),
            series,
        });
    }
    panels(path, title, &list)
}

/// The upper and lower bounds of `a` on the motor side over motor speeds |ω_m| ≤ `reach`,
/// dashed grey, the finite ones only.
fn bound_curves(a: &crate::model::servo::Actuator, reach: f64) -> Vec<Series> {
    let samples = 400;
    let mut upper = Vec::new();
    let mut lower = Vec::new();
    for i in 0..=samples {
        let speed = reach * (2.0 * i as f64 / samples as f64 - 1.0);
        let [lo, hi] = a.bounds_at(speed / a.gear);
        if hi.is_finite() {
            upper.push((speed, a.motor_torque(hi)));
        }
        if lo.is_finite() {
            lower.push((speed, a.motor_torque(lo)));
        }
    }
    let label = if a.envelope.is_some() {
        "available torque at that speed"
    } else {
        "limits"
    };
    [(label, upper), ("", lower)]
        .into_iter()
        .filter(|(_, p)| !p.is_empty())
        .map(|(label, points)| Series {
            label: label.to_string(),
            points,
            color: 6,
            dashed: true,
        })
        .collect()
}
