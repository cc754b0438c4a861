//! The motion of a run as an animation reads it: every body's pose (centre and directors),
//! the particles, the servo targets and the torques of every step, from the run's tables
//! (`states.csv`, `torques.csv`) and its [`Geometry`]; and the orthographic view of spatial
//! runs.

use crate::output::geometry::Geometry;
use crate::output::tables::Table;

/// A body's pose at one state: centre and directors (planar: d3 = e3, z = 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Centre of mass.
    pub centre: [f64; 3],
    /// Directors d1, d2, d3.
    pub d: [[f64; 3]; 3],
}

impl Pose {
    /// The world position of body point X: x + Σ X_i d_i.
    pub fn point(&self, x: &[f64]) -> [f64; 3] {
        let mut p = self.centre;
        for (xi, d) in x.iter().zip(&self.d) {
            for k in 0..3 {
                p[k] += xi * d[k];
            }
        }
        p
    }

    fn lerp(&self, other: &Pose, s: f64) -> Pose {
        let mix = |a: f64, b: f64| a + s * (b - a);
        let mut out = *self;
        for k in 0..3 {
            out.centre[k] = mix(self.centre[k], other.centre[k]);
            for i in 0..3 {
                out.d[i][k] = mix(self.d[i][k], other.d[i][k]);
            }
        }
        out
    }
}

/// One run's motion, read from its tables.
#[derive(Debug, Clone)]
pub struct Motion {
    /// The panel's title.
    pub label: String,
    /// The pictured geometry.
    pub geometry: Geometry,
    /// t_n of the written states.
    pub times: Vec<f64>,
    /// The bodies' poses at every written state, `[state][body]`.
    pub poses: Vec<Vec<Pose>>,
    /// The particles' positions, `[state][particle]`.
    pub particles: Vec<Vec<[f64; 3]>>,
    /// The servo points' targets s(t_n), `[state][servo]`.
    pub targets: Vec<Vec<[f64; 3]>>,
    /// The steps' mid-points t_{n+1/2}.
    pub step_times: Vec<f64>,
    /// The torque of every actuator in every step, `[step][actuator]`.
    pub torques: Vec<Vec<f64>>,
    /// Whether an actuator sits at a bound in a step, `[step][actuator]`.
    pub saturated: Vec<Vec<bool>>,
}

/// The column `name` of a table, or an error naming it.
fn column(t: &Table, file: &str, name: &str) -> Result<usize, String> {
    t.header.iter().position(|h| h == name).ok_or_else(|| {
        format!("{file}: no column `{name}` (written by an older servodyn? run it again)")
    })
}

/// Three columns `NAME.x`-style read into a point (missing components 0).
fn point_columns(
    t: &Table,
    file: &str,
    names: [&str; 3],
    need: usize,
) -> Result<[Option<usize>; 3], String> {
    let mut out = [None; 3];
    for (k, n) in names.iter().enumerate() {
        out[k] = if k < need {
            Some(column(t, file, n)?)
        } else {
            t.header.iter().position(|h| h == n)
        };
    }
    Ok(out)
}

fn read_point(row: &[f64], cols: &[Option<usize>; 3]) -> [f64; 3] {
    cols.map(|c| c.map_or(0.0, |c| row[c]))
}

impl Motion {
    /// The motion of `states` (`states.csv`) and `torques` (`torques.csv`, with actuators)
    /// pictured by `geometry`.
    pub fn from_tables(
        label: &str,
        geometry: Geometry,
        states: &Table,
        torques: Option<&Table>,
    ) -> Result<Motion, String> {
        let sf = "states.csv";
        let t = column(states, sf, "t")?;
        let planar = geometry.dimension == 2;
        let mut body_cols = Vec::new();
        for b in &geometry.bodies {
            let c = |s: &str| format!("{}.{s}", b.name);
            let centre = point_columns(states, sf, [&c("x"), &c("y"), &c("z")], 2)?;
            let mut d = Vec::new();
            for i in 1..=3 {
                let need = if planar && i < 3 {
                    2
                } else if planar {
                    0
                } else {
                    3
                };
                let names = [
                    c(&format!("d{i}x")),
                    c(&format!("d{i}y")),
                    c(&format!("d{i}z")),
                ];
                d.push(point_columns(
                    states,
                    sf,
                    [&names[0], &names[1], &names[2]],
                    need,
                )?);
            }
            body_cols.push((centre, d));
        }
        let particle_cols: Vec<[Option<usize>; 3]> = geometry
            .particles
            .iter()
            .map(|p| {
                let c = |s: &str| format!("{p}.{s}");
                point_columns(states, sf, [&c("x"), &c("y"), &c("z")], 1)
            })
            .collect::<Result<_, _>>()?;
        let target_cols: Vec<[Option<usize>; 3]> = geometry
            .servos
            .iter()
            .map(|s| {
                let c = |x: &str| format!("{}.{x}", s.name);
                point_columns(
                    states,
                    sf,
                    [&c("target_x"), &c("target_y"), &c("target_z")],
                    2,
                )
            })
            .collect::<Result<_, _>>()?;
        let mut m = Motion {
            label: label.to_string(),
            times: states.rows.iter().map(|r| r[t]).collect(),
            poses: Vec::new(),
            particles: Vec::new(),
            targets: Vec::new(),
            step_times: Vec::new(),
            torques: Vec::new(),
            saturated: Vec::new(),
            geometry,
        };
        for row in &states.rows {
            m.poses.push(
                body_cols
                    .iter()
                    .map(|(c, d)| {
                        let mut pose = Pose {
                            centre: read_point(row, c),
                            d: [0, 1, 2].map(|i| read_point(row, &d[i])),
                        };
                        if planar {
                            pose.d[2] = [0.0, 0.0, 1.0];
                        }
                        pose
                    })
                    .collect(),
            );
            m.particles
                .push(particle_cols.iter().map(|c| read_point(row, c)).collect());
            m.targets
                .push(target_cols.iter().map(|c| read_point(row, c)).collect());
        }
        if m.times.is_empty() {
            return Err(format!("{sf}: no state"));
        }
        if let Some(tq) = torques.filter(|_| !m.geometry.actuators.is_empty()) {
            m.read_torques(tq)?;
        }
        Ok(m)
    }

    fn read_torques(&mut self, tq: &Table) -> Result<(), String> {
        let tf = "torques.csv";
        let t = column(tq, tf, "t")?;
        let mu: Vec<usize> = self
            .geometry
            .actuators
            .iter()
            .map(|a| column(tq, tf, &a.name))
            .collect::<Result<_, _>>()?;
        let sat: Vec<Option<usize>> = self
            .geometry
            .actuators
            .iter()
            .map(|a| {
                tq.header
                    .iter()
                    .position(|h| *h == format!("{}.saturated", a.name))
            })
            .collect();
        for row in &tq.rows {
            self.step_times.push(row[t]);
            self.torques.push(mu.iter().map(|&c| row[c]).collect());
            self.saturated.push(
                sat.iter()
                    .map(|c| c.is_some_and(|c| row[c] != 0.0))
                    .collect(),
            );
        }
        Ok(())
    }

    /// The time of the first and the last state.
    pub fn span(&self) -> (f64, f64) {
        (self.times[0], *self.times.last().unwrap_or(&self.times[0]))
    }

    /// The bodies, particles and targets at time t, interpolated linearly between states.
    pub fn at(&self, t: f64) -> (Vec<Pose>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let n = self.times.len();
        let i = self
            .times
            .partition_point(|&x| x <= t)
            .clamp(1, n.max(2) - 1);
        if n == 1 {
            return (
                self.poses[0].clone(),
                self.particles[0].clone(),
                self.targets[0].clone(),
            );
        }
        let (t0, t1) = (self.times[i - 1], self.times[i]);
        let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let lerp3 = |a: &[f64; 3], b: &[f64; 3]| [0, 1, 2].map(|k| a[k] + s * (b[k] - a[k]));
        let poses = self.poses[i - 1]
            .iter()
            .zip(&self.poses[i])
            .map(|(a, b)| a.lerp(b, s))
            .collect();
        let particles = self.particles[i - 1]
            .iter()
            .zip(&self.particles[i])
            .map(|(a, b)| lerp3(a, b))
            .collect();
        let targets = self.targets[i - 1]
            .iter()
            .zip(&self.targets[i])
            .map(|(a, b)| lerp3(a, b))
            .collect();
        (poses, particles, targets)
    }

    /// The step in progress at time t: the n with t_n ≤ t < t_{n+1} (a frame on a step
    /// boundary shows the step that starts there), from the steps' mid-points.
    pub fn step_at(&self, t: f64) -> Option<usize> {
        let count = self.step_times.len();
        let first = *self.step_times.first()?;
        let dt = if count > 1 {
            (self.step_times[count - 1] - first) / (count - 1) as f64
        } else {
            2.0 * (first - self.times[0])
        };
        let n = ((t - (first - 0.5 * dt)) / dt + 1e-6).floor();
        Some((n.max(0.0) as usize).min(count - 1))
    }

    /// Every world point the picture of the run can show.
    pub(crate) fn all_points(&self) -> Vec<[f64; 3]> {
        let g = &self.geometry;
        let mut out = Vec::new();
        for (poses, (particles, targets)) in self
            .poses
            .iter()
            .zip(self.particles.iter().zip(&self.targets))
        {
            for (pose, b) in poses.iter().zip(&g.bodies) {
                out.extend(b.outline.iter().flatten().map(|x| pose.point(x)));
                out.push(pose.centre);
            }
            out.extend(particles.iter().copied());
            out.extend(targets.iter().copied());
        }
        for j in g.joints.iter().filter(|j| j.parent.is_none()) {
            let mut p = [0.0; 3];
            p[..j.parent_point.len().min(3)]
                .copy_from_slice(&j.parent_point[..j.parent_point.len().min(3)]);
            out.push(p);
        }
        out
    }
}

/// An orthographic view: the picture's right and up directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Azimuth \[rad\] of the direction towards the viewer, from e1 towards e2.
    pub azimuth: f64,
    /// Elevation \[rad\] of that direction above the e1-e2 plane.
    pub elevation: f64,
}

impl View {
    /// The plane's own view: e1 right, e2 up.
    pub const PLANE: View = View {
        azimuth: 0.0,
        elevation: std::f64::consts::FRAC_PI_2,
    };

    /// The projection of a world point: (right, up).
    pub fn project(&self, p: &[f64; 3]) -> (f64, f64) {
        if *self == View::PLANE {
            return (p[0], p[1]);
        }
        let (sa, ca) = self.azimuth.sin_cos();
        let (se, ce) = self.elevation.sin_cos();
        let right = -sa * p[0] + ca * p[1];
        let depth = ca * p[0] + sa * p[1];
        (right, -se * depth + ce * p[2])
    }

    /// The view that puts the largest extent of `points` into the picture plane: it looks
    /// along the direction of their least spread (the smallest principal axis), from above.
    pub fn largest_extent(points: &[[f64; 3]]) -> View {
        let n = points.len().max(1) as f64;
        let mean = [0, 1, 2].map(|k| points.iter().map(|p| p[k]).sum::<f64>() / n);
        let mut c = nalgebra::Matrix3::zeros();
        for p in points {
            let d = nalgebra::Vector3::new(p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]);
            c += d * d.transpose();
        }
        let eig = nalgebra::SymmetricEigen::new(c);
        let k = (0..3)
            .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
            .unwrap_or(2);
        let mut w = eig.eigenvectors.column(k).into_owned();
        if w.z < 0.0 {
            w = -w;
        }
        View {
            azimuth: w.y.atan2(w.x),
            elevation: w.z.clamp(-1.0, 1.0).asin(),
        }
    }
}
