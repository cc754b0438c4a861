//! Prescribed paths for servo constraints (paper eq. 43).
//!
//! A segment moves from s0 to sf on [t1, t2] with the 9th-order rest-to-rest polynomial
//! s(t) = s0 + p(τ)(sf − s0), p(τ) = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹,
//! τ = (t − t1)/(t2 − t1) clamped to [0, 1]; p'(τ) = 630 τ⁴(1 − τ)⁴, so the first four
//! derivatives vanish at both ends. A path through several waypoints chains such segments,
//! resting at every waypoint; before the first and after the last waypoint it holds still.
//!
//! A path from samples is a natural quintic spline (C⁴) per coordinate through the samples,
//! or a cubic smoothing spline (C²) near noisy ones ([`crate::math::spline`]); it is defined
//! only over the samples' span.

use crate::math::spline::Spline;

/// p(τ), p'(τ), p''(τ) of the rest-to-rest polynomial, τ clamped to [0, 1].
pub fn poly9(tau: f64) -> (f64, f64, f64) {
    if tau <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    // p(τ) = 1 − p(1 − τ): evaluating the second half through the first keeps the approach to
    // sf as accurate as the departure from s0 (the Horner sum cancels near τ = 1).
    if tau > 0.5 {
        let (p, dp, ddp) = poly9(1.0 - tau);
        return (1.0 - p, dp, -ddp);
    }
    let t4 = tau.powi(4);
    let p = t4 * tau * (126.0 + tau * (-420.0 + tau * (540.0 + tau * (-315.0 + tau * 70.0))));
    let u = 1.0 - tau;
    let dp = 630.0 * t4 * u.powi(4);
    // d/dτ [630 τ⁴ (1−τ)⁴] = 2520 τ³ (1−τ)³ (1 − 2τ)
    let ddp = 2520.0 * tau.powi(3) * u.powi(3) * (1.0 - 2.0 * tau);
    (p, dp, ddp)
}

/// A waypoint: the path is at `point` at time `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Time \[s\].
    pub t: f64,
    /// Position \[m\].
    pub point: Vec<f64>,
}

/// A path: through waypoints (at least two, strictly increasing times), rest-to-rest between
/// consecutive waypoints, or a spline per coordinate through samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    waypoints: Vec<Waypoint>,
    splines: Vec<Spline>,
}

/// Value and time derivatives of a path at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct PathSample {
    /// s(t).
    pub value: Vec<f64>,
    /// ṡ(t).
    pub rate: Vec<f64>,
    /// s̈(t).
    pub acceleration: Vec<f64>,
}

impl Path {
    /// A path through `waypoints`; `Err` says what is wrong with them.
    pub fn new(waypoints: Vec<Waypoint>) -> Result<Self, String> {
        if waypoints.len() < 2 {
            return Err("a path needs at least two waypoints".into());
        }
        let dim = waypoints[0].point.len();
        for (i, w) in waypoints.iter().enumerate() {
            if w.point.len() != dim {
                return Err(format!(
                    "waypoint {i} has {} coordinates, the first has {dim}",
                    w.point.len()
                ));
            }
            if !w.t.is_finite() || w.point.iter().any(|x| !x.is_finite()) {
                return Err(format!("waypoint {i} is not finite"));
            }
            if i > 0 && w.t <= waypoints[i - 1].t {
                return Err(format!(
                    "waypoint times must increase: t = {} follows t = {}",
                    w.t,
                    waypoints[i - 1].t
                ));
            }
        }
        Ok(Self {
            waypoints,
            splines: Vec::new(),
        })
    }

    /// A path from samples: one spline per coordinate, all over the same span.
    pub fn from_splines(splines: Vec<Spline>) -> Result<Self, String> {
        match splines.first() {
            None => Err("a path from samples needs at least one column".into()),
            Some(s) if splines.iter().any(|x| x.span() != s.span()) => {
                Err("the columns of a path from samples must share their times".into())
            }
            Some(_) => Ok(Self {
                waypoints: Vec::new(),
                splines,
            }),
        }
    }

    /// The times a path from samples is defined on (`None` for waypoints: all times).
    pub fn span(&self) -> Option<[f64; 2]> {
        self.splines.first().map(Spline::span)
    }

    /// The single segment from s0 at t1 to sf at t2 (eq. 43).
    pub fn rest_to_rest(s0: Vec<f64>, sf: Vec<f64>, t1: f64, t2: f64) -> Result<Self, String> {
        Self::new(vec![
            Waypoint { t: t1, point: s0 },
            Waypoint { t: t2, point: sf },
        ])
    }

    /// Number of coordinates of the path.
    pub fn dim(&self) -> usize {
        match self.waypoints.first() {
            Some(w) => w.point.len(),
            None => self.splines.len(),
        }
    }

    /// The waypoints, in time order.
    pub fn waypoints(&self) -> &[Waypoint] {
        &self.waypoints
    }

    /// s(t), ṡ(t), s̈(t).
    pub fn sample(&self, t: f64) -> PathSample {
        if !self.splines.is_empty() {
            let (mut value, mut rate, mut acceleration) = (Vec::new(), Vec::new(), Vec::new());
            for s in &self.splines {
                let (v, r, a) = s.eval(t);
                value.push(v);
                rate.push(r);
                acceleration.push(a);
            }
            return PathSample {
                value,
                rate,
                acceleration,
            };
        }
        let w = &self.waypoints;
        let k = w.windows(2).position(|p| t < p[1].t).unwrap_or(w.len() - 2);
        let (a, b) = (&w[k], &w[k + 1]);
        let span = b.t - a.t;
        let (p, dp, ddp) = poly9((t - a.t) / span);
        let delta = |i: usize| b.point[i] - a.point[i];
        let dim = self.dim();
        PathSample {
            value: (0..dim).map(|i| a.point[i] + p * delta(i)).collect(),
            rate: (0..dim).map(|i| dp / span * delta(i)).collect(),
            acceleration: (0..dim).map(|i| ddp / (span * span) * delta(i)).collect(),
        }
    }

    /// s(t).
    pub fn value(&self, t: f64) -> Vec<f64> {
        self.sample(t).value
    }
}
