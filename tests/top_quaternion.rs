//! An independent model of the heavy symmetric top (`trajectories/heavy_top.toml`): a unit
//! quaternion p and its conjugate momentum π, with the Hamiltonian of the regularised
//! quaternion mass matrix M(p) = 4 J1 |p|² I + 4 (J3 − J1) w wᵀ (w = p ∘ e3, J about the tip)
//! written in the quadratic invariants a = |π|², b = |p|², c = π·w and the height of the axis,
//! H = (a/b − k c²/b²)/(8 J1) + m g l h(p), k = 1 − J1/J3, and |p|² = 1 as the one constraint.
//! Its discrete gradient through those invariants (Gonzalez's construction) keeps H and both
//! angular momenta — about e_z and about the axis — exactly, since every invariant is left
//! alone by both rotations; the director body cannot keep both (tests/spatial.rs). The model
//! is the reference for the director top's trajectory.

mod common;

use common::*;
use nalgebra::{SMatrix, SVector, Vector3, Vector4};

type Quat = Vector4<f64>;

fn product(a: &Quat, b: &Quat) -> Quat {
    let (av, bv) = (a.fixed_rows::<3>(1), b.fixed_rows::<3>(1));
    let v = bv * a[0] + av * b[0] + av.cross(&bv);
    Quat::new(a[0] * b[0] - av.dot(&bv), v.x, v.y, v.z)
}

fn pure(v: Vector3<f64>) -> Quat {
    Quat::new(0.0, v.x, v.y, v.z)
}

/// The top's axis R(p) e3.
fn axis(p: &Quat) -> Vector3<f64> {
    let conj = Quat::new(p[0], -p[1], -p[2], -p[3]);
    product(&product(p, &pure(Vector3::z())), &conj)
        .fixed_rows::<3>(1)
        .into()
}

/// p ∘ e3: the rotation about the body axis acts on p along this (a skew map of p).
fn body_turn(p: &Quat) -> Quat {
    product(p, &pure(Vector3::z()))
}

/// e_z ∘ p: the rotation about the vertical.
fn space_turn(p: &Quat) -> Quat {
    product(&pure(Vector3::z()), p)
}

struct QuaternionTop {
    /// Moments about the tip: transverse J1 and axial J3.
    j1: f64,
    j3: f64,
    /// m g l.
    weight: f64,
}

/// x = [p_{n+1}, π_{n+1}, λ].
type Unknowns = SVector<f64, 9>;

impl QuaternionTop {
    fn k(&self) -> f64 {
        1.0 - self.j1 / self.j3
    }

    /// h(p) = (R(p) e3)_z for unit p, as a quadratic form.
    fn height(p: &Quat) -> f64 {
        p[0] * p[0] - p[1] * p[1] - p[2] * p[2] + p[3] * p[3]
    }

    fn hamiltonian(&self, p: &Quat, pi: &Quat) -> f64 {
        let (a, b, c) = (pi.norm_squared(), p.norm_squared(), pi.dot(&body_turn(p)));
        (a / b - self.k() * c * c / (b * b)) / (8.0 * self.j1) + self.weight * Self::height(p)
    }

    /// p_{n+1} − p_n = Δt ∂̄H/∂π, π_{n+1} − π_n = −Δt (∂̄H/∂p + λ p_m), |p_{n+1}|² = 1, with
    /// ∂̄H = Σ_j F̄_j ∇I_j(z_m) over the invariants I_j and F̄_j exact difference quotients of
    /// H in the invariants (products of averages).
    fn residual(&self, dt: f64, p0: &Quat, pi0: &Quat, x: &Unknowns) -> Unknowns {
        let p1: Quat = x.fixed_rows::<4>(0).into();
        let pi1: Quat = x.fixed_rows::<4>(4).into();
        let (pm, pim) = ((p0 + p1) * 0.5, (pi0 + pi1) * 0.5);
        let (a0, a1) = (pi0.norm_squared(), pi1.norm_squared());
        let (b0, b1) = (p0.norm_squared(), p1.norm_squared());
        let (c0, c1) = (pi0.dot(&body_turn(p0)), pi1.dot(&body_turn(&p1)));
        let (s, k) = (1.0 / (8.0 * self.j1), self.k());
        // Δ(a/b) = ā Δ(1/b) + avg(1/b) Δa, Δ(c²/b²) = avg(c²) Δ(1/b²) + avg(1/b²) (c0 + c1) Δc.
        let f_a = s * 0.5 * (1.0 / b0 + 1.0 / b1);
        let f_c = -s * k * 0.5 * (1.0 / (b0 * b0) + 1.0 / (b1 * b1)) * (c0 + c1);
        let f_b = s
            * (-0.5 * (a0 + a1) / (b0 * b1)
                + k * 0.5 * (c0 * c0 + c1 * c1) * (b0 + b1) / (b0 * b0 * b1 * b1));
        let height_gradient = Quat::new(pm[0], -pm[1], -pm[2], pm[3]) * 2.0;
        let d_pi = pim * (2.0 * f_a) + body_turn(&pm) * f_c;
        // ∇_p (π·(p ∘ e3)) = −(π ∘ e3): the map is skew.
        let d_p = pm * (2.0 * f_b) - body_turn(&pim) * f_c + height_gradient * self.weight;
        let mut r = Unknowns::zeros();
        r.fixed_rows_mut::<4>(0).copy_from(&(p1 - p0 - d_pi * dt));
        r.fixed_rows_mut::<4>(4)
            .copy_from(&(pi1 - pi0 + (d_p + pm * x[8]) * dt));
        r[8] = 0.5 * (p1.norm_squared() - 1.0);
        r
    }

    /// One step by Newton's method with a central-difference Jacobian.
    fn step(&self, dt: f64, p0: &Quat, pi0: &Quat, lambda: f64) -> (Quat, Quat, f64) {
        let mut x = Unknowns::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(p0);
        x.fixed_rows_mut::<4>(4).copy_from(pi0);
        x[8] = lambda;
        for _ in 0..8 {
            let r = self.residual(dt, p0, pi0, &x);
            let mut jacobian = SMatrix::<f64, 9, 9>::zeros();
            for j in 0..9 {
                let h = 1e-7 * (1.0 + x[j].abs());
                let (mut plus, mut minus) = (x, x);
                plus[j] += h;
                minus[j] -= h;
                let column = (self.residual(dt, p0, pi0, &plus)
                    - self.residual(dt, p0, pi0, &minus))
                    / (2.0 * h);
                jacobian.set_column(j, &column);
            }
            x -= jacobian.lu().solve(&r).expect("a regular step matrix");
        }
        let r = self.residual(dt, p0, pi0, &x).amax();
        assert!(r <= 1e-14, "the quaternion step converged ({r:e})");
        (
            x.fixed_rows::<4>(0).into(),
            x.fixed_rows::<4>(4).into(),
            x[8],
        )
    }

    /// The axis and the three integrals [H, L_z, L_axial] at every step of `steps` steps.
    fn run(&self, start: (Quat, Quat), dt: f64, steps: usize) -> Vec<(Vector3<f64>, [f64; 3])> {
        let (mut p, mut pi) = start;
        let mut lambda = 0.0;
        let integrals = |p: &Quat, pi: &Quat| {
            // The momentum maps of the two rotations (half-angle generators).
            [
                self.hamiltonian(p, pi),
                0.5 * pi.dot(&space_turn(p)),
                0.5 * pi.dot(&body_turn(p)),
            ]
        };
        let mut out = vec![(axis(&p), integrals(&p, &pi))];
        for _ in 0..steps {
            (p, pi, lambda) = self.step(dt, &p, &pi, lambda);
            out.push((axis(&p), integrals(&p, &pi)));
        }
        out
    }
}

/// The shipped top: mass 1, J = (0.05, 0.05, 0.02) about the centre of mass 0.2 m up the axis
/// from the tip, tilted 30° about x, ω = 40 d3 + 2 e_z; returns the model and (p, π) at t = 0.
fn shipped_top() -> (QuaternionTop, (Quat, Quat)) {
    let (mass, l, g) = (1.0, 0.2, 9.81);
    let top = QuaternionTop {
        j1: 0.05 + mass * l * l,
        j3: 0.02,
        weight: mass * g * l,
    };
    let half: f64 = 0.5 * 30f64.to_radians();
    let p = Quat::new(half.cos(), half.sin(), 0.0, 0.0);
    let omega = axis(&p) * 40.0 + Vector3::z() * 2.0;
    let p_dot = product(&pure(omega), &p) * 0.5;
    let w = body_turn(&p);
    let pi = p_dot * (4.0 * top.j1) + w * (4.0 * (top.j3 - top.j1) * w.dot(&p_dot));
    (top, (p, pi))
}

#[test]
fn the_quaternion_top_keeps_its_energy_and_both_momenta() {
    let (top, start) = shipped_top();
    let run = top.run(start, 1e-3, 10_000);
    let first = run[0].1;
    // The same top as the shipped director scenario: the same energy and momenta at t = 0.
    let s = shipped("heavy_top.toml", &["time.end=0.001"]);
    let m = &s.mechanism;
    let body = &m.spatial[0];
    let (q, v) = (&m.q0, &m.v0);
    let director = [
        m.system.kinetic_energy(v) + m.system.potential_energy(q),
        m.spatial_angular_momentum(q, v).z,
        body.euler[0]
            * (body.director_value(q, 1).dot(&body.director_value(v, 0))
                - body.director_value(q, 0).dot(&body.director_value(v, 1))),
    ];
    for k in 0..3 {
        assert!(
            (first[k] - director[k]).abs() <= 1e-13 * director[k].abs(),
            "integral {k}: {} against the director model's {}",
            first[k],
            director[k]
        );
    }
    let mut drift = [0.0_f64; 3];
    for (_, now) in &run {
        for k in 0..3 {
            drift[k] = drift[k].max((now[k] - first[k]).abs() / first[k].abs());
        }
    }
    eprintln!(
        "quaternion top, Δt = 1e-3 s, 10⁴ steps: relative drift of H {:.1e}, L_z {:.1e}, axial {:.1e}",
        drift[0], drift[1], drift[2]
    );
    assert!(drift.iter().all(|&d| d <= 1e-12), "{drift:?}");
}

#[test]
fn the_director_top_converges_at_second_order_to_the_quaternion_model() {
    let (top, start) = shipped_top();
    let (end, coarsest) = (1.0, 2e-3);
    let fine = coarsest / 32.0;
    let reference = top.run(start, fine, (end / fine).round() as usize);
    let errors: Vec<f64> = [coarsest, coarsest / 2.0, coarsest / 4.0]
        .iter()
        .map(|&dt| {
            let s = shipped(
                "heavy_top.toml",
                &[&format!("time.dt={dt}"), "time.end=1.0"],
            );
            let traj = run(&s);
            let body = &s.mechanism.spatial[0];
            let stride = (coarsest / dt).round() as usize;
            let ref_stride = (coarsest / fine).round() as usize;
            (0..=(end / coarsest).round() as usize)
                .map(|k| {
                    let d3 = body.director_value(&traj.q[k * stride], 2);
                    (d3 - reference[k * ref_stride].0).norm()
                })
                .fold(0.0, f64::max)
        })
        .collect();
    eprintln!(
        "director top against the quaternion model over 1 s (max |Δd3|), Δt = 2e-3, 1e-3, 5e-4: {:.3e}, {:.3e}, {:.3e}",
        errors[0], errors[1], errors[2]
    );
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        eprintln!("order {order:.3}");
        assert!((1.8..=2.2).contains(&order), "order {order:.2}");
    }
}
