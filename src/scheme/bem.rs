//! One step of the BEM scheme (paper eqs. 18 and 27) solved by Newton's method.
//!
//! With the mid-point rule v_{n+1} = 2(q_{n+1} − q_n)/Δt − v_n (eq. 4) the velocities are
//! eliminated, and the unknowns are x = [q_{n+1}, λ̄]. Dividing the momentum balance of eq. (27)
//! by Δt gives the residual
//!
//! r_q = (2/Δt²) M (q_{n+1} − q_n − Δt v_n) + ∇̄V(q_n, q_{n+1}) + G(q_n, q_{n+1})ᵀ λ̄ − F_D − F_in,
//! r_Φ = Φ(q_{n+1}),
//!
//! where F_D are the dissipative step forces (joint friction, dampers) and F_in the prescribed
//! inputs at t_{n+1/2}. With servo constraints (eq. 30) the actuator magnitudes μ join the
//! unknowns, x = [q_{n+1}, λ̄, μ], the momentum rows gain −Bᵀμ and the rows
//! r_C = Φ_C(q_{n+1}, t_{n+1}) are added. The Newton matrix is assembled analytically from the
//! elements. With planar bodies the iteration runs on fewer unknowns: each body's orientation
//! as one angle, its rigidity constraint and multipliers eliminated ([`crate::scheme::reduced`]);
//! the converged step is the full step's solution, every multiplier included.
//!
//! Convergence is judged on a scaled residual: each momentum row is turned into a coordinate
//! error by the factor Δt²/(2 M_ii) (for massless augmented angles the mean body mass is used),
//! the constraint rows are taken as they are, and the maximum is compared with
//! `tolerance · max(1, |q|∞)`. An iteration must go on to a tenth of the tolerance, or to 2ε,
//! unless it stalls below the tolerance (the residual left does work in the energy balance, and
//! a chord iteration, with an older factorisation, converges linearly).
//! From the third chord step of one matrix on, the steps are combined by Anderson
//! acceleration ([`crate::math::anderson`]); an accelerated step that does not reduce the residual
//! is replaced by the plain chord step.
//! Near round-off the residual stagnates; a step whose residual is below
//! `stagnation_tolerance · max(1, |q|∞)` after a fresh factorisation and no longer decreases
//! tenfold per iteration is accepted as converged.

use crate::math::anderson::Anderson;
use crate::math::linalg::{
    DenseMatrix, FaerDenseLu, LinearSolver, NewtonMatrix, Offset, Sink, SolverKind, Transposed,
    max_abs_from, newton_matrix,
};
use crate::math::quadratic::{Mid, QuadraticBank};
use crate::model::System;
use crate::model::joints::angle::product_step_residual;
use crate::scheme::predictor::{Entries, Guess};
use crate::scheme::reduced::{Frame, Reduction};
pub use crate::scheme::solution::{StepError, StepSolution};

/// Newton settings of the BEM step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// Convergence tolerance on the scaled residual, relative to max(1, |q|∞).
    pub tolerance: f64,
    /// Residual level below which stagnation counts as convergence at round-off.
    pub stagnation_tolerance: f64,
    /// Newton iterations per step before the step fails.
    pub max_iterations: usize,
    /// Dense or sparse factorisation of the Newton matrix.
    pub solver: SolverKind,
    /// Keep a factorisation from one step to the next as the chord matrix (on the sparse
    /// path above [`crate::math::linalg::CHORD_LIMIT`] unknowns).
    pub reuse_across_steps: bool,
    /// How q_{n+1} is guessed ([`crate::scheme::predictor`]).
    pub guess: Guess,
    /// Carry each planar body's orientation as one angle, its rigidity multipliers
    /// eliminated ([`crate::scheme::reduced`]); the same solution in fewer unknowns.
    pub reduce: bool,
    /// Recover the multipliers of the constraints the reduced step eliminates (rigidity, tree
    /// joints) after each step; without, those entries of λ̄ are NaN, unless torque limits or
    /// redundant drives need the full solution (a left-out angle's is zero either way). No
    /// output file carries λ̄, so the scenarios leave them out.
    pub multipliers: bool,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-15,
            stagnation_tolerance: 1e-11,
            max_iterations: 30,
            solver: SolverKind::Auto,
            reuse_across_steps: true,
            guess: Guess::Auto,
            reduce: true,
            multipliers: true,
        }
    }
}

/// State at t_n from which a step starts.
#[derive(Debug, Clone, Copy)]
pub struct StepStart<'a> {
    /// The number n + 1 of the step, for messages.
    pub step: usize,
    /// t_n \[s\].
    pub t: f64,
    /// Δt \[s\].
    pub dt: f64,
    /// q_n.
    pub q: &'a [f64],
    /// v_n.
    pub v: &'a [f64],
}

/// Newton solver for BEM steps of one system.
pub struct BemStepper<'s> {
    /// The assembled system.
    pub system: &'s System,
    /// Tolerances, iteration limit and factorisation.
    pub settings: NewtonSettings,
    pub(crate) solver: Box<dyn LinearSolver + 's>,
    residual_scale: Vec<f64>,
    /// The mean of `residual_scale`, which weights the multipliers in the acceleration.
    mean_residual_scale: f64,
    /// Dense storage for the torque-limited step, allocated on first use.
    pub(crate) matrix: DenseMatrix,
    newton: Option<Box<dyn NewtonMatrix + 's>>,
    /// Number of constraint equations and of servo equations (summed once: the elements are
    /// many).
    constraints: usize,
    pub(crate) servo_rows: usize,
    /// The step size of the factorisation held in `newton`, if it is valid.
    factored_dt: Option<f64>,
    /// Accelerates the chord iterations of one step.
    anderson: Anderson,
    /// The quadratic constraint rows packed for the residual, and where each constraint's
    /// rows are.
    bank: QuadraticBank,
    segments: Vec<Segment>,
    /// The eliminated constraints: the packed ones as runs [bank index, count, row] of
    /// consecutive functions and rows, and the indices of the others.
    eliminated: (Vec<[usize; 3]>, Vec<usize>),
    /// The reduced unknowns of the Newton iteration, if the step is reduced.
    reduction: Option<Reduction>,
    /// The reduced iteration's frame, kept between steps.
    frame: Option<Frame>,
    /// The entries of the guesses of q_{n+1} and λ̄ that a step reads, if not all.
    reads: Option<(Entries, Entries)>,
    /// The Newton iteration's work vectors, kept between steps.
    work: Work,
    /// Vectors handed back by the caller ([`BemStepper::spare`]), storage for the solutions.
    spare: Vec<Vec<f64>>,
}

/// The Newton iteration's work vectors, kept from step to step (a fresh allocation for each
/// costs about 4 % of a step on small chains, and page faults on long ones).
#[derive(Default)]
struct Work {
    residual: Vec<f64>,
    /// The line search's trial point and its residual.
    trial: Vec<f64>,
    trial_residual: Vec<f64>,
    unknowns: Vec<f64>,
    direction: Vec<f64>,
}

/// The rows of one constraint, and where its functions are in the bank if they are packed
/// there (kept beside the constraints so that the residual does not touch a packed
/// constraint's object at all).
struct Segment {
    row: usize,
    rows: usize,
    packed: Packed,
    /// Eliminated by the reduction: left out of the reduced step's residual.
    eliminated: bool,
}

#[derive(Clone, Copy)]
enum Packed {
    /// Evaluated through the constraint's own `add_step_residual`.
    No,
    /// Quadratic rows, the first at this bank index.
    Rows(usize),
    /// a sin Θ − b cos Θ with a at this bank index and b after it.
    Product { theta: usize, a: usize },
}

/// The eliminated constraints of [`BemStepper::eliminated`]: the packed rows merged into runs
/// of consecutive bank functions and rows (one bank call for a chain of bodies), and the
/// constraints evaluated through their own `value`.
fn eliminated_runs(segments: &[Segment]) -> (Vec<[usize; 3]>, Vec<usize>) {
    let (mut runs, mut others): (Vec<[usize; 3]>, _) = (Vec::new(), Vec::new());
    for (k, s) in segments.iter().enumerate().filter(|(_, s)| s.eliminated) {
        match (s.packed, runs.last_mut()) {
            (Packed::Rows(first), Some([f, count, row]))
                if *f + *count == first && *row + *count == s.row =>
            {
                *count += s.rows
            }
            (Packed::Rows(first), _) => runs.push([first, s.rows, s.row]),
            (Packed::Product { .. }, _) => {}
            (Packed::No, _) => others.push(k),
        }
    }
    (runs, others)
}

impl<'s> BemStepper<'s> {
    /// A stepper for `system`; the Newton matrix storage is chosen by `settings.solver`.
    pub fn new(system: &'s System, settings: NewtonSettings) -> Self {
        let n = system.dim();
        let m = system.constraint_count() + system.servo_count();
        let positive: Vec<f64> = system.mass.iter().copied().filter(|&x| x > 0.0).collect();
        let mean = if positive.is_empty() {
            1.0
        } else {
            positive.iter().sum::<f64>() / positive.len() as f64
        };
        let residual_scale: Vec<f64> = system
            .mass
            .iter()
            .map(|&x| 1.0 / (2.0 * if x > 0.0 { x } else { mean }))
            .collect();
        let mut bank = QuadraticBank::default();
        let mut segments = Vec::with_capacity(system.constraints.len());
        system.for_each_constraint(|row, c| {
            let packed = if let Some(f) = c.quadratic_functions() {
                Packed::Rows(bank.push(f))
            } else if let Some(p) = c.product_form() {
                let a = bank.push(std::slice::from_ref(p.a));
                bank.push(std::slice::from_ref(p.b));
                Packed::Product { theta: p.theta, a }
            } else {
                Packed::No
            };
            segments.push(Segment {
                row,
                rows: c.rows(),
                packed,
                eliminated: false,
            });
        });
        let reduction = settings
            .reduce
            .then(|| Reduction::new(system, |k| segments[k].row, &residual_scale))
            .flatten();
        for k in reduction.iter().flat_map(|r| r.eliminated()) {
            segments[k].eliminated = true;
        }
        let eliminated = eliminated_runs(&segments);
        let size = reduction.as_ref().map_or(n + m, |r| r.unknowns());
        // Torque limits and redundant drives solve the full step from the full guesses.
        let plain = system.servo_count() == system.actuators.len()
            && system.actuators.iter().all(|a| !a.is_limited());
        let reads = (reduction.as_ref().filter(|_| plain))
            .map(|r| r.guess_reads(n, system.constraint_count()));
        let mean_residual_scale = residual_scale.iter().sum::<f64>() / n.max(1) as f64;
        Self {
            system,
            settings,
            mean_residual_scale,
            bank,
            segments,
            eliminated,
            solver: Box::new(FaerDenseLu),
            residual_scale,
            matrix: DenseMatrix::zeros(0, 0),
            newton: Some(newton_matrix(size, settings.solver)),
            factored_dt: None,
            anderson: Anderson::default(),
            constraints: system.constraint_count(),
            servo_rows: system.servo_count(),
            reduction,
            frame: None,
            reads,
            work: Work::default(),
            spare: Vec::new(),
        }
    }

    /// Where a caller hands back the vectors of states it is done with: the next solutions
    /// take their storage from them (a fresh allocation per vector costs about 2 % of a step
    /// on the bench chain).
    pub fn spare(&mut self) -> &mut Vec<Vec<f64>> {
        &mut self.spare
    }

    /// The entries of the guesses of q_{n+1} and λ̄ that [`BemStepper::step`] reads, if it
    /// reads fewer than all ([`Reduction::guess_reads`]); the others may be anything.
    pub fn guess_reads(&self) -> Option<(&Entries, &Entries)> {
        self.reads.as_ref().map(|(q, l)| (q, l))
    }

    /// Whether factorisations are kept across steps as chord matrices.
    pub fn reuses_across_steps(&self) -> bool {
        self.settings.reuse_across_steps
            && self.newton.as_ref().is_some_and(|n| n.reuse_across_steps())
    }

    /// Number of unknowns [q_{n+1}, λ̄, μ].
    pub fn unknowns(&self) -> usize {
        let s = self.system;
        s.dim() + self.constraints + s.actuators.len()
    }

    /// r(x) of the step for x = [q_{n+1}, λ̄, μ].
    pub fn residual(&self, start: &StepStart, x: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; x.len()];
        self.residual_into(start, x, &mut r);
        r
    }

    /// r(x) written into `r` (every entry is overwritten), so that the Newton iteration
    /// reuses its buffers: on long chains fresh residual vectors cost page faults.
    pub fn residual_into(&self, start: &StepStart, x: &[f64], r: &mut [f64]) {
        self.residual_parts(start, x, r, (false, None));
    }

    /// r(x) into `r`; with `reduced`, the eliminated constraints' rows are left as they are
    /// and their forces out, and with `dq` the inertia terms take q_{n+1} − q_n from it.
    fn residual_parts(
        &self,
        start: &StepStart,
        x: &[f64],
        r: &mut [f64],
        (reduced, dq): (bool, Option<&[f64]>),
    ) {
        let sys = self.system;
        let n = sys.dim();
        let m = self.constraints;
        let (q0, v0, dt) = (start.q, start.v, start.dt);
        let (q1, rest) = x.split_at(n);
        let (lambda, mu) = rest.split_at(m);
        let t_mid = start.t + 0.5 * dt;
        let (rq, rest) = r.split_at_mut(n);
        let (rc, rs) = rest.split_at_mut(m);
        match dq {
            Some(dq) => {
                // The reduced step's inertia with 2/Δt² as one factor (no division per row).
                let inertia = 2.0 / (dt * dt);
                for i in 0..n {
                    rq[i] = inertia * sys.mass[i] * (dq[i] - dt * v0[i]);
                }
            }
            None => {
                for i in 0..n {
                    rq[i] = 2.0 * sys.mass[i] * (q1[i] - q0[i] - dt * v0[i]) / (dt * dt);
                }
            }
        }
        for p in &sys.potentials {
            p.add_discrete_gradient(q0, q1, rq);
        }
        if !(sys.dissipators.is_empty() && sys.inputs.is_empty() && sys.actuators.is_empty()) {
            let mut loads = vec![0.0; n];
            for d in &sys.dissipators {
                d.add_force(q0, q1, dt, &mut loads);
            }
            for f in &sys.inputs {
                f.add_force(t_mid, q0, q1, &mut loads);
            }
            for (a, &u) in sys.actuators.iter().zip(mu) {
                loads[a.coordinate] += u;
            }
            rq.iter_mut().zip(&loads).for_each(|(r, l)| *r -= l);
        }
        if !rs.is_empty() {
            // With more actuators than servo equations the rows past the servo equations are
            // unused (zero): the redundant step chooses the torques ([`BemStepper::redundant_step`]).
            let (servo, spare) = rs.split_at_mut(self.servo_rows);
            servo.copy_from_slice(&sys.servo_values(q1, start.t + dt));
            spare.fill(0.0);
        }
        for (c, segment) in sys.constraints.iter().zip(&self.segments) {
            if reduced && segment.eliminated {
                continue;
            }
            let rows = segment.row..segment.row + segment.rows;
            match segment.packed {
                Packed::Rows(first) => self.bank.values_and_add_mid_gradients(
                    first,
                    q0,
                    q1,
                    &lambda[rows.clone()],
                    &mut rc[rows],
                    rq,
                ),
                Packed::Product { theta, a } => {
                    let bank = &self.bank;
                    rc[segment.row] = product_step_residual(
                        theta,
                        q0,
                        q1,
                        lambda[segment.row],
                        rq,
                        |w, out| bank.values_and_add_mid_gradient(a, q0, q1, w, out),
                        |w, out| bank.values_and_add_mid_gradient(a + 1, q0, q1, w, out),
                    );
                }
                Packed::No => c.add_step_residual(q0, q1, &lambda[rows.clone()], rq, &mut rc[rows]),
            }
        }
    }

    /// The Newton matrix ∂r/∂x at x.
    pub fn assemble_matrix(&self, start: &StepStart, x: &[f64], a: &mut DenseMatrix) {
        a.clear();
        self.assemble_into(start, x, a);
    }

    /// Adds the entries of ∂r/∂x at x to `a`; every call emits the same entries in the same
    /// order (the sparse factorisation relies on it).
    pub fn assemble_into(&self, start: &StepStart, x: &[f64], a: &mut dyn Sink) {
        self.assemble_parts(start, x, a, false);
    }

    /// The entries of ∂r/∂x at x; with `reduced`, the eliminated constraints' rows and
    /// columns are left out.
    fn assemble_parts(&self, start: &StepStart, x: &[f64], a: &mut dyn Sink, reduced: bool) {
        let sys = self.system;
        let n = sys.dim();
        let m = self.constraints;
        let (q0, dt) = (start.q, start.dt);
        let (q1, rest) = x.split_at(n);
        let lambda = &rest[..m];
        let t_mid = start.t + 0.5 * dt;
        a.add_diagonal(&sys.mass, 2.0 / (dt * dt));
        for p in &sys.potentials {
            p.add_discrete_gradient_derivative(q0, q1, a);
        }
        let mut negated = Negate { inner: a };
        for d in &sys.dissipators {
            d.add_force_derivative(q0, q1, dt, &mut negated);
        }
        for f in &sys.inputs {
            f.add_force_derivative(t_mid, q0, q1, &mut negated);
        }
        for (c, segment) in sys.constraints.iter().zip(&self.segments) {
            let row = segment.row;
            if reduced && segment.eliminated {
                continue;
            }
            let l = &lambda[row..row + segment.rows];
            if let Packed::Rows(first) = segment.packed {
                // The packed terms, as the constraint's own methods give them (G(q_n, q_{n+1})
                // = G(q_{n+1/2}), ∂(Gᵀλ)/∂q_{n+1} = ½ Σ λ_k ∇²Φ_k), from one array.
                let functions = (first, segment.rows);
                self.bank.add_hessians(first, (l, 0.5), a);
                self.bank
                    .add_gradient_cols(functions, &Mid(q0, q1), n + row, a);
                self.bank.add_gradient_rows(functions, q1, n + row, a);
                continue;
            }
            c.discrete_jacobian_transpose_derivative(q0, q1, l, a);
            c.discrete_jacobian(
                q0,
                q1,
                &mut Transposed {
                    inner: a,
                    row: 0,
                    col: n + row,
                },
            );
            c.jacobian(
                q1,
                &mut Offset {
                    inner: a,
                    row: n + row,
                    col: 0,
                },
            );
        }
        for (j, act) in sys.actuators.iter().enumerate() {
            a.add(act.coordinate, n + m + j, -1.0);
        }
        sys.add_servo_jacobian(q1, start.t + dt, n + m, a);
    }

    /// The scaled residual norm used for convergence.
    pub fn scaled_norm(&self, start: &StepStart, r: &[f64]) -> f64 {
        scaled_norm(start, r, &self.residual_scale)
    }

    /// The reduced unknowns' map, if the Newton iteration runs on them.
    pub fn reduction(&self) -> Option<&Reduction> {
        self.reduction.as_ref()
    }

    /// The residual of the Newton iteration's unknowns `x` into `r`: the full r(x), or with a
    /// reduction ([`BemStepper::reduction`]) the reduced residual at the reduced point `x`,
    /// `frame` holding its full unknowns and residual.
    pub fn iteration_residual(
        &self,
        start: &StepStart,
        x: &[f64],
        r: &mut [f64],
        frame: &mut Option<Frame>,
    ) {
        match (&self.reduction, frame) {
            (Some(red), Some(f)) => {
                red.expand(start.q, x, f);
                self.residual_parts(start, &f.x, &mut f.r, (true, Some(&f.dq)));
                red.project(f, r);
                red.evaluated(x, f);
            }
            _ => self.residual_into(start, x, r),
        }
    }

    /// The scaled norm of an iteration's residual.
    fn iteration_norm(&self, start: &StepStart, r: &[f64]) -> f64 {
        match &self.reduction {
            Some(red) => scaled_norm(start, r, red.residual_scale()),
            None => self.scaled_norm(start, r),
        }
    }

    /// max(1, |q_{n+1}|∞) at the iteration's point `x` (the coordinates its first `n`
    /// unknowns, or with a reduction those of its frame, which is at `x`).
    fn iteration_level(&self, x: &[f64], n: usize, frame: &Option<Frame>) -> f64 {
        let q = match (&self.reduction, frame) {
            (Some(_), Some(f)) => &f.x[..self.system.dim()],
            _ => &x[..n],
        };
        max_abs_from(1.0, q)
    }

    /// The Newton matrix of the iteration's unknowns `x` into `sink`: ∂r/∂x, or with a
    /// reduction its Newton matrix at the reduced point `x` (`frame` as for
    /// [`BemStepper::iteration_residual`]).
    pub fn iteration_matrix(
        &self,
        start: &StepStart,
        x: &[f64],
        frame: &mut Option<Frame>,
        sink: &mut dyn Sink,
    ) {
        let Some(red) = &self.reduction else {
            return self.assemble_into(start, x, sink);
        };
        // The curvature needs the residual at x (the iteration has it, being at x).
        let f = self.frame_at(start, x, red, frame);
        red.matrix_weights(f);
        self.assemble_parts(start, &f.x, &mut red.sink(f, sink), true);
        red.add_curvature(f, sink);
    }

    /// The converged step from the iteration's unknowns `x` and residual `r` (its vectors'
    /// storage from `spare`).
    fn converged(
        &self,
        start: &StepStart,
        (x, r): (&[f64], &[f64]),
        frame: &mut Option<Frame>,
        (counts, norm): ((usize, usize), f64),
        spare: &mut Vec<Vec<f64>>,
    ) -> StepSolution {
        let sizes = (self.system.dim(), self.constraints);
        let free = vec![false; self.system.actuators.len()];
        let Some(red) = &self.reduction else {
            let (x, r) = ((x, None), (norm, r));
            return StepSolution::from_unknowns(spare, start, x, sizes, free, counts, r);
        };
        let f = self.frame_at(start, x, red, frame);
        let bank = &self.bank;
        red.close_angles(start.q, f, |k, q1| match self.segments[k].packed {
            Packed::Product { a, .. } => {
                let mut ab = [0.0; 2];
                bank.values_into(a, q1, &mut ab);
                (ab[0], ab[1])
            }
            _ => unreachable!("a left-out angle is packed as a product"),
        });
        // Without entry-wise reads (torque limits, redundant drives) the full step follows and
        // reads every multiplier.
        if self.settings.multipliers || self.reads.is_none() {
            red.recover_multipliers(f);
        } else {
            red.forget_multipliers(f);
        }
        self.eliminated_values(f);
        let unknowns = (&f.x[..], Some(&f.dq[..]));
        StepSolution::from_unknowns(spare, start, unknowns, sizes, free, counts, (norm, &f.r))
    }

    /// The frame holding the full unknowns and residual at the reduced point `x`, evaluated
    /// there if it is not (the iteration's frame always is, its last residual being at x).
    fn frame_at<'f>(
        &self,
        start: &StepStart,
        x: &[f64],
        red: &Reduction,
        frame: &'f mut Option<Frame>,
    ) -> &'f mut Frame {
        if !frame.as_ref().is_some_and(|f| red.holds(x, f)) {
            let mut scratch = vec![0.0; x.len()];
            self.iteration_residual(start, x, &mut scratch, frame);
        }
        frame.as_mut().expect("a reduced step has a frame")
    }

    /// Φ(q_{n+1}) of the eliminated constraints into their rows of the frame's residual, from
    /// the packed bank where they are there (a left-out angle's row is set where it is closed,
    /// [`Reduction::close_angles`]).
    fn eliminated_values(&self, f: &mut Frame) {
        let n = self.system.dim();
        let (q1, r) = (&f.x[..n], &mut f.r[n..]);
        let (runs, others) = &self.eliminated;
        for &[first, count, row] in runs {
            self.bank.values_into(first, q1, &mut r[row..row + count]);
        }
        for &k in others {
            let s = &self.segments[k];
            self.system.constraints[k].value(q1, &mut r[s.row..s.row + s.rows]);
        }
    }

    /// Solves one step from the guesses for q_{n+1}, λ̄ and μ. With torque limits, the
    /// unconstrained step is tried first and kept when its torques are within the limits;
    /// otherwise the limited step ([`BemStepper::limited_step`]) is solved.
    pub fn step(
        &mut self,
        start: &StepStart,
        q_guess: &[f64],
        lambda_guess: &[f64],
        mu_guess: &[f64],
    ) -> Result<StepSolution, StepError> {
        if self.servo_rows < self.system.actuators.len() {
            return self.redundant_step(start, q_guess, lambda_guess, mu_guess);
        }
        let limited = self.system.actuators.iter().any(|a| a.is_limited());
        let free = self.newton_step(start, q_guess, lambda_guess, mu_guess);
        if !limited {
            return free;
        }
        let within = |s: &StepSolution| {
            self.system.actuators.iter().zip(&s.mu).all(|(a, &u)| {
                let c = a.coordinate;
                let [lo, hi] = a.bounds_at((s.q[c] - start.q[c]) / start.dt);
                u >= lo && u <= hi
            })
        };
        match free {
            Ok(s) if within(&s) => Ok(s),
            Ok(s) => self.limited_step(start, &s.q, &s.lambda, &s.mu),
            Err(_) => self.limited_step(start, q_guess, lambda_guess, mu_guess),
        }
    }

    /// The Newton direction A⁻¹ r at `x` into `dx`: the kept factorisation, or a fresh one
    /// when `refactor` (or when the kept one no longer solves); `false` if neither solves.
    /// `state` is (factored, factorisations, last_fresh), updated.
    fn newton_direction(
        &mut self,
        start: &StepStart,
        (x, r, frame, dx): (&[f64], &[f64], &mut Option<Frame>, &mut Vec<f64>),
        refactor: bool,
        (factored, factorisations, last_fresh): (&mut bool, &mut usize, &mut bool),
    ) -> bool {
        let mut newton = self.newton.take().expect("the Newton matrix is put back");
        if refactor {
            *factored = newton.factor(&mut |sink| self.iteration_matrix(start, x, frame, sink));
            *factorisations += 1;
        }
        let mut solved = *factored && newton.solve_into(r, dx);
        if !solved && !refactor {
            // A kept factorisation that no longer solves: factorise afresh once.
            *factored = newton.factor(&mut |sink| self.iteration_matrix(start, x, frame, sink));
            *factorisations += 1;
            *last_fresh = true;
            solved = *factored && newton.solve_into(r, dx);
        }
        self.newton = Some(newton);
        self.factored_dt = factored.then_some(start.dt);
        solved
    }

    /// The trial point x − s·dx into `trial` (its residual into `rt`), s halved from 1 while
    /// it does not reduce the residual (steep friction laws make plain Newton overshoot);
    /// near round-off the full step is taken, and an accelerated step that does not reduce
    /// the residual is replaced by the chord step. Returns the trial's scaled norm.
    fn newton_line_search(
        &self,
        start: &StepStart,
        (x, dx): (&[f64], &mut [f64]),
        (trial, rt, frame): (&mut [f64], &mut [f64], &mut Option<Frame>),
        (norm, level): (f64, f64),
        accelerated: &mut bool,
    ) -> f64 {
        let mut step = 1.0;
        loop {
            trial
                .iter_mut()
                .zip(x)
                .zip(dx.iter())
                .for_each(|((t, xi), d)| *t = xi - step * d);
            self.iteration_residual(start, trial, rt, frame);
            let nt = self.iteration_norm(start, rt);
            let settled = norm <= self.settings.stagnation_tolerance * level;
            if nt >= norm && *accelerated {
                // The accelerated step does not reduce the residual: the chord step.
                dx.copy_from_slice(self.anderson.chord_step());
                *accelerated = false;
                continue;
            }
            if nt < norm || settled || step < 1e-4 {
                return nt;
            }
            step *= 0.5;
        }
    }

    /// Whether the iteration stops at the scaled residual `norm` (`previous` that of the
    /// iteration before, `last_fresh` whether its matrix was fresh) at the level max(1, |q|∞):
    /// converged below the tolerance, or stagnated at round-off.
    fn stops(&self, norm: f64, previous: f64, last_fresh: bool, level: f64) -> bool {
        // Stagnation means round-off only after a step with a fresh matrix: a chord step that
        // contracts slowly is followed by a full Newton step instead.
        let stagnated = last_fresh
            && norm <= self.settings.stagnation_tolerance * level
            && norm > 0.1 * previous;
        // Below the tolerance an iteration goes on to a tenth of it (or 2ε) unless it stalls
        // there at round-off: the residual left does work r·Δq in the energy balance, and a
        // chord iteration converges linearly.
        let tolerance = self.settings.tolerance * level;
        let floor = (0.1 * self.settings.tolerance).max(2.0 * f64::EPSILON) * level;
        let converged = norm <= tolerance && (norm <= floor || norm > 0.1 * previous);
        converged || stagnated
    }

    /// Newton's method on the step equations from the guesses for q_{n+1}, λ̄ and μ.
    pub fn newton_step(
        &mut self,
        start: &StepStart,
        q_guess: &[f64],
        lambda_guess: &[f64],
        mu_guess: &[f64],
    ) -> Result<StepSolution, StepError> {
        // The iteration's unknowns: the full ones, or the reduced ones and their frame (kept
        // from step to step: on long chains its full-length vectors are most of a step's
        // memory traffic).
        let guesses = [q_guess, lambda_guess, mu_guess];
        let mut frame = self.frame.take();
        let mut x = std::mem::take(&mut self.work.unknowns);
        let n = match &self.reduction {
            Some(red) => {
                red.start_into(start.q, guesses, &mut frame, &mut x);
                red.coordinates()
            }
            None => {
                x.clear();
                guesses.iter().for_each(|g| x.extend_from_slice(g));
                self.system.dim()
            }
        };
        let result = self.newton_iteration(start, x, n, &mut frame);
        self.frame = frame;
        result
    }

    /// Newton's method on the step equations from the iteration's unknowns `x` (the first `n`
    /// of them coordinates) and their frame.
    fn newton_iteration(
        &mut self,
        start: &StepStart,
        mut x: Vec<f64>,
        n: usize,
        frame: &mut Option<Frame>,
    ) -> Result<StepSolution, StepError> {
        let fail = |iterations, residual, reason: &str| {
            StepError::at(start, iterations, residual, reason.to_string())
        };
        if self.servo_rows != self.system.actuators.len() {
            return Err(fail(
                0,
                f64::NAN,
                "the number of actuators differs from the number of servo equations",
            ));
        }
        // The unknowns `x` come in from the caller, taken out of the work vectors.
        let Work {
            residual: mut r,
            mut trial,
            trial_residual: mut rt,
            direction: mut dx,
            ..
        } = std::mem::take(&mut self.work);
        let mut spare = std::mem::take(&mut self.spare);
        for v in [&mut r, &mut trial, &mut rt] {
            v.clear();
            v.resize(x.len(), 0.0);
        }
        let result = 'newton: {
            self.iteration_residual(start, &x, &mut r, frame);
            let mut norm = self.iteration_norm(start, &r);
            // The trial point of the line search and its residual.
            trial.copy_from_slice(&x);
            rt.copy_from_slice(&r);
            let mut previous = f64::INFINITY;
            // The factorisation of the previous step serves as the chord matrix of the first
            // iteration: between steps the matrix changes by O(Δt).
            let reuse = self.reuses_across_steps();
            // A chord iteration must contract the residual tenfold, or the matrix is assembled
            // and factorised afresh (the sparse refactorisation on fixed pivots costs about three
            // solves, so a slower chord is not worth keeping).
            let chord_contraction = 0.1;
            let mut factored = reuse && self.factored_dt == Some(start.dt);
            let mut factorisations = 0usize;
            let mut last_fresh = false;
            self.anderson.reset();
            // Whether the last iteration tried an accelerated step (the line search replaces one
            // that does not reduce the residual by the chord step).
            let mut acceleration_tried = false;
            // Multipliers weighted into coordinate units like the momentum rows.
            let multiplier_weight = self.mean_residual_scale * start.dt * start.dt;
            for iteration in 0..=self.settings.max_iterations {
                if !norm.is_finite() {
                    break 'newton Err(fail(iteration, norm, "non-finite residual"));
                }
                let level = self.iteration_level(&x, n, frame);
                if self.stops(norm, previous, last_fresh, level) {
                    let counts = (iteration, factorisations);
                    let at = (&x[..], &r[..]);
                    break 'newton Ok(self.converged(start, at, frame, (counts, norm), &mut spare));
                }
                if iteration == self.settings.max_iterations {
                    break;
                }
                // Chord iterations: the factorisation of the first iteration is reused while it
                // still contracts the residual by `chord_contraction` per iteration; otherwise the
                // matrix is assembled and factorised anew (full Newton). A chord iteration that
                // contracts poorly gets one accelerated step first, where two chord steps of this
                // matrix are at hand: it usually mends the few stale directions for the price of
                // an iteration.
                let refactor = !factored
                    || (norm > chord_contraction * previous
                        && (acceleration_tried || !self.anderson.ready()));
                last_fresh = refactor;
                let solved = self.newton_direction(
                    start,
                    (&x, &r, frame, &mut dx),
                    refactor,
                    (&mut factored, &mut factorisations, &mut last_fresh),
                );
                if !solved {
                    break 'newton Err(fail(iteration, norm, "singular Newton matrix"));
                }
                // Chord steps of one matrix are combined (Anderson); a fresh matrix starts anew.
                if last_fresh {
                    self.anderson.reset();
                }
                let mut accelerated = self.anderson.push(&x, &mut dx, n, multiplier_weight);
                acceleration_tried = accelerated;
                // Full Newton step, halved while it does not reduce the residual (steep friction
                // laws make plain Newton overshoot); near round-off the full step is taken.
                let nt = self.newton_line_search(
                    start,
                    (&x, &mut dx),
                    (&mut trial, &mut rt, frame),
                    (norm, level),
                    &mut accelerated,
                );
                previous = norm;
                std::mem::swap(&mut x, &mut trial);
                std::mem::swap(&mut r, &mut rt);
                norm = nt;
            }
            Err(fail(self.settings.max_iterations, norm, "no convergence"))
        };
        self.work = Work {
            residual: r,
            trial,
            trial_residual: rt,
            unknowns: x,
            direction: dx,
        };
        self.spare = spare;
        result
    }
}

/// Adds −value.
struct Negate<'a> {
    inner: &'a mut dyn Sink,
}

impl Sink for Negate<'_> {
    fn add(&mut self, row: usize, col: usize, value: f64) {
        self.inner.add(row, col, -value);
    }
}

/// The scaled residual norm: the momentum rows r[..scale.len()] as coordinate errors
/// Δt² scale_i r_i, the other rows as they are.
fn scaled_norm(start: &StepStart, r: &[f64], scale: &[f64]) -> f64 {
    let n = scale.len();
    let dt2 = start.dt * start.dt;
    let momentum = r[..n].iter().zip(scale).map(|(x, s)| (x * s * dt2).abs());
    let constraints = r[n..].iter().map(|x| x.abs());
    momentum.chain(constraints).fold(0.0, f64::max)
}
