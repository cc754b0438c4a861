//! Sharded comparisons: the K-th of N processes runs the settings i (0-based, in the grid's
//! order) with i mod N = K − 1, publishes each setting's directory as it completes and
//! writes a manifest; `servodyn merge` checks the manifests against each other and assembles
//! the comparison. The settings' order is that of `compare` (`--damping` values outermost,
//! then each sweep in the order given, the last varying fastest; with torque limits the
//! limited settings first, then their unlimited twins).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Failure;
use crate::model::mechanism::Mechanism;
use crate::scheme::simulate::{EnergyRecord, Trajectory};

/// Part `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// `K/N` (1 ≤ K ≤ N), or `slurm`: K and N of a Slurm job array, read from the environment
    /// through `env` (`SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` + 1 and
    /// `SLURM_ARRAY_TASK_COUNT`, so `--array=0-3` and `--array=1-4` both give 1/4 … 4/4).
    pub fn parse(text: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<Shard, Failure> {
        let fail = |m: String| Failure::Input(format!("--shard {text}: {m}"));
        if text == "slurm" {
            let var = |name: &str| -> Result<usize, Failure> {
                let v = env(name).ok_or_else(|| {
                    fail(format!("{name} is not set: run it as a task of a Slurm job array (sbatch --array=1-N)"))
                })?;
                v.trim()
                    .parse()
                    .map_err(|_| fail(format!("{name} = `{v}` is not a whole number")))
            };
            let (id, count) = (var("SLURM_ARRAY_TASK_ID")?, var("SLURM_ARRAY_TASK_COUNT")?);
            let min = env("SLURM_ARRAY_TASK_MIN").map_or(Ok(1), |_| var("SLURM_ARRAY_TASK_MIN"))?;
            let index = (id + 1).checked_sub(min).ok_or_else(|| {
                fail(format!(
                    "SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"
                ))
            })?;
            return Self::checked(index, count).map_err(fail);
        }
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| fail("expected K/N, e.g. 2/4, or `slurm`".into()))?;
        let number = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| fail(format!("`{s}` is not a whole number")))
        };
        Self::checked(number(k)?, number(n)?).map_err(fail)
    }

    fn checked(index: usize, count: usize) -> Result<Shard, String> {
        if count == 0 || index == 0 || index > count {
            return Err(format!(
                "part {index} of {count}: expected 1 ≤ K ≤ N (a Slurm array with a step other than 1 is not supported)"
            ));
        }
        Ok(Shard { index, count })
    }

    /// Whether setting `i` (0-based, of the grid's order) belongs to this part.
    pub fn has(&self, i: usize) -> bool {
        i % self.count == self.index - 1
    }

    /// The name of this part's manifest, `shard-K-of-N.toml`.
    pub fn manifest_name(&self) -> String {
        format!("shard-{}-of-{}.toml", self.index, self.count)
    }
}

/// What a shard ran and how: written as `shard-K-of-N.toml` beside its settings'
/// directories; `servodyn merge` rebuilds the comparison from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The scenario file (absolute).
    pub scenario: PathBuf,
    /// `--set` overrides.
    pub set: Vec<String>,
    /// `--damping` values.
    pub damping: Vec<f64>,
    /// `--sweep` arguments.
    pub sweep: Vec<String>,
    /// `--torque-limit` arguments.
    pub torque_limit: Vec<String>,
    /// K.
    pub shard: usize,
    /// N.
    pub of: usize,
    /// Every setting's label, in the grid's order.
    pub labels: Vec<String>,
    /// Every setting's directory name, in the same order.
    pub dirs: Vec<String>,
}

impl Manifest {
    /// The manifest's TOML text.
    pub fn to_toml(&self) -> String {
        let mut text = String::from(
            "# servodyn compare --shard: what this part ran; `servodyn merge` reads it.\n",
        );
        text.push_str(&toml::to_string(self).unwrap_or_default());
        text
    }

    /// Reads a manifest; errors name the file.
    pub fn read(path: &Path) -> Result<Manifest, Failure> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Failure::Input(format!("{}: cannot read: {e}", path.display())))?;
        toml::from_str(&text).map_err(|e| {
            Failure::Input(format!(
                "{}: not a shard manifest: {}",
                path.display(),
                e.message()
            ))
        })
    }

    /// The part it describes.
    pub fn part(&self) -> Shard {
        Shard {
            index: self.shard,
            count: self.of,
        }
    }

    /// Whether two manifests describe parts of the same comparison.
    pub fn same_comparison(&self, other: &Manifest) -> bool {
        let strip = |m: &Manifest| Manifest {
            shard: 0,
            ..m.clone()
        };
        strip(self) == strip(other)
    }
}

/// Reads a CSV file into its header and rows of numbers; errors name the file.
fn read_numbers(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), Failure> {
    crate::output::tables::read_table(path)
        .map(|t| (t.header, t.rows))
        .map_err(Failure::Input)
}

/// What the comparison figures need of a setting's run, read back from its directory: the
/// energy records (`energy.csv`), the torques and saturation of every step (`torques.csv`),
/// and the servo errors of every written state (`states.csv`). No coordinates are read:
/// `q` and `v` stay empty.
pub fn read_run(dir: &Path, mech: &Mechanism) -> Result<(Trajectory, Vec<Vec<f64>>), Failure> {
    let (header, rows) = read_numbers(&dir.join("energy.csv"))?;
    let col = |h: &[String], name: &str, file: &str| {
        h.iter().position(|x| x == name).ok_or_else(|| {
            Failure::Input(format!("{}: no column `{name}`", dir.join(file).display()))
        })
    };
    let at: Vec<usize> = [
        "t",
        "kinetic",
        "potential",
        "dissipated",
        "input_work",
        "residual",
    ]
    .iter()
    .map(|name| col(&header, name, "energy.csv"))
    .collect::<Result<_, _>>()?;
    let mut traj = Trajectory {
        energy: rows
            .iter()
            .map(|r| EnergyRecord {
                t: r[at[0]],
                kinetic: r[at[1]],
                potential: r[at[2]],
                dissipated: r[at[3]],
                input_work: r[at[4]],
                residual: r[at[5]],
            })
            .collect(),
        ..Trajectory::default()
    };
    let actuators = &mech.system.actuators;
    if !actuators.is_empty() {
        let (header, rows) = read_numbers(&dir.join("torques.csv"))?;
        let mu: Vec<usize> = actuators
            .iter()
            .map(|a| col(&header, &a.name, "torques.csv"))
            .collect::<Result<_, _>>()?;
        let saturated: Vec<Option<usize>> = actuators
            .iter()
            .map(|a| {
                header
                    .iter()
                    .position(|h| *h == format!("{}.saturated", a.name))
            })
            .collect();
        for r in &rows {
            traj.torques.push(mu.iter().map(|&c| r[c]).collect());
            traj.saturated.push(
                saturated
                    .iter()
                    .map(|c| c.is_some_and(|c| r[c] != 0.0))
                    .collect(),
            );
        }
    }
    let (header, rows) = read_numbers(&dir.join("states.csv"))?;
    let errors: Vec<usize> = mech
        .system
        .servos
        .iter()
        .map(|s| col(&header, &format!("{}.error", s.name()), "states.csv"))
        .collect::<Result<_, _>>()?;
    let errors = rows
        .iter()
        .map(|r| errors.iter().map(|&c| r[c]).collect())
        .collect();
    Ok((traj, errors))
}
