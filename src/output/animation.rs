//! Animated GIFs of runs: each run's mechanism in a panel of its own, on one clock, with the
//! ground, the joints, the prescribed paths and the servo points' traces, a time stamp, and
//! one bar per actuator showing its torque against its limit (red while saturated). Frames are
//! drawn with plotters into RGB buffers and encoded with the `gif` crate on one fixed palette.
//! The motion comes from the run's tables (`states.csv`, `torques.csv`) and its
//! [`Geometry`], so a run directory alone can be animated.

use std::collections::HashMap;
use std::path::Path;

use plotters::prelude::*;
use rayon::prelude::*;

use crate::output::geometry::Geometry;
use crate::output::plot::{PALETTE, fonts};
use crate::output::tables::{Table, write_atomic};

/// The colour of a torque bar.
pub const BAR: RGBColor = RGBColor(0, 114, 178);
/// The colour of a torque bar while its actuator sits at a bound.
pub const SATURATED: RGBColor = RGBColor(214, 39, 40);
/// The colour of a servo point's marker.
pub const MARKER: RGBColor = RGBColor(230, 0, 230);
/// The track of a torque bar: the range from −L to L.
const TRACK: RGBColor = RGBColor(225, 225, 225);
/// The prescribed path.
const PATH: RGBColor = RGBColor(150, 150, 150);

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
    fn all_points(&self) -> Vec<[f64; 3]> {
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

/// What an animation shows and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnimationOptions {
    /// Frames per second of the GIF.
    pub fps: f64,
    /// Simulated seconds per second of the GIF.
    pub speed: f64,
    /// The GIF's width and height in pixels.
    pub size: (u32, u32),
    /// The view of spatial runs (planar runs are seen in their plane).
    pub view: Option<View>,
}

/// Where things go in the frames: the panels, the world-to-pixel map and the torque bars.
#[derive(Debug, Clone)]
pub struct Layout {
    /// The GIF's size.
    pub size: (u32, u32),
    /// The panels' top-left corners and size, one per run.
    pub panels: Vec<(i32, i32, i32, i32)>,
    /// The view.
    pub view: View,
    /// Pixels per metre.
    pub scale: f64,
    /// The projected world point at the centre of each panel's picture area, and that centre
    /// in pixels within the panel.
    centre: ((f64, f64), (f64, f64)),
    /// Torque bar scale per actuator: the limit's magnitude, or the largest |μ| of the runs.
    pub bar_scale: Vec<f64>,
    actuators: usize,
}

const TITLE_H: i32 = 30;
const BAR_H: i32 = 20;
const MARGIN: i32 = 12;
const LABEL_W: i32 = 190;

impl Layout {
    /// The layout of `runs` in a GIF of `opts.size`: panels in a grid (up to three across),
    /// one world-to-pixel map for all (the extent of every run over its whole motion).
    pub fn new(runs: &[Motion], opts: &AnimationOptions) -> Layout {
        let n = runs.len().max(1);
        let cols = n.min(3) as i32;
        let rows = n.div_ceil(3) as i32;
        let (w, h) = (opts.size.0 as i32, opts.size.1 as i32);
        let (pw, ph) = (w / cols, h / rows);
        let panels = (0..n as i32)
            .map(|k| ((k % cols) * pw, (k / cols) * ph, pw, ph))
            .collect();
        let points: Vec<[f64; 3]> = runs.iter().flat_map(|r| r.all_points()).collect();
        let view = match (runs.first().map(|r| r.geometry.dimension), opts.view) {
            (Some(2), _) => View::PLANE,
            (_, Some(v)) => v,
            _ => View::largest_extent(&points),
        };
        let projected: Vec<(f64, f64)> = points.iter().map(|p| view.project(p)).collect();
        let lo = projected
            .iter()
            .fold((f64::INFINITY, f64::INFINITY), |a, p| {
                (a.0.min(p.0), a.1.min(p.1))
            });
        let hi = projected
            .iter()
            .fold((f64::NEG_INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.max(p.0), a.1.max(p.1))
            });
        let actuators = runs.first().map_or(0, |r| r.geometry.actuators.len());
        let area_w = (pw - 2 * MARGIN).max(10) as f64;
        // Below the picture: the ground pins' triangles (12 px) and the bars.
        let area_h = (ph - TITLE_H - actuators as i32 * BAR_H - 2 * MARGIN - 14).max(10) as f64;
        let span = ((hi.0 - lo.0).max(1e-9), (hi.1 - lo.1).max(1e-9));
        let scale = (area_w / span.0).min(area_h / span.1);
        let centre = (
            (0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1)),
            (
                f64::from(pw) * 0.5,
                f64::from(TITLE_H + MARGIN) + 0.5 * area_h,
            ),
        );
        let bar_scale = (0..actuators)
            .map(|j| {
                let limit = runs[0].geometry.actuators[j]
                    .limit
                    .map(|[a, b]| a.abs().max(b.abs()));
                let peak = runs
                    .iter()
                    .flat_map(|r| r.torques.iter().map(move |mu| mu[j].abs()))
                    .fold(0.0, f64::max);
                limit.unwrap_or(peak).max(f64::MIN_POSITIVE)
            })
            .collect();
        Layout {
            size: opts.size,
            panels,
            view,
            scale,
            centre,
            bar_scale,
            actuators,
        }
    }

    /// The pixel of world point p in panel k.
    pub fn pixel(&self, k: usize, p: &[f64; 3]) -> (f64, f64) {
        let (x, y) = self.view.project(p);
        let ((cx, cy), (px, py)) = self.centre;
        let (ox, oy, _, _) = self.panels[k];
        (
            f64::from(ox) + px + (x - cx) * self.scale,
            f64::from(oy) + py - (y - cy) * self.scale,
        )
    }

    /// The track of actuator j's bar in panel k: (left, top, right, bottom), zero in the
    /// middle, ±[`Layout::bar_scale`] at the ends.
    pub fn bar_track(&self, k: usize, j: usize) -> (i32, i32, i32, i32) {
        let (ox, oy, pw, ph) = self.panels[k];
        let top = oy + ph - MARGIN / 2 - (self.actuators - j) as i32 * BAR_H + 4;
        (ox + LABEL_W, top, ox + pw - MARGIN, top + BAR_H - 8)
    }
}

/// The frame times: t_0 + k · speed / fps for k = 0 … ⌊duration · fps⌋, duration = the runs'
/// span / speed.
pub fn frame_times(runs: &[Motion], opts: &AnimationOptions) -> Vec<f64> {
    let t0 = runs
        .iter()
        .map(|r| r.span().0)
        .fold(f64::INFINITY, f64::min);
    let t1 = runs
        .iter()
        .map(|r| r.span().1)
        .fold(f64::NEG_INFINITY, f64::max);
    let count = ((t1 - t0) / opts.speed * opts.fps + 1e-9).floor().max(0.0) as usize + 1;
    (0..count)
        .map(|k| t0 + k as f64 * opts.speed / opts.fps)
        .collect()
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn px(p: (f64, f64)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// Draws run k at time t into its panel.
fn draw_panel(root: &Area, layout: &Layout, k: usize, run: &Motion, t: f64) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let g = &run.geometry;
    let (poses, particles, _) = run.at(t);
    let colour = PALETTE[k % PALETTE.len()];
    let (ox, oy, _, _) = layout.panels[k];
    let at = |p: &[f64; 3]| px(layout.pixel(k, p));
    // The prescribed paths (whole) and the servo points' traces up to t.
    for (s, servo) in g.servos.iter().enumerate() {
        let path: Vec<(i32, i32)> = run.targets.iter().map(|x| at(&x[s])).collect();
        root.draw(&PathElement::new(path, PATH.stroke_width(1)))
            .map_err(e)?;
        let b = g.bodies.iter().position(|b| b.name == servo.body);
        if let Some(b) = b {
            let trace: Vec<(i32, i32)> = run
                .times
                .iter()
                .zip(&run.poses)
                .take_while(|(time, _)| **time <= t)
                .map(|(_, p)| at(&p[b].point(&servo.point)))
                .chain(std::iter::once(at(&poses[b].point(&servo.point))))
                .collect();
            root.draw(&PathElement::new(trace, colour.mix(0.6).stroke_width(1)))
                .map_err(e)?;
        }
    }
    for (pose, b) in poses.iter().zip(&g.bodies) {
        for line in &b.outline {
            let points: Vec<(i32, i32)> = line.iter().map(|x| at(&pose.point(x))).collect();
            root.draw(&PathElement::new(points, colour.stroke_width(3)))
                .map_err(e)?;
        }
    }
    for p in &particles {
        root.draw(&Circle::new(at(p), 5, colour.filled()))
            .map_err(e)?;
    }
    let body = |name: &str| g.bodies.iter().position(|b| b.name == name);
    for j in &g.joints {
        let p = match body(&j.child) {
            Some(c) => poses[c].point(&j.child_point),
            None => continue,
        };
        if j.parent.is_none() {
            let (x, y) = at(&p);
            root.draw(&Polygon::new(
                vec![(x, y), (x - 8, y + 12), (x + 8, y + 12)],
                BLACK.filled(),
            ))
            .map_err(e)?;
        }
        root.draw(&Circle::new(at(&p), 4, WHITE.filled()))
            .map_err(e)?;
        root.draw(&Circle::new(at(&p), 4, BLACK.stroke_width(1)))
            .map_err(e)?;
    }
    for servo in &g.servos {
        if let Some(b) = body(&servo.body) {
            root.draw(&Circle::new(
                at(&poses[b].point(&servo.point)),
                4,
                MARKER.filled(),
            ))
            .map_err(e)?;
        }
    }
    let font = ("sans-serif", 17).into_font();
    root.draw(&Text::new(
        format!("{}   t = {t:.3} s", run.label),
        (ox + MARGIN, oy + 8),
        font,
    ))
    .map_err(e)?;
    draw_bars(root, layout, k, run, t)
}

/// The torque bars of run k at time t.
fn draw_bars(root: &Area, layout: &Layout, k: usize, run: &Motion, t: f64) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let step = run.step_at(t);
    for (j, a) in run.geometry.actuators.iter().enumerate() {
        let (l, top, r, bottom) = layout.bar_track(k, j);
        root.draw(&Rectangle::new([(l, top), (r, bottom)], TRACK.filled()))
            .map_err(e)?;
        let mid = (l + r) / 2;
        let (mu, sat) = step.map_or((0.0, false), |n| (run.torques[n][j], run.saturated[n][j]));
        let half = f64::from(r - l) / 2.0;
        let end = mid + ((mu / layout.bar_scale[j]).clamp(-1.0, 1.0) * half).round() as i32;
        let fill = if sat { SATURATED } else { BAR };
        if end != mid {
            root.draw(&Rectangle::new(
                [(mid.min(end), top), (mid.max(end), bottom)],
                fill.filled(),
            ))
            .map_err(e)?;
        }
        root.draw(&PathElement::new(
            vec![(mid, top - 2), (mid, bottom + 2)],
            BLACK.stroke_width(1),
        ))
        .map_err(e)?;
        let (ox, _, _, _) = layout.panels[k];
        let font: TextStyle = ("sans-serif", 13).into_font().into();
        root.draw(&Text::new(
            a.name.clone(),
            (ox + MARGIN, top - 3),
            font.clone(),
        ))
        .map_err(e)?;
        let value = format!("{mu:.1} {}", a.unit);
        let (vw, _) = root.estimate_text_size(&value, &font).map_err(e)?;
        root.draw(&Text::new(value, (l - 8 - vw as i32, top - 3), font))
            .map_err(e)?;
    }
    Ok(())
}

/// The fixed palette of the GIF: white, a grey ramp (text), the curve colours with lighter
/// shades, and the animation's own colours.
fn palette() -> Vec<[u8; 3]> {
    let mut p: Vec<[u8; 3]> = vec![[255, 255, 255], [0, 0, 0]];
    p.extend((1..32).map(|k| [(k * 8) as u8; 3]));
    let mut base: Vec<RGBColor> = PALETTE.to_vec();
    base.extend([BAR, SATURATED, MARKER, TRACK, PATH]);
    for c in base {
        for mix in [1.0, 0.8, 0.6, 0.4, 0.2] {
            let m = |x: u8| (f64::from(x) * mix + 255.0 * (1.0 - mix)).round() as u8;
            p.push([m(c.0), m(c.1), m(c.2)]);
        }
    }
    p.truncate(256);
    p
}

/// Palette indices of an RGB buffer (nearest colour, cached per distinct colour).
fn quantise(rgb: &[u8], pal: &[[u8; 3]], cache: &mut HashMap<[u8; 3], u8>) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|c| {
            let c = [c[0], c[1], c[2]];
            *cache.entry(c).or_insert_with(|| {
                let d = |p: &[u8; 3]| {
                    (0..3)
                        .map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2))
                        .sum::<i32>()
                };
                (0..pal.len()).min_by_key(|&i| d(&pal[i])).unwrap_or(0) as u8
            })
        })
        .collect()
}

/// One frame: its palette indices.
fn frame(layout: &Layout, runs: &[Motion], t: f64, pal: &[[u8; 3]]) -> Result<Vec<u8>, String> {
    let (w, h) = layout.size;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        for (k, run) in runs.iter().enumerate() {
            draw_panel(&root, layout, k, run, t)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(quantise(&buf, pal, &mut HashMap::new()))
}

/// Writes the animated GIF of `runs` to `path` (atomically); returns the layout used and the
/// number of frames.
pub fn animate(
    path: &Path,
    runs: &[Motion],
    opts: &AnimationOptions,
) -> Result<(Layout, usize), String> {
    fonts();
    let (w, h) = opts.size;
    if runs.is_empty() || w < 100 || h < 100 || w > 4096 || h > 4096 {
        return Err(format!(
            "cannot draw {} runs in {w}×{h} pixels (100 to 4096 each way)",
            runs.len()
        ));
    }
    let layout = Layout::new(runs, opts);
    let times = frame_times(runs, opts);
    let pal = palette();
    let flat: Vec<u8> = pal.iter().flatten().copied().collect();
    let mut bytes = Vec::new();
    {
        let mut enc =
            gif::Encoder::new(&mut bytes, w as u16, h as u16, &flat).map_err(|e| e.to_string())?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| e.to_string())?;
        let delay = (100.0 / opts.fps).round().max(1.0) as u16;
        // Frames drawn in parallel, a chunk at a time (memory bounded), written in order.
        for chunk in times.chunks(32) {
            let frames: Vec<Vec<u8>> = chunk
                .par_iter()
                .map(|&t| frame(&layout, runs, t, &pal))
                .collect::<Result<_, _>>()?;
            for indices in frames {
                let f = gif::Frame {
                    width: w as u16,
                    height: h as u16,
                    delay,
                    buffer: indices.into(),
                    ..gif::Frame::default()
                };
                enc.write_frame(&f).map_err(|e| e.to_string())?;
            }
        }
    }
    write_atomic(path, &bytes).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok((layout, times.len()))
}
