//! The fastest manoeuvre the drives allow: the shortest duration of the servo paths (their
//! timing scaled by one factor c, their shape kept; waypoint paths with all their segments)
//! at which the run without limits stays within every actuator's limits, found by bisection
//! over full runs. Shorter paths need larger torques, so the feasible durations are taken to
//! be those above a threshold; the bracket is narrowed until its ends are within 1 %.

use super::{Failure, run_observed};
use crate::model::servo::Actuator;
use crate::scenario::{Scenario, set_value};

/// The result of the search.
#[derive(Debug, Clone, PartialEq)]
pub struct Fastest {
    /// The duration of the path as given \[s\] (its first start to its last end).
    pub given: f64,
    /// The shortest feasible duration found \[s\].
    pub duration: f64,
    /// The longest infeasible duration found \[s\] (within 1 % below `duration`).
    pub infeasible: f64,
    /// What goes wrong just below: the actuator, the time and the torque beyond its limit,
    /// or the run's failure.
    pub limiting: String,
    /// Runs made.
    pub runs: usize,
}

/// The start and end of the servo paths as written.
fn window(base: &Scenario) -> Option<(f64, f64)> {
    let mut span: Option<(f64, f64)> = None;
    for sv in &base.spec.servos {
        let p = &sv.path;
        let (a, b) = match (&p.waypoints, p.t1, p.t2) {
            (Some(w), _, _) => (w.first()?.t, w.last()?.t),
            (None, Some(t1), Some(t2)) => (t1, t2),
            _ => continue,
        };
        span = Some(span.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
    }
    span
}

/// The scenario with its path timing scaled by `c` about the paths' start (the rest after
/// them kept), its torque limits dropped.
pub fn scaled(base: &Scenario, c: f64) -> Result<Scenario, Failure> {
    let (start, end) = window(base).ok_or_else(|| {
        Failure::Input(format!("{}: no servo path with times to scale", base.file))
    })?;
    let t = |x: f64| toml::Value::Float(start + c * (x - start));
    let mut s = base.patched(|table| {
        for sv in &base.spec.servos {
            let key = |k: &str| format!("servos.{}.path.{k}", sv.name);
            if let Some(w) = &sv.path.waypoints {
                for (i, p) in w.iter().enumerate() {
                    set_value(table, &key(&format!("waypoints.{i}.t")), t(p.t))?;
                }
            }
            for (k, v) in [("t1", sv.path.t1), ("t2", sv.path.t2)] {
                if let Some(v) = v {
                    set_value(table, &key(k), t(v))?;
                }
            }
        }
        let rest = base.spec.time.end - end;
        set_value(
            table,
            "time.end",
            toml::Value::Float(start + c * (end - start) + rest),
        )
    })?;
    s.mechanism.system.actuators.iter_mut().for_each(|a| {
        a.limit = None;
        a.envelope = None;
    });
    Ok(s)
}

/// Runs the scaled scenario without limits: `None` when every torque stays within the bounds
/// of `limited` (the envelope's at the step's rate), else what goes wrong first.
fn probe(base: &Scenario, c: f64, limited: &[Actuator]) -> Result<Option<String>, Failure> {
    let (done, failure) = run_observed(scaled(base, c)?, &mut |_| {});
    if let Some(f) = failure {
        return Ok(Some(f));
    }
    let traj = &done.trajectory;
    for (n, mu) in traj.torques.iter().enumerate() {
        let dt = traj.energy[n + 1].t - traj.energy[n].t;
        for (a, &u) in limited.iter().zip(mu) {
            let rate = (traj.q[n + 1][a.coordinate] - traj.q[n][a.coordinate]) / dt;
            let [lo, hi] = a.bounds_at(rate);
            if u < lo || u > hi {
                let t = 0.5 * (traj.energy[n].t + traj.energy[n + 1].t);
                let name = &a.name;
                return Ok(Some(format!(
                    "`{name}` needs {u:.1} at t = {t:.3} s, beyond [{lo:.1}, {hi:.1}]"
                )));
            }
        }
    }
    Ok(None)
}

/// The shortest path duration within the limits of `base`'s actuators (module documentation).
pub fn fastest(base: &Scenario) -> Result<Fastest, Failure> {
    let limited = base.mechanism.system.actuators.clone();
    if limited.iter().all(|a| !a.is_limited()) {
        return Err(Failure::Input(format!(
            "{}: --fastest needs torque limits (`limit` or `envelope` on an actuator, or --torque-limit)",
            base.file
        )));
    }
    let (start, end) = window(base)
        .ok_or_else(|| Failure::Input(format!("{}: no servo path with times", base.file)))?;
    let mut runs = 0;
    let mut check = |c: f64| {
        runs += 1;
        probe(base, c, &limited)
    };
    // A scale that fails (lo) and one that holds (hi) to begin with.
    let (mut lo, mut hi, mut why);
    match check(1.0)? {
        Some(w) => {
            (lo, hi, why) = (1.0, 2.0, w);
            while let Some(w) = check(hi)? {
                (lo, why) = (hi, w);
                hi *= 2.0;
                if hi > 1e3 {
                    return Err(Failure::Run(format!(
                        "{}: even a path {lo} times as long exceeds the limits ({why})",
                        base.file
                    )));
                }
            }
        }
        None => {
            (lo, hi) = (0.5, 1.0);
            loop {
                if let Some(w) = check(lo)? {
                    why = w;
                    break;
                }
                hi = lo;
                lo *= 0.5;
                if lo < 1e-3 {
                    return Err(Failure::Run(format!(
                        "{}: the limits hold even for a path a thousand times as fast",
                        base.file
                    )));
                }
            }
        }
    }
    while hi / lo > 1.01 {
        let mid = (lo * hi).sqrt();
        match check(mid)? {
            Some(w) => (lo, why) = (mid, w),
            None => hi = mid,
        }
    }
    Ok(Fastest {
        given: end - start,
        duration: hi * (end - start),
        infeasible: lo * (end - start),
        limiting: why,
        runs,
    })
}
