//! The motions an animation shows: from runs in memory, or read back from a run directory
//! (its `geometry.toml`, `states.csv` and `torques.csv`) or from a comparison's directory
//! (its settings in the order of its `summary.csv`).

use std::path::{Path, PathBuf};

use super::{Completed, Failure, GEOMETRY};
use crate::output::animation::Motion;
use crate::output::geometry::Geometry;
use crate::output::tables::{read_table, states_table, torques_table};

/// The motion of a run in memory.
pub fn motion_of(done: &Completed, label: &str) -> Result<Motion, Failure> {
    let m = &done.scenario.mechanism;
    let states = states_table(m, &m.system.servos, &done.trajectory, None);
    let torques = torques_table(m, &done.trajectory);
    Motion::from_tables(label, Geometry::of(m), &states, Some(&torques)).map_err(Failure::Input)
}

/// The motion of the run written in `dir`, labelled by its setting (in a comparison) or by
/// the directory's name.
pub fn motion_from_dir(dir: &Path) -> Result<Motion, Failure> {
    let file = dir.join(GEOMETRY);
    let text = std::fs::read_to_string(&file).map_err(|e| {
        Failure::Input(format!(
            "{}: cannot read ({e}): a run directory of `servodyn run` or `compare` holds it beside states.csv",
            file.display()
        ))
    })?;
    let geometry =
        Geometry::from_toml(&text, &file.display().to_string()).map_err(Failure::Input)?;
    let states = read_table(&dir.join("states.csv")).map_err(Failure::Input)?;
    let torques = if geometry.actuators.is_empty() {
        None
    } else {
        Some(read_table(&dir.join("torques.csv")).map_err(Failure::Input)?)
    };
    let label = geometry.label.clone().unwrap_or_else(|| {
        dir.file_name()
            .map_or("run".into(), |n| n.to_string_lossy().into_owned())
    });
    let at = |e: String| Failure::Input(format!("{}: {e}", dir.display()));
    Motion::from_tables(&label, geometry, &states, torques.as_ref()).map_err(at)
}

/// Settings an animation shows side by side without a choice.
pub const MAX_PANELS: usize = 6;

/// The motions of `dir`: one run, or the settings of a comparison (all up to
/// [`MAX_PANELS`], else those `pick` names by directory name or label).
pub fn motions(dir: &Path, pick: &[String]) -> Result<Vec<Motion>, Failure> {
    if dir.join(GEOMETRY).is_file() {
        return Ok(vec![motion_from_dir(dir)?]);
    }
    if !dir.join("summary.csv").is_file() {
        return Err(Failure::Input(format!(
            "{}: neither a run directory (geometry.toml and states.csv) nor a comparison (summary.csv and a directory per setting): animate the --out directory of `servodyn run` or `servodyn compare`",
            dir.display()
        )));
    }
    let order = read_labels(&dir.join("summary.csv"))?;
    let mut settings: Vec<(usize, PathBuf, Motion)> = Vec::new();
    let entries = std::fs::read_dir(dir)
        .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", dir.display())))?;
    for e in entries.flatten() {
        let path = e.path();
        if !path.join(GEOMETRY).is_file() {
            continue;
        }
        let name = e.file_name().to_string_lossy().into_owned();
        let motion = motion_from_dir(&path)?;
        let rank = order
            .iter()
            .position(|l| *l == motion.label)
            .unwrap_or(usize::MAX);
        let wanted = pick.is_empty() || pick.iter().any(|p| *p == name || *p == motion.label);
        if wanted {
            settings.push((rank, path, motion));
        }
    }
    settings.sort_by(|a, b| (a.0, &a.1).cmp(&(b.0, &b.1)));
    if let Some(p) = pick.iter().find(|p| {
        !settings
            .iter()
            .any(|s| s.2.label == **p || s.1.ends_with(p.as_str()))
    }) {
        return Err(Failure::Input(format!(
            "--setting {p}: no such setting in {} (give a setting's directory name or label)",
            dir.display()
        )));
    }
    if settings.is_empty() {
        return Err(Failure::Input(format!(
            "{}: no setting directory with geometry.toml (written by an older servodyn? run the comparison again)",
            dir.display()
        )));
    }
    if settings.len() > MAX_PANELS {
        return Err(Failure::Input(format!(
            "{}: {} settings are too many to show side by side: choose up to {MAX_PANELS} with --setting DIR (repeatable)",
            dir.display(),
            settings.len()
        )));
    }
    Ok(settings.into_iter().map(|s| s.2).collect())
}

/// The `setting` column of a comparison's summary.csv.
fn read_labels(path: &Path) -> Result<Vec<String>, Failure> {
    let bad = |e: String| Failure::Input(format!("{}: {e}", path.display()));
    let mut r = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    r.records()
        .map(|x| {
            x.map(|x| x.get(0).unwrap_or_default().to_string())
                .map_err(|e| bad(e.to_string()))
        })
        .collect()
}
