//! The time grid and the Newton settings of a scenario.

use super::error::{Check, ScenarioError};
use super::file::{NewtonSpec, TimeSpec};
use crate::math::linalg::SolverKind;
use crate::math::num;
use crate::scheme::bem::NewtonSettings;
use crate::scheme::simulate::TimeGrid;

/// The loosest Newton tolerance (scaled residual) accepted.
const MAX_TOLERANCE: f64 = 1e-8;

/// The most steps a run may have.
const MAX_STEPS: f64 = 1e8;

/// The time grid of `[time]`.
pub(crate) fn time_grid(check: &Check, t: &TimeSpec) -> Result<TimeGrid, ScenarioError> {
    check.finite("time.start", t.start)?;
    check.positive("time.dt", t.dt)?;
    check.finite("time.end", t.end)?;
    if t.end <= t.start {
        return Err(check.err(
            "time.end",
            format!(
                "must be after time.start = {}, got {}",
                num(t.start),
                num(t.end)
            ),
        ));
    }
    if t.dt > t.end - t.start {
        return Err(check.err(
            "time.dt",
            format!(
                "the step {} is longer than the run ({} s)",
                num(t.dt),
                num(t.end - t.start)
            ),
        ));
    }
    if (t.end - t.start) / t.dt > MAX_STEPS {
        return Err(check.err(
            "time.dt",
            format!(
                "{:.3e} steps from time.start to time.end; at most {MAX_STEPS:e} are allowed",
                (t.end - t.start) / t.dt
            ),
        ));
    }
    Ok(TimeGrid::new(t.start, t.end, t.dt))
}

/// The Newton settings of `[newton]`.
pub(crate) fn newton(check: &Check, spec: &NewtonSpec) -> Result<NewtonSettings, ScenarioError> {
    // No output carries the eliminated constraints' multipliers (3-5 % of a reduced step on
    // the bench chain).
    let mut newton = NewtonSettings {
        multipliers: false,
        ..NewtonSettings::default()
    };
    if let Some(tol) = spec.tolerance {
        let tol = check.positive("newton.tolerance", tol)?;
        if !(1e-16..=MAX_TOLERANCE).contains(&tol) {
            return Err(check.err(
                "newton.tolerance",
                format!("{tol:e} is outside 1e-16 … {MAX_TOLERANCE:e}: a looser tolerance would accept steps that are not solved (the energy balance would not hold), a tighter one is below rounding"),
            ));
        }
        newton.tolerance = tol;
    }
    if let Some(it) = spec.max_iterations {
        if it == 0 {
            return Err(check.err("newton.max_iterations", "expected at least 1"));
        }
        newton.max_iterations = it;
    }
    if let Some(kind) = &spec.solver {
        newton.solver = SolverKind::from_name(kind).ok_or_else(|| {
            check.err(
                "newton.solver",
                format!("unknown solver `{kind}` (known: auto, dense, sparse)"),
            )
        })?;
    }
    if let Some(reduce) = spec.reduce {
        newton.reduce = reduce;
    }
    Ok(newton)
}
