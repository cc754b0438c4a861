//! PNG figures with plotters: line charts in stacked panels, and stroboscopic pictures of a
//! planar mechanism. Text uses the embedded DejaVu Sans (no system fonts needed); see
//! `licenses/DejaVu-LICENSE.txt`.

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::output::tables::write_atomic;

/// Colours of successive curves (colour-blind friendly, distinct in print).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
];

/// One curve: a label for the legend and its points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// The (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Index into [`PALETTE`].
    pub color: usize,
    /// Drawn dashed (e.g. a reference or a sum).
    pub dashed: bool,
}

/// One panel of a figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel caption.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
}

pub(crate) fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure here would only show as missing text.
        let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// Tick labels without "-0" and with a sensible number of digits; `span` is the axis range
/// (a tick that is zero up to rounding of the range, say -1e-16 on a unit axis, reads 0).
fn tick(v: &f64, span: f64) -> String {
    let v = if v.abs() <= 1e-9 * span.abs() {
        0.0
    } else {
        *v
    };
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s == "-0" { "0".into() } else { s }
    }
}

/// Encodes an RGB buffer as PNG and writes it atomically.
fn save_png(path: &Path, buf: &[u8], w: u32, h: u32) -> Result<(), String> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(buf).map_err(|e| e.to_string())?;
    }
    write_atomic(path, &bytes).map_err(|e| format!("{}: {e}", path.display()))
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend box of a chart, in its upper left corner.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 15))
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()
        .map_err(|e| e.to_string())
}

/// A figure of panels stacked vertically under a common title.
pub fn panels(path: &Path, title: &str, panels: &[Panel]) -> Result<(), String> {
    fonts();
    let (w, h) = (1000u32, 80 + 340 * panels.len().max(1) as u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(title, ("sans-serif", 26, FontStyle::Bold))
            .map_err(|e| e.to_string())?;
        for (area, panel) in root
            .split_evenly((panels.len().max(1), 1))
            .iter()
            .zip(panels)
        {
            draw_panel(area, panel)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    save_png(path, &buf, w, h)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let all = || panel.series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = range(all().map(|p| p.0));
    let (y0, y1) = range(all().map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&|v| tick(v, x1 - x0))
        .y_label_formatter(&|v| tick(v, y1 - y0))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    for s in &panel.series {
        let color = PALETTE[s.color % PALETTE.len()];
        let style = color.stroke_width(2);
        let points = s.points.clone();
        // Solid curves as separate segments: a thick polyline's joins at near-reversals (a
        // chattering torque, a path in the torque-speed plane) draw long miter spikes.
        let drawn = if s.dashed {
            chart.draw_series(DashedLineSeries::new(points, 10, 6, style))
        } else {
            chart.draw_series(
                points
                    .windows(2)
                    .map(|w| PathElement::new(vec![w[0], w[1]], style)),
            )
        }
        .map_err(|e| e.to_string())?;
        if !s.label.is_empty() {
            drawn.label(s.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
            });
        }
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        legend(&mut chart)?;
    }
    Ok(())
}

/// A snapshot of the mechanism: polylines in world coordinates, each tagged with its body's
/// index (which picks the colour).
pub type Frame = Vec<(usize, Vec<(f64, f64)>)>;

/// A stroboscopic picture: links at regular times (faint), the final position (bold), the
/// prescribed path and the path actually followed.
pub struct Strobe {
    /// Figure title.
    pub title: String,
    /// The mechanism at successive times; the last is drawn bold.
    pub frames: Vec<Frame>,
    /// The prescribed path (may be empty).
    pub target: Vec<(f64, f64)>,
    /// The path of the servo point (may be empty).
    pub followed: Vec<(f64, f64)>,
    /// The legend entry of `followed`.
    pub followed_label: String,
    /// Axis labels (x, y) with units.
    pub axes: (String, String),
}

/// Draws a stroboscopic picture as a PNG at `path` (written atomically).
pub fn strobe(path: &Path, s: &Strobe) -> Result<(), String> {
    fonts();
    let (w, h) = (900u32, 900u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let points = s
            .frames
            .iter()
            .flatten()
            .flat_map(|(_, line)| line)
            .chain(&s.target)
            .chain(&s.followed)
            .copied()
            .chain(std::iter::once((0.0, 0.0)));
        let (xs, ys): (Vec<f64>, Vec<f64>) = points.unzip();
        let (mut x0, mut x1) = range(xs.into_iter());
        let (mut y0, mut y1) = range(ys.into_iter());
        // Equal scales on both axes: widen the narrower range.
        let (dx, dy) = (x1 - x0, y1 - y0);
        if dx > dy {
            let c = 0.5 * (y0 + y1);
            (y0, y1) = (c - 0.5 * dx, c + 0.5 * dx);
        } else {
            let c = 0.5 * (x0 + x1);
            (x0, x1) = (c - 0.5 * dy, c + 0.5 * dy);
        }
        let mut chart = ChartBuilder::on(&root)
            .caption(&s.title, ("sans-serif", 22, FontStyle::Bold))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(s.axes.0.as_str())
            .y_desc(s.axes.1.as_str())
            .x_label_formatter(&|v| tick(v, x1 - x0))
            .y_label_formatter(&|v| tick(v, y1 - y0))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        let last = s.frames.len().saturating_sub(1);
        for (k, frame) in s.frames.iter().enumerate() {
            let final_frame = k == last;
            for (b, link) in frame {
                let color = PALETTE[b % PALETTE.len()];
                let style = if final_frame {
                    color.stroke_width(5)
                } else {
                    color.mix(0.35).stroke_width(2)
                };
                chart
                    .draw_series(LineSeries::new(link.clone(), style))
                    .map_err(|e| e.to_string())?;
                if final_frame {
                    chart
                        .draw_series(link.iter().map(|&p| Circle::new(p, 5, BLACK.filled())))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        if !s.followed.is_empty() {
            let red = RGBColor(200, 0, 0);
            chart
                .draw_series(LineSeries::new(s.followed.clone(), red.stroke_width(3)))
                .map_err(|e| e.to_string())?
                .label(s.followed_label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], red.stroke_width(3))
                });
        }
        if !s.target.is_empty() {
            chart
                .draw_series(DashedLineSeries::new(
                    s.target.clone(),
                    8,
                    6,
                    BLACK.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("prescribed path")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2))
                });
        }
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                (0.0, 0.0),
                9,
                BLACK.filled(),
            )))
            .map_err(|e| e.to_string())?;
        if !s.target.is_empty() || !s.followed.is_empty() {
            legend(&mut chart)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    save_png(path, &buf, w, h)
}
