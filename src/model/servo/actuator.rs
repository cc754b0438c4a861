//! Actuators (paper eq. 44: generalised forces Bᵀ μ on chosen coordinates) and their drives:
//! gear ratio, torque limits and the motor's torque-speed envelope.

/// A motor's torque-speed envelope at the joint: the largest |μ| available at the joint speed
/// |ω|, linear between the points (|ω|_i, μ_i) and the last value held beyond the last point.
/// A DC motor's line (stall torque τ_s, no-load speed ω_0, gear r) is the two points
/// (0, r τ_s), (ω_0 / r, 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// Joint speeds |ω|_i, rising from 0 (rad/s or m/s).
    pub speed: Vec<f64>,
    /// The largest joint torque μ_i ≥ 0 at each speed (N m or N).
    pub torque: Vec<f64>,
}

impl Envelope {
    /// The available torque b(ω) and its derivative db/dω at the signed speed ω (one-sided
    /// at the points: the segment ω lies in, the upper one at a point).
    pub fn bound(&self, omega: f64) -> (f64, f64) {
        let s = omega.abs();
        let last = self.speed.len() - 1;
        if s >= self.speed[last] {
            return (self.torque[last], 0.0);
        }
        let i = self.speed.partition_point(|&x| x <= s) - 1;
        let slope = (self.torque[i + 1] - self.torque[i]) / (self.speed[i + 1] - self.speed[i]);
        (
            self.torque[i] + slope * (s - self.speed[i]),
            slope * omega.signum(),
        )
    }
}

/// An actuator: an unknown generalised force μ on one coordinate (a column of Bᵀ), with
/// optional bounds lo ≤ μ ≤ hi and an optional envelope |μ| ≤ b(ω) at the step's rate
/// ω = (q_{n+1} − q_n)_c / Δt.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Name used in messages and output.
    pub name: String,
    /// Index of the coordinate the torque acts on (a column of Bᵀ).
    pub coordinate: usize,
    /// Bounds [lo, hi] of the torque, if any.
    pub limit: Option<[f64; 2]>,
    /// The drive's gear ratio r: the torque at the joint is r times the motor's, the motor
    /// turns r times as fast (1 without a gear).
    pub gear: f64,
    /// The motor's torque-speed envelope, in joint units.
    pub envelope: Option<Envelope>,
    /// With more actuators than servo equations: the weight w of Σ (μ / w)², the norm whose
    /// minimum chooses the torques (a larger w takes a larger share).
    pub weight: f64,
}

impl Actuator {
    /// The motor's torque for the joint torque `mu`: μ / r.
    pub fn motor_torque(&self, mu: f64) -> f64 {
        mu / self.gear
    }

    /// Whether the torque is bounded at all (a limit or an envelope).
    pub fn is_limited(&self) -> bool {
        self.limit.is_some() || self.envelope.is_some()
    }

    /// Whether the actuator is a drive: a gear ratio other than 1 or an envelope.
    pub fn is_drive(&self) -> bool {
        self.gear != 1.0 || self.envelope.is_some()
    }

    /// The constant bounds, infinite when there is no limit.
    pub fn bounds(&self) -> [f64; 2] {
        self.limit.unwrap_or([f64::NEG_INFINITY, f64::INFINITY])
    }

    /// The bounds at the joint speed ω: [max(lo, −b(ω)), min(hi, b(ω))].
    pub fn bounds_at(&self, omega: f64) -> [f64; 2] {
        self.bounds_and_slopes(omega).0
    }

    /// The bounds at ω and their derivatives with respect to ω.
    pub fn bounds_and_slopes(&self, omega: f64) -> ([f64; 2], [f64; 2]) {
        let [lo, hi] = self.bounds();
        let Some(envelope) = &self.envelope else {
            return ([lo, hi], [0.0, 0.0]);
        };
        let (b, db) = envelope.bound(omega);
        let (lo, dlo) = if -b > lo { (-b, -db) } else { (lo, 0.0) };
        let (hi, dhi) = if b < hi { (b, db) } else { (hi, 0.0) };
        ([lo, hi], [dlo, dhi])
    }
}
