//! An independent model of the heavy symmetric top (`trajectories/heavy_top.toml`): a unit
//! quaternion p and its conjugate momentum π, with the Hamiltonian of the regularised
//! quaternion mass matrix M(p) = 4 J1 |p|² I + 4 (J3 − J1) w wᵀ (w = p ∘ e3, J about the tip)
//! written in the quadratic invariants a = |π|², b = |p|², c = π·w and the height of the axis,
//! H = (a/b − k c²/b²)/(8 J1) + m g l h(p), k = 1 − J1/J3, and |p|² = 1 as the one constraint.
//! Its discrete gradient through those invariants (Gonzalez's construction) keeps H and both
//! angular momenta — about e_z and about the axis — exactly, since every invariant is left
//! alone by both rotations; the director body cannot keep both (tests/spatial.rs). The model
//! is the reference for the director top's trajectory. The same rotor with its centre of mass
//! as coordinates and the tip on a spherical joint shows why it is not a body type of
//! servodyn: the joint's constraint is quadratic in p and costs the exact L_z.

mod common;

use common::*;
use nalgebra::{DMatrix, DVector, SVector, Vector3, Vector4};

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
    rotate(p, &Vector3::z())
}

/// p ∘ e3: the rotation about the body axis acts on p along this (a skew map of p).
fn body_turn(p: &Quat) -> Quat {
    product(p, &pure(Vector3::z()))
}

/// e_z ∘ p: the rotation about the vertical.
fn space_turn(p: &Quat) -> Quat {
    product(&pure(Vector3::z()), p)
}

/// R(p) r as a quadratic form in p (the rotation for unit p, |p|² times it otherwise).
fn rotate(p: &Quat, r: &Vector3<f64>) -> Vector3<f64> {
    let v = Vector3::new(p[1], p[2], p[3]);
    r * (p[0] * p[0] - v.norm_squared()) + v * (2.0 * v.dot(r)) + v.cross(r) * (2.0 * p[0])
}

/// The rotational part of a symmetric body: transverse moment J1 and axial J3 about the point
/// the rotation is taken about.
struct Rotor {
    j1: f64,
    j3: f64,
}

impl Rotor {
    fn k(&self) -> f64 {
        1.0 - self.j1 / self.j3
    }

    /// H_T = (a/b − k c²/b²)/(8 J1) with a = |π|², b = |p|², c = π·(p ∘ e3).
    fn energy(&self, p: &Quat, pi: &Quat) -> f64 {
        let (a, b, c) = (pi.norm_squared(), p.norm_squared(), pi.dot(&body_turn(p)));
        (a / b - self.k() * c * c / (b * b)) / (8.0 * self.j1)
    }

    /// π = M(p) ṗ.
    fn momentum(&self, p: &Quat, p_dot: &Quat) -> Quat {
        let w = body_turn(p);
        p_dot * (4.0 * self.j1) + w * (4.0 * (self.j3 - self.j1) * w.dot(p_dot))
    }

    /// The discrete gradient (∂̄H_T/∂π, ∂̄H_T/∂p) between (p0, π0) and (p1, π1): Σ_j F̄_j ∇I_j
    /// at the mid-point over the invariants I_j = a, b, c, with F̄_j exact difference quotients
    /// of H_T in them (products of averages), so that the two dot Δ(p, π) give ΔH_T exactly.
    fn gradient(&self, (p0, pi0): (&Quat, &Quat), (p1, pi1): (&Quat, &Quat)) -> (Quat, Quat) {
        let (pm, pim) = ((p0 + p1) * 0.5, (pi0 + pi1) * 0.5);
        let (a0, a1) = (pi0.norm_squared(), pi1.norm_squared());
        let (b0, b1) = (p0.norm_squared(), p1.norm_squared());
        let (c0, c1) = (pi0.dot(&body_turn(p0)), pi1.dot(&body_turn(p1)));
        let (s, k) = (1.0 / (8.0 * self.j1), self.k());
        // Δ(a/b) = ā Δ(1/b) + avg(1/b) Δa, Δ(c²/b²) = avg(c²) Δ(1/b²) + avg(1/b²) (c0 + c1) Δc.
        let f_a = s * 0.5 * (1.0 / b0 + 1.0 / b1);
        let f_c = -s * k * 0.5 * (1.0 / (b0 * b0) + 1.0 / (b1 * b1)) * (c0 + c1);
        let f_b = s
            * (-0.5 * (a0 + a1) / (b0 * b1)
                + k * 0.5 * (c0 * c0 + c1 * c1) * (b0 + b1) / (b0 * b0 * b1 * b1));
        // ∇_p (π·(p ∘ e3)) = −(π ∘ e3): the map is skew.
        (
            pim * (2.0 * f_a) + body_turn(&pm) * f_c,
            pm * (2.0 * f_b) - body_turn(&pim) * f_c,
        )
    }
}

/// Newton's method with a central-difference Jacobian from `x`, to round-off.
fn solve<const N: usize>(
    residual: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    mut x: SVector<f64, N>,
) -> SVector<f64, N> {
    for _ in 0..8 {
        let mut jacobian = DMatrix::<f64>::zeros(N, N);
        for j in 0..N {
            let h = 1e-7 * (1.0 + x[j].abs());
            let (mut plus, mut minus) = (x, x);
            plus[j] += h;
            minus[j] -= h;
            let column = (residual(&plus) - residual(&minus)) / (2.0 * h);
            jacobian.column_mut(j).copy_from_slice(column.as_slice());
        }
        let r = DVector::from_column_slice(residual(&x).as_slice());
        let dx = jacobian.lu().solve(&r).expect("a regular step matrix");
        x -= SVector::<f64, N>::from_column_slice(dx.as_slice());
    }
    let r = residual(&x).amax();
    assert!(r <= 1e-13, "the quaternion step converged ({r:e})");
    x
}

/// The top turning about its fixed tip: the rotor about the tip and the weight m g l h(p),
/// h(p) = (R(p) e3)_z. Unknowns of a step: [p_{n+1}, π_{n+1}, λ] for
/// p_{n+1} − p_n = Δt ∂̄H/∂π, π_{n+1} − π_n = −Δt (∂̄H/∂p + λ p_m), |p_{n+1}|² = 1.
struct QuaternionTop {
    rotor: Rotor,
    /// m g l.
    weight: f64,
}

impl QuaternionTop {
    fn height(p: &Quat) -> f64 {
        axis(p).z
    }

    fn hamiltonian(&self, p: &Quat, pi: &Quat) -> f64 {
        self.rotor.energy(p, pi) + self.weight * Self::height(p)
    }

    fn step(&self, dt: f64, p0: &Quat, pi0: &Quat, lambda: f64) -> (Quat, Quat, f64) {
        let residual = |x: &SVector<f64, 9>| {
            let p1: Quat = x.fixed_rows::<4>(0).into();
            let pi1: Quat = x.fixed_rows::<4>(4).into();
            let pm = (p0 + p1) * 0.5;
            let (d_pi, d_p) = self.rotor.gradient((p0, pi0), (&p1, &pi1));
            // h is quadratic: its discrete gradient is its gradient at the mid-point.
            let d_h = Quat::new(pm[0], -pm[1], -pm[2], pm[3]) * 2.0;
            let mut r = SVector::<f64, 9>::zeros();
            r.fixed_rows_mut::<4>(0).copy_from(&(p1 - p0 - d_pi * dt));
            r.fixed_rows_mut::<4>(4)
                .copy_from(&(pi1 - pi0 + (d_p + d_h * self.weight + pm * x[8]) * dt));
            r[8] = 0.5 * (p1.norm_squared() - 1.0);
            r
        };
        let x = solve(
            residual,
            SVector::<f64, 9>::from_iterator(p0.iter().chain(pi0.iter()).copied().chain([lambda])),
        );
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

const MASS: f64 = 1.0;
const GRAVITY: f64 = 9.81;
/// The tip, from the centre of mass, in the body frame.
const TIP: [f64; 3] = [0.0, 0.0, -0.2];

/// The orientation and angular velocity of the shipped top at t = 0: tilted 30° about x,
/// ω = 40 d3 + 2 e_z; returns p and ṗ.
fn shipped_start() -> (Quat, Quat) {
    let half: f64 = 0.5 * 30f64.to_radians();
    let p = Quat::new(half.cos(), half.sin(), 0.0, 0.0);
    let omega = axis(&p) * 40.0 + Vector3::z() * 2.0;
    (p, product(&pure(omega), &p) * 0.5)
}

/// The shipped top (mass 1, J = (0.05, 0.05, 0.02) about the centre of mass 0.2 m up the
/// axis from the tip) about its tip, and (p, π) at t = 0.
fn shipped_top() -> (QuaternionTop, (Quat, Quat)) {
    let l = -TIP[2];
    let top = QuaternionTop {
        rotor: Rotor {
            j1: 0.05 + MASS * l * l,
            j3: 0.02,
        },
        weight: MASS * GRAVITY * l,
    };
    let (p, p_dot) = shipped_start();
    let pi = top.rotor.momentum(&p, &p_dot);
    (top, (p, pi))
}

/// The same top as a quaternion body with its centre of mass φ as coordinates (constant mass,
/// mid-point rule) and the tip held by the spherical joint φ + R(p) ρ = 0, a quadratic vector
/// constraint with its mid-point Jacobian. Unknowns of a step: [p, π, φ, φ̇, λ_p, λ_joint]
/// at t_{n+1}. Returns the largest relative change of [H, L_z, L_axial] over `steps` steps.
fn body_on_a_joint(dt: f64, steps: usize) -> [f64; 3] {
    type State = SVector<f64, 18>;
    let rotor = Rotor { j1: 0.05, j3: 0.02 };
    let tip = Vector3::from(TIP);
    let parts = |x: &State| -> (Quat, Quat, Vector3<f64>, Vector3<f64>) {
        (
            x.fixed_rows::<4>(0).into(),
            x.fixed_rows::<4>(4).into(),
            x.fixed_rows::<3>(8).into(),
            x.fixed_rows::<3>(11).into(),
        )
    };
    let integrals = |x: &State| {
        let (p, pi, phi, v) = parts(x);
        [
            rotor.energy(&p, &pi) + 0.5 * MASS * v.norm_squared() + MASS * GRAVITY * phi.z,
            MASS * phi.cross(&v).z + 0.5 * pi.dot(&space_turn(&p)),
            0.5 * pi.dot(&body_turn(&p)),
        ]
    };
    let (p, p_dot) = shipped_start();
    let omega = axis(&p) * 40.0 + Vector3::z() * 2.0;
    let phi = -rotate(&p, &tip);
    let mut x = State::zeros();
    x.fixed_rows_mut::<4>(0).copy_from(&p);
    x.fixed_rows_mut::<4>(4)
        .copy_from(&rotor.momentum(&p, &p_dot));
    x.fixed_rows_mut::<3>(8).copy_from(&phi);
    x.fixed_rows_mut::<3>(11).copy_from(&omega.cross(&phi));
    let first = integrals(&x);
    let mut change = [0.0_f64; 3];
    for _ in 0..steps {
        let start = x;
        let (p0, pi0, phi0, v0) = parts(&start);
        x = solve(
            |x: &State| {
                let (p1, pi1, phi1, v1) = parts(x);
                let joint = Vector3::from(x.fixed_rows::<3>(15));
                let pm = (p0 + p1) * 0.5;
                let (d_pi, mut d_p) = rotor.gradient((&p0, &pi0), (&p1, &pi1));
                // ∇_p (λ·R(p)ρ) at p_m: central differences of unit step are exact for a
                // quadratic.
                for k in 0..4 {
                    let e = Quat::ith(k, 1.0);
                    d_p[k] += 0.5
                        * (joint.dot(&rotate(&(pm + e), &tip))
                            - joint.dot(&rotate(&(pm - e), &tip)));
                }
                let mut r = State::zeros();
                r.fixed_rows_mut::<4>(0).copy_from(&(p1 - p0 - d_pi * dt));
                r.fixed_rows_mut::<4>(4)
                    .copy_from(&(pi1 - pi0 + (d_p + pm * x[14]) * dt));
                r.fixed_rows_mut::<3>(8)
                    .copy_from(&(phi1 - phi0 - (v0 + v1) * (0.5 * dt)));
                r.fixed_rows_mut::<3>(11).copy_from(
                    &((v1 - v0) * MASS + (Vector3::z() * (MASS * GRAVITY) + joint) * dt),
                );
                r[14] = 0.5 * (p1.norm_squared() - 1.0);
                r.fixed_rows_mut::<3>(15)
                    .copy_from(&(phi1 + rotate(&p1, &tip)));
                r
            },
            start,
        );
        let now = integrals(&x);
        for k in 0..3 {
            change[k] = change[k].max((now[k] - first[k]).abs() / first[k].abs());
        }
    }
    change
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

/// Why servodyn has no quaternion body: the same top with its centre of mass as coordinates
/// and the tip held by a spherical joint keeps H and the axial momentum, but the joint's
/// vector constraint φ + R(p)ρ is quadratic in p, so it no longer holds at the mid-point and
/// its forces change L_z, at second order (the director form's φ + Dρ is linear and keeps it).
#[test]
fn a_quaternion_body_on_a_joint_off_its_reference_point_loses_the_vertical_momentum() {
    let coarse = body_on_a_joint(1e-3, 2000);
    let fine = body_on_a_joint(5e-4, 4000);
    eprintln!(
        "quaternion body on a joint, 2 s: relative change of H {:.1e}, L_z {:.2e} (Δt = 1e-3), {:.2e} (5e-4), axial {:.1e}",
        coarse[0], coarse[1], fine[1], coarse[2]
    );
    assert!(coarse[0] <= 1e-12 && coarse[2] <= 1e-12, "{coarse:?}");
    assert!(coarse[1] >= 1e-7, "L_z changes: {coarse:?}");
    let ratio = coarse[1] / fine[1];
    assert!(
        (3.5..=4.5).contains(&ratio),
        "second order: ratio {ratio:.2}"
    );
}
