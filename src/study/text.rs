//! The text of reports: the model, the comparison table, the check of a servo problem and
//! what a failed servo run means. Lines are returned; the binary prints them.

use std::fmt::Write as _;

use super::{Completed, Failure};
use crate::analysis::internal::{Verdict, internal_dynamics};
use crate::analysis::percussion::passive_links;
use crate::analysis::summary::Summary;
use crate::model::forces::friction::FrictionLaw;
use crate::model::mechanism::CoordinateKind;
use crate::output::tables::csv_text;
use crate::scenario::Scenario;
use crate::scheme::simulate::Trajectory;

/// The lines describing a scenario's model and its consistent start.
pub fn model_lines(s: &Scenario) -> Vec<String> {
    let m = &s.mechanism;
    let mut out = vec![format!("scenario   {}", s.file)];
    if let Some(d) = &s.spec.description {
        out.push(format!("           {d}"));
    }
    // Only the kinds the model has, each counted in the singular or the plural.
    let count =
        |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let parts: Vec<String> = [
        (m.bodies.len(), "planar body", "planar bodies"),
        (m.spatial.len(), "spatial body", "spatial bodies"),
        (m.particles.len(), "particle", "particles"),
        (
            m.coordinates.len(),
            "augmented coordinate",
            "augmented coordinates",
        ),
        (m.system.actuators.len(), "actuator", "actuators"),
        (m.system.servo_count(), "servo equation", "servo equations"),
    ]
    .into_iter()
    .filter(|&(n, ..)| n > 0)
    .map(|(n, one, many)| count(n, one, many))
    .collect();
    out.push(format!(
        "model      {}; {}, {}",
        parts.join(", "),
        count(m.system.dim(), "coordinate", "coordinates"),
        count(m.system.constraint_count(), "constraint", "constraints")
    ));
    let friction: Vec<String> = m
        .coordinates
        .iter()
        .filter(|c| !c.friction.is_empty())
        .map(|c| {
            let laws: Vec<String> = c.friction.iter().map(|l| describe(l, c.kind)).collect();
            format!("{}: {}", c.joint, laws.join(" + "))
        })
        .collect();
    if !friction.is_empty() {
        out.push(format!("friction   {}", friction.join("; ")));
    }
    for s in &m.start_moves {
        let (name, kind) = (&s.coordinate.joint, s.coordinate.kind);
        let (before, after) = (s.before, s.after);
        out.push(match kind {
            CoordinateKind::Angle => format!(
                "start      {name}: {:.4}° → {:.4}° (moved {:+.4}°) to start on the path",
                before.to_degrees(),
                after.to_degrees(),
                (after - before).to_degrees()
            ),
            CoordinateKind::Slide => format!(
                "start      {name}: {before:.6} m → {after:.6} m (moved {:+.6} m) to start on the path",
                after - before
            ),
        });
    }
    out
}

/// A friction law with the units of the coordinate it acts on.
fn describe(law: &FrictionLaw, kind: CoordinateKind) -> String {
    let (load, rate, damping) = (kind.load_unit(), kind.rate_unit(), kind.damping_unit());
    match *law {
        FrictionLaw::Viscous { d } => format!("viscous d = {d} {damping}"),
        FrictionLaw::Coulomb { coulomb, smoothing } => {
            format!("Coulomb {coulomb} {load} (smoothing {smoothing} {rate})")
        }
        FrictionLaw::Stribeck {
            coulomb,
            static_peak,
            stribeck_rate,
            d,
            smoothing,
        } => format!(
            "Stribeck {coulomb} {load}, peak {static_peak} {load} over {stribeck_rate} {rate}, d = {d} {damping} (smoothing {smoothing} {rate})"
        ),
    }
}

/// One row of the comparison per summary figure: its name and its value for every run.
fn summary_rows(runs: &[(String, Completed)]) -> Vec<(String, Vec<f64>)> {
    let summaries: Vec<Summary> = runs.iter().map(|r| r.1.summary()).collect();
    let mut rows: Vec<(String, Vec<f64>)> = Vec::new();
    let first = &summaries[0];
    for (j, a) in first.actuators.iter().enumerate() {
        rows.push((
            format!("{} peak [{}]", a.name, a.unit),
            summaries.iter().map(|s| s.actuators[j].peak).collect(),
        ));
        rows.push((
            format!("{} RMS [{}]", a.name, a.unit),
            summaries.iter().map(|s| s.actuators[j].rms).collect(),
        ));
    }
    for (j, a) in first.actuators.iter().enumerate() {
        if summaries.iter().any(|s| s.actuators[j].limit.is_some()) {
            rows.push((
                format!("{} saturated [s]", a.name),
                summaries
                    .iter()
                    .map(|s| s.actuators[j].saturated_time)
                    .collect(),
            ));
        }
    }
    rows.push((
        "input work W [J]".into(),
        summaries.iter().map(|s| s.input_work).collect(),
    ));
    rows.push((
        "dissipated A_D [J]".into(),
        summaries.iter().map(|s| s.dissipated).collect(),
    ));
    rows.push((
        "final H [J]".into(),
        summaries.iter().map(|s| s.final_hamiltonian).collect(),
    ));
    if first.max_servo_error.is_some() {
        rows.push((
            "max servo error [m]".into(),
            summaries
                .iter()
                .map(|s| s.max_servo_error.unwrap_or(f64::NAN))
                .collect(),
        ));
    }
    rows.push((
        "max |R_n| [J]".into(),
        summaries.iter().map(|s| s.max_residual).collect(),
    ));
    for (k, (c, _)) in first.final_coordinates.iter().enumerate() {
        rows.push((
            format!("final {} [{}]", c.joint, c.kind.table_unit()),
            summaries
                .iter()
                .map(|s| c.kind.in_table_unit(s.final_coordinates[k].1))
                .collect(),
        ));
    }
    rows
}

/// The side-by-side table of summaries as text, and as the CSV of `summary.csv` (one row
/// per setting: its label, its status, its figures).
pub fn summary_table(runs: &[(String, Completed)], status: &[String]) -> (String, Vec<u8>) {
    let rows = summary_rows(runs);
    let width = runs
        .iter()
        .map(|r| r.0.chars().count() + 2)
        .chain(status.iter().map(|s| s.chars().count() + 2))
        .fold(16, usize::max);
    let mut text = String::new();
    let _ = write!(text, "{:<24}", "");
    for (label, _) in runs {
        let _ = write!(text, "{label:>width$}");
    }
    text.push('\n');
    let _ = write!(text, "{:<24}", "status");
    for s in status {
        let _ = write!(text, "{s:>width$}");
    }
    text.push('\n');
    for (name, values) in &rows {
        let _ = write!(text, "{name:<24}");
        for v in values {
            let cell = if v.abs() != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e7) {
                format!("{v:.3e}")
            } else {
                format!("{v:.3}")
            };
            let _ = write!(text, "{cell:>width$}");
        }
        text.push('\n');
    }
    let mut header = vec!["setting".to_string(), "status".to_string()];
    header.extend(rows.iter().map(|r| r.0.clone()));
    let records: Vec<Vec<String>> = runs
        .iter()
        .zip(status)
        .enumerate()
        .map(|(k, ((label, _), s))| {
            [label.clone(), s.clone()]
                .into_iter()
                .chain(rows.iter().map(|r| format!("{:e}", r.1[k])))
                .collect()
        })
        .collect();
    (text, csv_text(&header, &records))
}

/// What a failed servo run means, from the internal dynamics at the start and at the last
/// state reached: unstable internal dynamics, a singular servo/actuator coupling (with the
/// actuated joints that are nearly straight or folded), or else the workspace; and where to
/// look further.
pub fn servo_failure_hint(scn: &Scenario, partial: &Trajectory) -> String {
    let m = &scn.mechanism;
    let analyse = |q: &[f64], v: &[f64], t: f64| {
        internal_dynamics(&m.system, q, v, t, scn.grid.dt, scn.newton).ok()
    };
    let start = analyse(&m.q0, &m.v0, scn.grid.start);
    // The latest state (of the last few) from which the analysis's own step still converges.
    let (last, last_t, last_q) = (0..partial.len().min(6))
        .map(|back| partial.len() - 1 - back)
        .find_map(|n| {
            let t = partial.energy[n].t;
            analyse(&partial.q[n], &partial.v[n], t).map(|id| (Some(id), t, partial.q[n].clone()))
        })
        .unwrap_or((None, scn.grid.start, m.q0.clone()));
    let check = format!(
        "run `servodyn check {}` (with the same --set options) for the analysis",
        scn.file
    );
    if let Some(id) = start.as_ref().filter(|id| id.verdict == Verdict::Unstable) {
        return format!(
            "\nthe internal dynamics of this servo problem are unstable (growth rate {:+.3} 1/s at the start): what the servo constraints leave free diverges, e.g. a servo point beyond the passive link's centre of percussion; {check}",
            id.growth_rate
        );
    }
    let coupling = last.as_ref().map_or(f64::NAN, |id| id.coupling);
    if coupling < 1e-2 {
        let q = &last_q;
        let bent: Vec<String> = m
            .coordinates
            .iter()
            .filter(|c| c.kind == CoordinateKind::Angle)
            .filter_map(|joint| {
                let theta = q[joint.coordinate];
                let off = theta.sin().abs().asin().to_degrees();
                (off < 10.0).then(|| format!("`{}` at {:.1}°", joint.joint, theta.to_degrees()))
            })
            .collect();
        let which = if bent.is_empty() {
            String::new()
        } else {
            format!(
                " (joints nearly straight or folded: {}; links in line: the servo point is reaching the edge of the workspace)",
                bent.join(", ")
            )
        };
        return format!(
            "\nat t = {last_t:.4} s the actuators hardly move the servo point any more (servo/actuator coupling {coupling:.1e}, a singular configuration){which}; {check}"
        );
    }
    if let Some(id) = last.as_ref().filter(|id| id.verdict == Verdict::Unstable) {
        return format!(
            "\nat t = {last_t:.4} s the internal dynamics have become unstable (growth rate {:+.3} 1/s): the mechanism is being pulled out of shape, e.g. the servo point is leaving the workspace; {check}",
            id.growth_rate
        );
    }
    format!(
        "\nthe servo path may leave the mechanism's workspace or drive it into a singular configuration (check the path's points and times); {check}"
    )
}

/// The lines of `servodyn check`: the model, the consistent start, the internal dynamics of
/// the servo problem and a verdict.
pub fn check_lines(scn: &Scenario) -> Result<Vec<String>, Failure> {
    let m = &scn.mechanism;
    let sys = &m.system;
    let mut out = model_lines(scn);
    let (n, c) = (sys.dim(), sys.constraint_count());
    out.push(format!(
        "freedom    {} degrees of freedom (coordinates − constraints); {} servo equations, {} actuators",
        n as i64 - c as i64,
        sys.servo_count(),
        sys.actuators.len()
    ));
    if sys.servos.is_empty() {
        out.push("verdict    no servo constraints: a forward simulation, nothing to follow".into());
        return Ok(out);
    }
    if sys.actuators.len() > sys.servo_count() {
        out.push("verdict    not analysed: with more actuators than servo equations each step takes the torques of least weighted norm, and the internal dynamics of that choice are not analysed yet (run the scenario to see whether it follows the path)".into());
        return Ok(out);
    }
    let id = internal_dynamics(sys, &m.q0, &m.v0, scn.grid.start, scn.grid.dt, scn.newton)
        .map_err(|e| Failure::Run(format!("{}: the first step fails: {e}", scn.file)))?;
    if id.dimension == 0 {
        out.push("internal   none: the servo constraints prescribe the whole motion (as many servo equations as degrees of freedom)".into());
        out.push("verdict    stable: nothing is left free; the path can be followed while the coupling stays regular".into());
        return Ok(out);
    }
    out.push(format!(
        "internal   {} internal states (what the servo constraints leave free)",
        id.dimension
    ));
    for (re, im) in &id.multipliers {
        let r = (re * re + im * im).sqrt();
        out.push(format!(
            "           multiplier |μ| = {r:.9}, arg μ = {:.5} rad, rate ln|μ|/Δt = {:+.4} 1/s",
            im.atan2(*re),
            r.ln() / scn.grid.dt
        ));
    }
    let horizon = scn.grid.steps as f64 * scn.grid.dt;
    out.push(format!(
        "growth     {:+.4} 1/s: a deviation is multiplied by e^(rate·T) = {:.3e} over the run's {horizon} s",
        id.growth_rate,
        (id.growth_rate * horizon).exp()
    ));
    out.push(format!(
        "coupling   smallest/largest singular value of the servo/actuator coupling = {:.3e}{}",
        id.coupling,
        if id.coupling < 1e-6 {
            " (singular: some actuator combination does not move the servo point)"
        } else {
            ""
        }
    ));
    // Planar chains with a passive joint carrying the servo point's body: its stable range.
    for p in passive_links(m) {
        out.push(format!(
            "passive    joint `{}` carries `{}` freely: servo points on the line from the joint through the centre of mass are stable from the joint up to the centre of percussion, {:.4} m from the joint",
            p.joint, p.body, p.centre_of_percussion
        ));
        out.push(format!(
            "           the servo point of `{}` sits {:.4} m along that line{} — {}",
            p.servo,
            p.along,
            if p.off > 1e-9 { format!(" and {:.4} m off it", p.off) } else { String::new() },
            if p.inside() { "inside the stable range" } else { "beyond the centre of percussion: the internal dynamics are unstable (non-minimum phase)" }
        ));
    }
    let words = match id.verdict {
        Verdict::Stable => "stable: deviations of the free motion decay; the path can be followed".to_string(),
        Verdict::Marginal => "marginally stable: the free motion oscillates without decay (no damping); the path can be followed, deviations persist".to_string(),
        Verdict::Unstable => format!(
            "unstable: the free motion grows by e^({:.3} t); following the path forward in time fails once deviations grow (try a servo point nearer the passive joint, more friction, or a shorter manoeuvre)",
            id.growth_rate
        ),
    };
    out.push(format!("verdict    {words}"));
    Ok(out)
}
