//! A tracking drive: the feed-forward torque of a reference run plus a PD law on the error
//! of the actuated coordinate against the reference's, evaluated at the step's mid-point,
//! clipped to the actuator's limits:
//!
//!   τ_n = clip(τ_ff,n + k_p (Θ^ref_{n+1/2} − Θ_{n+1/2}) + k_d (ΔΘ^ref_n − ΔΘ_n)/Δt),
//!
//! with Θ_{n+1/2} = (Θ_n + Θ_{n+1})/2. Over a step it is an input like any prescribed torque:
//! its work τ_n (Θ_{n+1} − Θ_n) enters the energy balance as input work, so the balance
//! closes at round-off. It depends on Θ_{n+1}, implicitly (the mid-point rule on a PD law
//! is stable for any gains), and the step's Newton matrix gets its derivative.

use crate::math::linalg::Sink;
use crate::model::Input;

/// The tracking drive of one actuated coordinate over a time grid.
#[derive(Debug, Clone)]
pub struct TrackingDrive {
    /// The actuator's name.
    pub name: String,
    /// The coordinate it drives.
    pub coordinate: usize,
    /// t_0 and Δt of the grid.
    pub grid: (f64, f64),
    /// τ_ff of every step (the reference run's torque).
    pub feedforward: Vec<f64>,
    /// Θ^ref at every state of the grid.
    pub reference: Vec<f64>,
    /// k_p [N m/rad or N/m] and k_d [N m s/rad or N s/m].
    pub gains: (f64, f64),
    /// The actuator's limits [lo, hi].
    pub limit: Option<[f64; 2]>,
}

impl TrackingDrive {
    /// The step whose mid-point is `t_mid`.
    fn step(&self, t_mid: f64) -> usize {
        let (t0, dt) = self.grid;
        let n = ((t_mid - t0) / dt).floor().max(0.0) as usize;
        n.min(self.feedforward.len().saturating_sub(1))
    }

    /// The feedback torque of step n from Θ_n and Θ_{n+1}.
    pub fn feedback(&self, n: usize, theta0: f64, theta1: f64) -> f64 {
        let r = &self.reference;
        let (r0, r1) = (r[n.min(r.len() - 1)], r[(n + 1).min(r.len() - 1)]);
        let (kp, kd) = self.gains;
        let dt = self.grid.1;
        kp * (0.5 * (r0 + r1) - 0.5 * (theta0 + theta1)) + kd * ((r1 - r0) - (theta1 - theta0)) / dt
    }

    /// Feed-forward, feedback and the applied (clipped) torque of step n, and whether the
    /// clip bites.
    pub fn split(&self, n: usize, theta0: f64, theta1: f64) -> (f64, f64, f64, bool) {
        let ff = self.feedforward.get(n).copied().unwrap_or(0.0);
        let fb = self.feedback(n, theta0, theta1);
        let sum = ff + fb;
        let applied = self.limit.map_or(sum, |[lo, hi]| sum.clamp(lo, hi));
        (ff, fb, applied, applied != sum)
    }
}

impl Input for TrackingDrive {
    fn name(&self) -> &str {
        &self.name
    }

    fn coordinates(&self) -> Option<Vec<usize>> {
        Some(vec![self.coordinate])
    }

    fn add_force(&self, t_mid: f64, q0: &[f64], q1: &[f64], out: &mut [f64]) {
        let c = self.coordinate;
        out[c] += self.split(self.step(t_mid), q0[c], q1[c]).2;
    }

    fn add_force_derivative(&self, t_mid: f64, q0: &[f64], q1: &[f64], sink: &mut dyn Sink) {
        let c = self.coordinate;
        let clipped = self.split(self.step(t_mid), q0[c], q1[c]).3;
        let (kp, kd) = self.gains;
        // Added also where the clip bites (as 0), so that a sparse pattern taken from the
        // first assembly has the entry.
        let slope = if clipped {
            0.0
        } else {
            -0.5 * kp - kd / self.grid.1
        };
        sink.add(c, c, slope);
    }
}

/// The accelerations a of all coordinates under a unit load on each of `coordinates` at q,
/// velocity terms left out: [M Gᵀ; G 0] [a; λ] = [e_c; 0], one column per load (n × k).
/// `None` when the matrix is singular.
pub fn load_response(
    sys: &crate::model::System,
    q: &[f64],
    coordinates: &[usize],
) -> Option<crate::math::linalg::DenseMatrix> {
    use crate::math::linalg::{DenseMatrix, FaerDenseLu, LinearSolver, Transposed};
    let (n, m) = (sys.dim(), sys.constraint_count());
    let mut a = DenseMatrix::zeros(n + m, n + m);
    for (i, &mass) in sys.mass.iter().enumerate() {
        a.add(i, i, mass);
    }
    sys.add_jacobian(q, n, 0, &mut a);
    sys.add_jacobian(
        q,
        0,
        0,
        &mut Transposed {
            inner: &mut a,
            row: 0,
            col: n,
        },
    );
    let mut b = DenseMatrix::zeros(n + m, coordinates.len());
    for (j, &c) in coordinates.iter().enumerate() {
        b.add(c, j, 1.0);
    }
    let x = FaerDenseLu.solve_columns(&a, &b)?;
    let mut out = DenseMatrix::zeros(n, coordinates.len());
    for j in 0..coordinates.len() {
        for i in 0..n {
            out.add(i, j, x.get(i, j));
        }
    }
    Some(out)
}

/// Output-space tracking: the reference run's torques plus a PD law on the servo outputs'
/// errors Φ_C = y(q) − s(t), mapped to the actuators through the output's response to them,
///
///   τ_n = clip(τ_ff,n − A_n⁻¹ [k_p (Φ_C,n + Φ_C,n+1)/2 + k_d (Φ_C,n+1 − Φ_C,n)/Δt]),
///
/// with A_n = C(q_n) a(q_n) the output accelerations per unit actuator load at the step's
/// start (k_p = ω², k_d = 2 ζ ω: each output error then obeys ë + 2ζω ė + ω² e ≈ 0). It
/// holds the servo points on their paths where the joint-space law cannot (a passive joint
/// that drifts).
pub struct OutputTracking {
    /// The actuators' names.
    pub names: Vec<String>,
    /// The actuators' coordinates.
    pub coordinates: Vec<usize>,
    /// A copy of the plant's model (its constraints and mass, no inputs): A_n comes from it.
    pub model: crate::model::System,
    /// The servo outputs (as many equations as actuators).
    pub servos: Vec<Box<dyn crate::model::servo::Servo>>,
    /// t_0 and Δt of the grid.
    pub grid: (f64, f64),
    /// τ_ff of every actuator at every step, `[actuator][step]`.
    pub feedforward: Vec<Vec<f64>>,
    /// k_p \[1/s²\] and k_d \[1/s\].
    pub gains: (f64, f64),
    /// The actuators' limits.
    pub limits: Vec<Option<[f64; 2]>>,
    /// A_n⁻¹ of the step last asked for (step, row-major k × k).
    cache: std::sync::Mutex<Option<(usize, Vec<f64>)>>,
}

impl OutputTracking {
    /// The drive; the caches start empty.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        names: Vec<String>,
        coordinates: Vec<usize>,
        model: crate::model::System,
        servos: Vec<Box<dyn crate::model::servo::Servo>>,
        grid: (f64, f64),
        feedforward: Vec<Vec<f64>>,
        gains: (f64, f64),
        limits: Vec<Option<[f64; 2]>>,
    ) -> Self {
        Self {
            names,
            coordinates,
            model,
            servos,
            grid,
            feedforward,
            gains,
            limits,
            cache: std::sync::Mutex::new(None),
        }
    }

    fn step(&self, t_mid: f64) -> usize {
        let (t0, dt) = self.grid;
        let steps = self.feedforward.first().map_or(1, Vec::len);
        (((t_mid - t0) / dt).floor().max(0.0) as usize).min(steps.saturating_sub(1))
    }

    /// Φ_C of all servos at (q, t), stacked.
    fn errors(&self, q: &[f64], t: f64) -> Vec<f64> {
        let mut out = Vec::new();
        for s in &self.servos {
            let mut v = vec![0.0; s.rows()];
            s.value(q, t, &mut v);
            out.extend(v);
        }
        out
    }

    /// C(q, t), stacked (rows × dim).
    fn output_jacobian(&self, q: &[f64], t: f64) -> crate::math::linalg::DenseMatrix {
        let rows: usize = self.servos.iter().map(|s| s.rows()).sum();
        let mut c = crate::math::linalg::DenseMatrix::zeros(rows, q.len());
        let mut row0 = 0;
        for s in &self.servos {
            s.jacobian(
                q,
                t,
                &mut crate::math::linalg::Offset {
                    inner: &mut c,
                    row: row0,
                    col: 0,
                },
            );
            row0 += s.rows();
        }
        c
    }

    /// A_n⁻¹ at the step's start state (row-major), cached per step; `None` if singular.
    fn gain_matrix(&self, n: usize, q0: &[f64]) -> Option<Vec<f64>> {
        use crate::math::linalg::{DenseMatrix, FaerDenseLu, LinearSolver};
        if let Ok(guard) = self.cache.lock()
            && let Some((m, inv)) = guard.as_ref()
            && *m == n
        {
            return Some(inv.clone());
        }
        let k = self.coordinates.len();
        let t = self.grid.0 + n as f64 * self.grid.1;
        let response = load_response(&self.model, q0, &self.coordinates)?;
        let c = self.output_jacobian(q0, t);
        let mut a = DenseMatrix::zeros(k, k);
        for i in 0..k {
            for j in 0..k {
                let v: f64 = (0..q0.len())
                    .map(|l| c.get(i, l) * response.get(l, j))
                    .sum();
                a.add(i, j, v);
            }
        }
        let mut eye = DenseMatrix::zeros(k, k);
        (0..k).for_each(|i| eye.add(i, i, 1.0));
        let inv = FaerDenseLu.solve_columns(&a, &eye)?;
        let row_major: Vec<f64> = (0..k * k).map(|x| inv.get(x / k, x % k)).collect();
        if let Ok(mut guard) = self.cache.lock() {
            *guard = Some((n, row_major.clone()));
        }
        Some(row_major)
    }

    /// Feed-forward, feedback, applied torque and clip of every actuator in step n.
    pub fn split(&self, n: usize, q0: &[f64], q1: &[f64]) -> Vec<(f64, f64, f64, bool)> {
        let (t0, dt) = (self.grid.0 + n as f64 * self.grid.1, self.grid.1);
        let (e0, e1) = (self.errors(q0, t0), self.errors(q1, t0 + dt));
        let (kp, kd) = self.gains;
        let v: Vec<f64> = e0
            .iter()
            .zip(&e1)
            .map(|(a, b)| -(kp * 0.5 * (a + b) + kd * (b - a) / dt))
            .collect();
        let k = self.coordinates.len();
        let inv = self.gain_matrix(n, q0).unwrap_or_else(|| vec![0.0; k * k]);
        (0..k)
            .map(|j| {
                let ff = self.feedforward[j].get(n).copied().unwrap_or(0.0);
                let fb: f64 = (0..k)
                    .map(|i| inv[j * k + i] * v.get(i).copied().unwrap_or(0.0))
                    .sum();
                let sum = ff + fb;
                let applied = self.limits[j].map_or(sum, |[lo, hi]| sum.clamp(lo, hi));
                (ff, fb, applied, applied != sum)
            })
            .collect()
    }
}

impl Input for OutputTracking {
    fn name(&self) -> &str {
        "output tracking"
    }

    fn add_force(&self, t_mid: f64, q0: &[f64], q1: &[f64], out: &mut [f64]) {
        for (s, &c) in self
            .split(self.step(t_mid), q0, q1)
            .iter()
            .zip(&self.coordinates)
        {
            out[c] += s.2;
        }
    }

    /// ∂τ/∂q_{n+1} = −A_n⁻¹ (k_p/2 + k_d/Δt) C(q_{n+1}) on the unclipped actuators (entries
    /// added also where zero, for a fixed sparse pattern).
    fn add_force_derivative(&self, t_mid: f64, q0: &[f64], q1: &[f64], sink: &mut dyn Sink) {
        let n = self.step(t_mid);
        let split = self.split(n, q0, q1);
        let k = self.coordinates.len();
        let inv = self.gain_matrix(n, q0).unwrap_or_else(|| vec![0.0; k * k]);
        let (kp, kd) = self.gains;
        let factor = 0.5 * kp + kd / self.grid.1;
        let c = self.output_jacobian(q1, self.grid.0 + (n + 1) as f64 * self.grid.1);
        for (j, &cj) in self.coordinates.iter().enumerate() {
            let live = if split[j].3 { 0.0 } else { 1.0 };
            for l in 0..q1.len() {
                if (0..k).any(|i| c.get(i, l) != 0.0) {
                    let v: f64 = (0..k).map(|i| inv[j * k + i] * c.get(i, l)).sum();
                    sink.add(cj, l, -live * factor * v);
                }
            }
        }
    }
}
