//! Springs: quadratic potentials and springs with a rest length between two points.

use crate::math::linalg::Sink;
use crate::math::quadratic::{Mid, Quadratic};
use crate::model::Potential;

/// A potential that is at most quadratic in q (gravity, springs between coordinates,
/// zero-length springs). Its discrete gradient is ∇V(q_{n+1/2}) (Sec. 3.2).
#[derive(Debug, Clone)]
pub struct QuadraticPotential {
    /// Name used in messages and output.
    pub name: String,
    /// V(q), at most quadratic.
    pub energy: Quadratic,
}

impl QuadraticPotential {
    /// V = ½ k (u − L0)² with u = Σ c_k q_k an affine function of the coordinates.
    pub fn linear_spring(name: &str, u: Quadratic, k: f64, rest: f64) -> Self {
        let stretch = u.plus(&Quadratic::constant(-rest));
        Self {
            name: name.to_string(),
            energy: Quadratic::product(&stretch, &stretch).scaled(0.5 * k),
        }
    }
}

impl Potential for QuadraticPotential {
    fn name(&self) -> &str {
        &self.name
    }

    fn coordinates(&self) -> Option<Vec<usize>> {
        Some(self.energy.support().collect())
    }

    fn energy(&self, q: &[f64]) -> f64 {
        self.energy.value(q)
    }

    fn add_gradient(&self, q: &[f64], out: &mut [f64]) {
        self.energy.add_gradient(q, 1.0, out);
    }

    fn add_discrete_gradient(&self, q0: &[f64], q1: &[f64], out: &mut [f64]) {
        self.energy.add_gradient(&Mid(q0, q1), 1.0, out);
    }

    fn add_discrete_gradient_derivative(&self, _q0: &[f64], _q1: &[f64], sink: &mut dyn Sink) {
        self.energy.add_hessian(0.5, sink);
    }
}

/// Spring of stiffness k and rest length L0 between two points:
/// V = ½ k (r − L0)², r = |x_A − x_B|.
///
/// Written as V = W(c) with the quadratic c = r², the discrete gradient
/// ∇̄V = σ ∇c(q_{n+1/2}) with σ = (W(c₁) − W(c₀))/(c₁ − c₀) = ½ k (1 − 2 L0/(r₀ + r₁))
/// satisfies the directionality identity exactly, and σ has no difference quotient to evaluate.
#[derive(Debug, Clone)]
pub struct PointSpring {
    /// Name used in messages and output.
    pub name: String,
    /// c = |x_A − x_B|².
    pub square: Quadratic,
    /// Stiffness k [N/m].
    pub k: f64,
    /// Rest length L0 \[m\].
    pub rest: f64,
}

impl PointSpring {
    /// A spring of stiffness k and rest length `rest` between the points a and b.
    pub fn new(name: &str, a: &[Quadratic], b: &[Quadratic], k: f64, rest: f64) -> Self {
        let x: Vec<Quadratic> = a
            .iter()
            .zip(b)
            .map(|(p, r)| p.clone().plus(&r.clone().scaled(-1.0)))
            .collect();
        Self {
            name: name.to_string(),
            square: Quadratic::dot(&x, &x),
            k,
            rest,
        }
    }

    fn length(&self, q: &[f64]) -> f64 {
        self.square.value(q).max(0.0).sqrt()
    }

    fn sigma(&self, r0: f64, r1: f64) -> f64 {
        0.5 * self.k * (1.0 - 2.0 * self.rest / (r0 + r1))
    }
}

impl Potential for PointSpring {
    fn name(&self) -> &str {
        &self.name
    }

    fn coordinates(&self) -> Option<Vec<usize>> {
        Some(self.square.support().collect())
    }

    fn energy(&self, q: &[f64]) -> f64 {
        let s = self.length(q) - self.rest;
        0.5 * self.k * s * s
    }

    fn add_gradient(&self, q: &[f64], out: &mut [f64]) {
        let r = self.length(q);
        self.square.add_gradient(q, self.sigma(r, r), out);
    }

    fn add_discrete_gradient(&self, q0: &[f64], q1: &[f64], out: &mut [f64]) {
        let sigma = self.sigma(self.length(q0), self.length(q1));
        self.square.add_gradient(&Mid(q0, q1), sigma, out);
    }

    fn add_discrete_gradient_derivative(&self, q0: &[f64], q1: &[f64], sink: &mut dyn Sink) {
        let (r0, r1) = (self.length(q0), self.length(q1));
        self.square.add_hessian(0.5 * self.sigma(r0, r1), sink);
        if self.rest != 0.0 {
            // ∂σ/∂q₁ = k L0/(r₀ + r₁)² · ∇c(q₁)/(2 r₁)
            let w = self.k * self.rest / ((r0 + r1) * (r0 + r1) * 2.0 * r1);
            // Gradients on the spring's few coordinates only (no n-vector per iteration).
            let support: Vec<usize> = {
                let mut s: Vec<usize> = self.square.support().collect();
                s.sort_unstable();
                s.dedup();
                s
            };
            let local = |q: &dyn Fn(usize) -> f64| -> Vec<f64> {
                let mut g = vec![0.0; support.len()];
                let at = |k: usize| support.binary_search(&k).expect("in the support");
                for &(k, c) in &self.square.linear {
                    g[at(k)] += c;
                }
                for &(i, j, h) in &self.square.bilinear {
                    g[at(i)] += h * q(j);
                    g[at(j)] += h * q(i);
                }
                g
            };
            let gm = local(&|k| 0.5 * (q0[k] + q1[k]));
            let g1 = local(&|k| q1[k]);
            for (a, &i) in support.iter().enumerate() {
                for (b, &j) in support.iter().enumerate() {
                    sink.add(i, j, w * gm[a] * g1[b]);
                }
            }
        }
    }
}
