//! The initial guess of q_{n+1} for Newton's method.
//!
//! Two extrapolations of the last states compete:
//! - the positions' polynomial: cubic through q_{n−3} … q_n (lower order at the start);
//! - the mid-point rule applied to extrapolated velocities: q_n + Δt/2 (v_n + ṽ_{n+1}) with ṽ_{n+1}
//!   cubic through v_{n−3} … v_n (eq. 4 with the unknown v_{n+1} guessed). On smooth motions
//!   its error is smaller by about ωΔt/2 (the chain N = 10-100 with kept chord matrices: 3.8
//!   Newton iterations per step become 2.9-3.0), but where the accelerations are not smooth
//!   (torque limits, drives with stiff laws: 3.4 and 3.0 iterations become 4.1 and 3.9) the
//!   positions' polynomial is better.
//!
//! After each step both guesses are compared with the converged q_{n+1}, and the next step
//! takes the one that was closer: the choice is made from the run itself, deterministically.
//! By default ([`Guess::Auto`]) the competition runs where the chord matrices are kept across
//! steps; where each step starts with a fresh matrix the positions' polynomial alone is used,
//! so that those runs keep the previous default's trajectories (a different guess stops the
//! iterations at another point within the tolerance, which the three-bar with drives turns
//! into 2.8e-12 relative over its horizon).

use crate::scheme::bem::Guess;

/// Chooses between the two guesses of q_{n+1} from their errors in the step before.
#[derive(Debug, Clone, Default)]
pub struct Predictor {
    /// Whether the velocities' guess competes ([`Guess::Adaptive`]).
    adaptive: bool,
    /// The guesses of the current step: positions' polynomial, mid-point velocities.
    guesses: Option<(Vec<f64>, Vec<f64>)>,
    /// Whether the velocities' guess was the closer one in the last step.
    velocities: bool,
}

/// The next entry of `history` (oldest first, one to four entries) by the polynomial through
/// them: constant, linear, quadratic or cubic extrapolation.
pub fn extrapolate(history: &[Vec<f64>]) -> Vec<f64> {
    let weights: &[f64] = match history.len() {
        1 => &[1.0],
        2 => &[-1.0, 2.0],
        3 => &[1.0, -3.0, 3.0],
        _ => &[-1.0, 4.0, -6.0, 4.0],
    };
    let history = &history[history.len() - weights.len()..];
    // Entry by entry in the order of the weights (the sum of w_k h_k[i] as before), one pass
    // over each state.
    let mut out: Vec<f64> = history[0].iter().map(|h| weights[0] * h).collect();
    for (w, h) in weights.iter().zip(history).skip(1) {
        out.iter_mut().zip(h).for_each(|(o, x)| *o += w * x);
    }
    out
}

impl Predictor {
    /// A predictor of the kind `guess` for a stepper that keeps its chord matrices across
    /// steps (`chord`) or not.
    pub fn new(guess: Guess, chord: bool) -> Self {
        Self {
            adaptive: guess == Guess::Adaptive || (guess == Guess::Auto && chord),
            ..Self::default()
        }
    }

    /// The guess of q_{n+1} from the last (up to four) positions `q` and velocities `v`
    /// (oldest first) and the step `dt`; at the start (one state) q_n + Δt v_n.
    pub fn guess(&mut self, q: &[Vec<f64>], v: &[Vec<f64>], dt: f64) -> Vec<f64> {
        let (qn, vn) = (&q[q.len() - 1], &v[v.len() - 1]);
        if q.len() == 1 {
            self.guesses = None;
            return qn.iter().zip(vn).map(|(x, u)| x + dt * u).collect();
        }
        let polynomial = extrapolate(&q[q.len().saturating_sub(4)..]);
        if !self.adaptive {
            return polynomial;
        }
        let mut midpoint = extrapolate(&v[v.len().saturating_sub(4)..]);
        midpoint
            .iter_mut()
            .zip(qn.iter().zip(vn))
            .for_each(|(m, (x, u))| *m = x + 0.5 * dt * (u + *m));
        let chosen = if self.velocities {
            midpoint.clone()
        } else {
            polynomial.clone()
        };
        self.guesses = Some((polynomial, midpoint));
        chosen
    }

    /// Takes note of the converged q_{n+1}: the next step uses the guess that was closer.
    pub fn converged(&mut self, q: &[f64]) {
        if let Some((polynomial, midpoint)) = self.guesses.take() {
            let error = |g: &[f64]| {
                g.iter()
                    .zip(q)
                    .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()))
            };
            self.velocities = error(&midpoint) < error(&polynomial);
        }
    }
}
