//! Time stepping with energy bookkeeping at every step.
//!
//! For each step the discrete energy balance (paper eq. 6 with inputs) is checked:
//! R_n = H_{n+1} − H_n + ΔD_n − ΔW_n, with H = T + V, ΔD_n the exact dissipation of the step
//! and ΔW_n = F_in·(q_{n+1} − q_n) the work of the prescribed inputs. The BEM scheme makes R_n
//! vanish up to the Newton tolerance and round-off, because the discrete gradient and the
//! discrete Jacobian satisfy the directionality identity.

use crate::model::System;
use crate::scheme::bem::{BemStepper, NewtonSettings, StepError, StepStart};

/// Time grid of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    /// t_0 \[s\].
    pub start: f64,
    /// Δt \[s\].
    pub dt: f64,
    /// Number of steps.
    pub steps: usize,
}

impl TimeGrid {
    /// Steps of size `dt` from `start` to `end`; the last step ends at or just past `end`.
    pub fn new(start: f64, end: f64, dt: f64) -> Self {
        let steps = ((end - start) / dt - 1e-9).ceil().max(0.0) as usize;
        Self { start, dt, steps }
    }

    /// t_n = t_0 + n Δt.
    pub fn time(&self, n: usize) -> f64 {
        self.start + n as f64 * self.dt
    }
}

/// Energies at one time t_n, and the bookkeeping of the step that ended there.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyRecord {
    /// t_n \[s\].
    pub t: f64,
    /// T = ½ v·M v \[J\].
    pub kinetic: f64,
    /// V \[J\].
    pub potential: f64,
    /// Accumulated dissipated energy A_D (eqs. 11, 13).
    pub dissipated: f64,
    /// Accumulated input work W.
    pub input_work: f64,
    /// R of the step ending at t (0 at the start).
    pub residual: f64,
}

impl EnergyRecord {
    /// H = T + V.
    pub fn hamiltonian(&self) -> f64 {
        self.kinetic + self.potential
    }
}

/// The states and the energy balance of a run.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// q_n for every state.
    pub q: Vec<Vec<f64>>,
    /// v_n for every state.
    pub v: Vec<Vec<f64>>,
    /// Multipliers λ̄ of the step ending at t_n (the first entry repeats the second).
    pub lambda: Vec<Vec<f64>>,
    /// The energy record of every state.
    pub energy: Vec<EnergyRecord>,
    /// Actuator magnitudes μ of step n (over [t_n, t_{n+1}], belonging to t_{n+1/2});
    /// one entry fewer than the states.
    pub torques: Vec<Vec<f64>>,
    /// Which actuators sit at a torque limit in step n; like `torques`.
    pub saturated: Vec<Vec<bool>>,
    /// Newton iterations of the step ending at t_n (0 at the start).
    pub iterations: Vec<usize>,
    /// Matrix factorisations of the step ending at t_n (0 at the start).
    pub factorisations: Vec<usize>,
    /// max |Φ(q_n)|.
    pub constraint_violation: Vec<f64>,
}

impl Trajectory {
    /// Number of states (steps + 1).
    pub fn len(&self) -> usize {
        self.q.len()
    }

    /// Whether there is no state.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// E = max over the run of T + |V|, the scale of the energy residual.
    pub fn energy_scale(&self) -> f64 {
        self.energy
            .iter()
            .map(|e| e.kinetic + e.potential.abs())
            .fold(0.0, f64::max)
    }

    /// max |H_n − H_0| over the run \[J\].
    pub fn max_hamiltonian_drift(&self) -> f64 {
        let h0 = self.energy.first().map_or(0.0, |e| e.hamiltonian());
        self.energy
            .iter()
            .map(|e| (e.hamiltonian() - h0).abs())
            .fold(0.0, f64::max)
    }

    /// max |R_n| over the steps \[J\].
    pub fn max_abs_residual(&self) -> f64 {
        self.energy
            .iter()
            .map(|e| e.residual.abs())
            .fold(0.0, f64::max)
    }

    /// max |Φ(q_n)| over the states.
    pub fn max_constraint_violation(&self) -> f64 {
        self.constraint_violation
            .iter()
            .copied()
            .fold(0.0, f64::max)
    }
}

/// A run that stopped early: the error and what was computed up to it.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{error}")]
pub struct RunError {
    /// The failed step.
    pub error: StepError,
    /// The states up to the failure.
    pub partial: Box<Trajectory>,
}

/// The next entry of `history` (oldest first, one to four entries) by the polynomial through
/// them: constant, linear, quadratic or cubic extrapolation.
fn extrapolate(history: &[Vec<f64>]) -> Vec<f64> {
    let weights: &[f64] = match history.len() {
        1 => &[1.0],
        2 => &[-1.0, 2.0],
        3 => &[1.0, -3.0, 3.0],
        _ => &[-1.0, 4.0, -6.0, 4.0],
    };
    let history = &history[history.len() - weights.len()..];
    (0..history[0].len())
        .map(|i| weights.iter().zip(history).map(|(w, h)| w * h[i]).sum())
        .collect()
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// The reason of a run stopped by [`simulate_until`]'s `stop`.
pub const INTERRUPTED: &str = "interrupted";

/// Integrates from (q0, v0) over the grid with the BEM scheme.
pub fn simulate(
    system: &System,
    q0: Vec<f64>,
    v0: Vec<f64>,
    grid: TimeGrid,
    settings: NewtonSettings,
) -> Result<Trajectory, RunError> {
    simulate_observed(system, q0, v0, grid, settings, &mut |_| {})
}

/// [`simulate`], calling `after_step(n)` after each completed step n (for progress reports).
pub fn simulate_observed(
    system: &System,
    q0: Vec<f64>,
    v0: Vec<f64>,
    grid: TimeGrid,
    settings: NewtonSettings,
    after_step: &mut dyn FnMut(usize),
) -> Result<Trajectory, RunError> {
    simulate_until(system, (q0, v0), grid, settings, after_step, &|| false)
}

/// [`simulate_observed`], stopping after the step at which `stop()` first returns true (a
/// signal, say): the run up to there comes back as a [`RunError`] whose reason is
/// `interrupted`.
pub fn simulate_until(
    system: &System,
    (q0, v0): (Vec<f64>, Vec<f64>),
    grid: TimeGrid,
    settings: NewtonSettings,
    after_step: &mut dyn FnMut(usize),
    stop: &dyn Fn() -> bool,
) -> Result<Trajectory, RunError> {
    let mut stepper = BemStepper::new(system, settings);
    let mut traj = Trajectory::default();
    let m = system.constraint_count();
    traj.energy.push(EnergyRecord {
        t: grid.start,
        kinetic: system.kinetic_energy(&v0),
        potential: system.potential_energy(&q0),
        ..EnergyRecord::default()
    });
    traj.constraint_violation
        .push(max_abs(&system.constraint_values(&q0)));
    traj.q.push(q0);
    traj.v.push(v0);
    traj.lambda.push(vec![0.0; m]);
    traj.iterations.push(0);
    traj.factorisations.push(0);

    for n in 0..grid.steps {
        let (q0, v0) = (&traj.q[n], &traj.v[n]);
        let start = StepStart {
            step: n + 1,
            t: grid.time(n),
            dt: grid.dt,
            q: q0,
            v: v0,
        };
        // Extrapolate q_{n+1} cubically from the last four states (quadratically from three,
        // linearly from two, by Δt v_0 at the start), and λ̄ quadratically from the last
        // three steps: a better guess saves Newton iterations (the chain N = 3 converges in
        // one iteration instead of two, the three-bar servo in 1.9 instead of 2.8).
        let guess: Vec<f64> = if n == 0 {
            (0..q0.len()).map(|i| q0[i] + grid.dt * v0[i]).collect()
        } else {
            extrapolate(&traj.q[n.saturating_sub(3)..=n])
        };
        let mu_guess = traj
            .torques
            .last()
            .cloned()
            .unwrap_or_else(|| vec![0.0; system.actuators.len()]);
        // λ̄ of the first step is unknown (traj.lambda[0] repeats the first step's).
        let lambda_guess = if n >= 3 {
            extrapolate(&traj.lambda[n - 2..=n])
        } else {
            traj.lambda[n].clone()
        };
        let solution = match stepper.step(&start, &guess, &lambda_guess, &mu_guess) {
            Ok(s) => s,
            Err(error) => {
                return Err(RunError {
                    error,
                    partial: Box::new(traj),
                });
            }
        };
        let record = energy_step(
            system,
            &start,
            &solution.q,
            &solution.v,
            &solution.mu,
            &traj.energy[n],
        );
        traj.torques.push(solution.mu);
        traj.saturated.push(solution.saturated);
        traj.energy.push(record);
        traj.constraint_violation
            .push(solution.constraint_violation);
        traj.iterations.push(solution.iterations);
        traj.factorisations.push(solution.factorisations);
        if n == 0 {
            traj.lambda[0] = solution.lambda.clone();
        }
        traj.q.push(solution.q);
        traj.v.push(solution.v);
        traj.lambda.push(solution.lambda);
        after_step(n + 1);
        if stop() && n + 1 < grid.steps {
            return Err(RunError {
                error: StepError {
                    step: n + 2,
                    time: grid.time(n + 1),
                    iterations: 0,
                    residual: f64::NAN,
                    reason: INTERRUPTED.into(),
                },
                partial: Box::new(traj),
            });
        }
    }
    Ok(traj)
}

/// Energy record at t_{n+1} and the residual R_n of the step; the input work includes the
/// actuators' μ·ΔΘ.
pub fn energy_step(
    system: &System,
    start: &StepStart,
    q1: &[f64],
    v1: &[f64],
    mu: &[f64],
    previous: &EnergyRecord,
) -> EnergyRecord {
    let (q0, dt) = (start.q, start.dt);
    let dissipation: f64 = system
        .dissipators
        .iter()
        .map(|d| d.dissipation(q0, q1, dt))
        .sum();
    let mut loads = vec![0.0; q0.len()];
    for f in &system.inputs {
        f.add_force(start.t + 0.5 * dt, q0, q1, &mut loads);
    }
    for (a, u) in system.actuators.iter().zip(mu) {
        loads[a.coordinate] += u;
    }
    let work: f64 = (0..q0.len()).map(|i| loads[i] * (q1[i] - q0[i])).sum();
    let kinetic = system.kinetic_energy(v1);
    let potential = system.potential_energy(q1);
    let residual = (kinetic + potential) - previous.hamiltonian() + dissipation - work;
    EnergyRecord {
        t: start.t + dt,
        kinetic,
        potential,
        dissipated: previous.dissipated + dissipation,
        input_work: previous.input_work + work,
        residual,
    }
}
