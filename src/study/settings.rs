//! The settings of a comparison and torque limits, as typed values acting on a parsed
//! scenario: a setting sets keys on a copy of the scenario's table (damping values on every
//! joint coordinate's friction, sweeps on any key) and is built once; torque limits act on
//! the built mechanism's actuators.

use super::Failure;
use crate::math::num;
use crate::model::mechanism::Mechanism;
use crate::scenario::overrides::parse_value;
use crate::scenario::{Scenario, resolve_key, set_value};

/// One swept key and its values (as written, for labels, and as TOML values).
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The sweep as written, `KEY=V1,V2,…`, for messages.
    pub arg: String,
    /// The dotted key; it may start with an entry's name.
    pub key: String,
    /// The values: their text and their TOML value.
    pub values: Vec<(String, toml::Value)>,
}

impl Sweep {
    /// Parses `KEY=V1,V2,…` (commas inside brackets, braces and quotes belong to a value).
    pub fn parse(arg: &str) -> Result<Sweep, Failure> {
        let fail = |m: &str| Failure::Input(format!("--sweep {arg}: {m}"));
        let (key, list) = arg
            .split_once('=')
            .ok_or_else(|| fail("expected KEY=V1,V2,…, e.g. joint3.friction.d=0,500,1000"))?;
        let values: Vec<(String, toml::Value)> = split_values(list)
            .into_iter()
            .map(|v| {
                parse_value(&v)
                    .map(|value| (v, value))
                    .map_err(|m| fail(&m))
            })
            .collect::<Result<_, _>>()?;
        if values.is_empty() {
            return Err(fail("no values"));
        }
        Ok(Sweep {
            arg: arg.to_string(),
            key: key.trim().to_string(),
            values,
        })
    }

    /// The sweeps of a scenario's `[compare]` section.
    pub fn from_spec(spec: &crate::scenario::file::SweepSpec) -> Sweep {
        let values: Vec<(String, toml::Value)> = spec
            .values
            .iter()
            .map(|v| (v.to_string(), v.clone()))
            .collect();
        let texts: Vec<&str> = values.iter().map(|v| v.0.as_str()).collect();
        Sweep {
            arg: format!("{}={}", spec.key, texts.join(",")),
            key: spec.key.clone(),
            values,
        }
    }
}

/// Splits `V1,V2,…` at the commas outside brackets, braces and quotes.
fn split_values(list: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quoted) = (Vec::new(), String::new(), 0i32, false);
    for c in list.chars() {
        match c {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if depth == 0 && !quoted => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out.into_iter().filter(|v| !v.is_empty()).collect()
}

/// One setting of a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The label in tables and legends, e.g. `d = 3000`.
    pub label: String,
    /// The setting's output subdirectory.
    pub dir: String,
    /// The keys set on a copy of the base scenario's table, in order.
    pub values: Vec<(String, toml::Value)>,
    /// The options that made it (`--sweep KEY=…`, `--damping …`), for messages.
    pub origin: Vec<String>,
    /// Run with the actuators' torque limits dropped.
    pub unlimited: bool,
}

impl Setting {
    /// The base scenario with this setting's keys set, built; torque limits dropped when the
    /// setting is unlimited.
    pub fn build(&self, base: &Scenario) -> Result<Scenario, Failure> {
        let mut s = base
            .patched(|table| {
                for (key, value) in &self.values {
                    set_value(table, key, value.clone()).map_err(|e| format!("{key}: {e}"))?;
                }
                Ok(())
            })
            .map_err(|e| {
                Failure::Input(format!(
                    "{}: setting `{}`: {e}",
                    self.origin.join(", "),
                    self.label
                ))
            })?;
        if self.unlimited {
            s.mechanism.system.actuators.iter_mut().for_each(|a| {
                a.limit = None;
                a.envelope = None;
            });
        }
        Ok(s)
    }
}

/// The keys that give every joint coordinate the viscous friction `d`.
pub fn damping_values(mech: &Mechanism, d: f64) -> Vec<(String, toml::Value)> {
    mech.coordinates
        .iter()
        .flat_map(|c| {
            // The joint's name alone selects it among planar and spatial joints.
            [
                (
                    format!("{}.friction.law", c.joint),
                    toml::Value::String("viscous".into()),
                ),
                (format!("{}.friction.d", c.joint), toml::Value::Float(d)),
            ]
        })
        .collect()
}

/// A directory name from a label: letters, digits, `.`, `-` kept, runs of others as `_`.
fn dir_name(label: &str) -> String {
    let mut out = String::new();
    for c in label.chars() {
        if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

/// The settings of a comparison: every combination of the damping values (viscous friction
/// on every joint coordinate) and the sweeps; without either, the scenario's `[compare]`
/// section.
pub fn comparison_settings(
    base: &Scenario,
    damping: &[f64],
    sweeps: &[Sweep],
) -> Result<Vec<Setting>, Failure> {
    let (mut damping, mut sweeps) = (damping.to_vec(), sweeps.to_vec());
    if damping.is_empty()
        && sweeps.is_empty()
        && let Some(c) = &base.spec.compare
    {
        damping = c.damping.clone().unwrap_or_default();
        sweeps = c.sweep.iter().map(Sweep::from_spec).collect();
    }
    if damping.is_empty() && sweeps.is_empty() {
        return Err(Failure::Input(format!(
            "{}: nothing to compare: give --damping D,D,… or --sweep KEY=V1,V2,… (or a [compare] section in the scenario)",
            base.file
        )));
    }
    for (i, sweep) in sweeps.iter().enumerate() {
        let key = resolve_key(&base.table, &sweep.key);
        if let Some(other) = sweeps[..i]
            .iter()
            .find(|o| resolve_key(&base.table, &o.key) == key)
        {
            return Err(Failure::Input(format!(
                "--sweep {}: the key `{key}` is swept twice (also by --sweep {}); give all its values in one sweep",
                sweep.arg, other.arg
            )));
        }
    }
    let mut dims = Vec::new();
    if !damping.is_empty() {
        dims.push(damping_dimension(base, &damping)?);
    }
    for sweep in &sweeps {
        dims.push(
            sweep
                .values
                .iter()
                .map(|(text, v)| Entry {
                    label: format!("{} = {text}", sweep.key),
                    values: vec![(sweep.key.clone(), v.clone())],
                    origin: format!("--sweep {}", sweep.arg),
                })
                .collect(),
        );
    }
    Ok(combine(&dims))
}

/// One value of one dimension of a comparison.
#[derive(Clone)]
struct Entry {
    label: String,
    values: Vec<(String, toml::Value)>,
    origin: String,
}

type Dimension = Vec<Entry>;

/// One label and key list per damping value.
fn damping_dimension(base: &Scenario, damping: &[f64]) -> Result<Dimension, Failure> {
    if base.mechanism.coordinates.is_empty() {
        return Err(Failure::Input(format!(
            "{}: --damping sets the friction of joint coordinates, and this scenario has none",
            base.file
        )));
    }
    damping
        .iter()
        .map(|&d| {
            if !(d.is_finite() && d >= 0.0) {
                return Err(Failure::Input(format!(
                    "--damping: {} is not a friction coefficient ≥ 0",
                    num(d)
                )));
            }
            Ok(Entry {
                label: format!("d = {d}"),
                values: damping_values(&base.mechanism, d),
                origin: "--damping".into(),
            })
        })
        .collect()
}

/// Every combination of one entry per dimension, labels joined by ", ".
fn combine(dims: &[Dimension]) -> Vec<Setting> {
    let mut combos: Vec<Vec<&Entry>> = vec![Vec::new()];
    for dim in dims {
        combos = combos
            .iter()
            .flat_map(|combo| {
                dim.iter().map(move |e| {
                    let mut combo = combo.clone();
                    combo.push(e);
                    combo
                })
            })
            .collect();
    }
    let mut out: Vec<Setting> = Vec::new();
    for combo in combos {
        let labels: Vec<&str> = combo.iter().map(|e| e.label.as_str()).collect();
        let label = labels.join(", ");
        let mut dir = dir_name(&label);
        if out.iter().any(|s| s.dir == dir) {
            dir = format!("{dir}_{}", out.len());
        }
        out.push(Setting {
            label,
            dir,
            values: combo
                .iter()
                .flat_map(|e| e.values.iter().cloned())
                .collect(),
            origin: combo.iter().map(|e| e.origin.clone()).collect(),
            unlimited: false,
        });
    }
    out
}

/// A `--torque-limit`: bounds [lo, hi] on one actuator, or on every actuator.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueLimit {
    /// The actuator, or `None` for every actuator.
    pub actuator: Option<String>,
    /// The bounds.
    pub bounds: [f64; 2],
    /// The argument as given, for messages.
    pub arg: String,
}

impl TorqueLimit {
    /// Parses `L` (±L on every actuator), `NAME=L` or `NAME=LO:HI` (either bound may be `inf`
    /// or `-inf`).
    pub fn parse(arg: &str) -> Result<TorqueLimit, Failure> {
        let fail = |m: String| Failure::Input(format!("--torque-limit {arg}: {m}"));
        let (actuator, value) = match arg.split_once('=') {
            Some((name, v)) => (Some(name.to_string()), v),
            None => (None, arg),
        };
        let number = |t: &str| -> Result<f64, Failure> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| !v.is_nan())
                .ok_or_else(|| fail(format!("`{t}` is not a number")))
        };
        let bounds = match value.split_once(':') {
            Some((lo, hi)) => {
                let (lo, hi) = (number(lo)?, number(hi)?);
                if lo > hi {
                    return Err(fail(format!(
                        "the lower bound {} is above the upper bound {}",
                        num(lo),
                        num(hi)
                    )));
                }
                [lo, hi]
            }
            None => {
                let l = number(value)?;
                if l <= 0.0 {
                    return Err(fail(format!(
                        "a symmetric limit must be positive, got {}",
                        num(l)
                    )));
                }
                [-l, l]
            }
        };
        Ok(TorqueLimit {
            actuator,
            bounds,
            arg: arg.to_string(),
        })
    }

    /// Sets the bounds on the mechanism's actuators (in the order given, later ones win).
    pub fn apply_all(limits: &[TorqueLimit], mech: &mut Mechanism) -> Result<(), Failure> {
        let actuators = &mut mech.system.actuators;
        for limit in limits {
            let fail = |m: String| Failure::Input(format!("--torque-limit {}: {m}", limit.arg));
            if actuators.is_empty() {
                return Err(fail("the scenario has no actuators".into()));
            }
            let names: Vec<String> = actuators.iter().map(|a| a.name.clone()).collect();
            match &limit.actuator {
                Some(name) => {
                    let a = actuators
                        .iter_mut()
                        .find(|a| &a.name == name)
                        .ok_or_else(|| {
                            fail(format!(
                                "no actuator named `{name}` (actuators: {})",
                                names.join(", ")
                            ))
                        })?;
                    a.limit = Some(limit.bounds);
                }
                None => actuators
                    .iter_mut()
                    .for_each(|a| a.limit = Some(limit.bounds)),
            }
        }
        Ok(())
    }
}
