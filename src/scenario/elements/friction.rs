//! Joint friction laws (a joint's `friction` table) and the loads on a joint coordinate.

use serde::Deserialize;

use crate::model::forces::friction::{FrictionLaw, JointFriction};
use crate::model::forces::input::{PrescribedForce, TimeFunction};
use crate::model::mechanism::CoordinateKind;
use crate::scenario::context::Context;
use crate::scenario::error::{Check, ScenarioError};

/// A joint's `friction` table (see "Friction laws" in `trajectories/README.md`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSpec {
    /// `viscous`, `coulomb`, `stribeck`, or a sum such as `coulomb+viscous`.
    #[serde(default = "viscous")]
    pub law: String,
    /// Viscous coefficient d [N m s/rad].
    pub d: Option<f64>,
    /// Coulomb level τ_C [N m].
    pub coulomb: Option<f64>,
    /// Static peak τ_S ≥ τ_C [N m] (Stribeck).
    pub static_peak: Option<f64>,
    /// Stribeck rate ω_S [rad/s] (Stribeck).
    pub stribeck_rate: Option<f64>,
    /// Smoothing rate ε of the dry-friction sign [rad/s] (Coulomb, Stribeck).
    pub smoothing: Option<f64>,
}

fn viscous() -> String {
    "viscous".to_string()
}

/// What acts on a joint's coordinate besides its constraints: friction and a constant
/// prescribed torque (on an angle) or force (on a slide).
pub(crate) struct JointLoads<'a> {
    /// The joint's `friction` table.
    pub friction: Option<&'a FrictionSpec>,
    /// The prescribed torque or force, and its key.
    pub load: Option<(&'a str, f64)>,
}

impl JointLoads<'_> {
    /// Adds the friction (if any law remains) and the prescribed load on `coordinate`.
    pub fn add(
        &self,
        cx: &mut Context,
        key: &dyn Fn(&str) -> String,
        joint: &str,
        coordinate: usize,
        kind: CoordinateKind,
    ) -> Result<(), ScenarioError> {
        if let Some(f) = self.friction {
            let laws = friction_laws(&cx.check, &key("friction"), f)?;
            if !laws.is_empty() {
                if let Some(c) = cx
                    .mech
                    .coordinates
                    .iter_mut()
                    .find(|c| c.coordinate == coordinate)
                {
                    c.friction.clone_from(&laws);
                }
                cx.sys.dissipators.push(Box::new(JointFriction {
                    name: format!("{joint} friction"),
                    terms: vec![(coordinate, 1.0)],
                    laws,
                }));
            }
        }
        if let Some((k, value)) = self.load {
            let value = cx.check.finite(&key(k), value)?;
            cx.sys.inputs.push(Box::new(PrescribedForce {
                name: format!("{joint} {}", kind.load()),
                coordinate,
                law: TimeFunction::Constant(value),
            }));
        }
        Ok(())
    }
}

/// The friction laws of a joint's `friction` table; viscous friction with d = 0 gives none.
pub(crate) fn friction_laws(
    check: &Check,
    key: &str,
    f: &FrictionSpec,
) -> Result<Vec<FrictionLaw>, ScenarioError> {
    const KNOWN: &str = "viscous, coulomb, stribeck, or a sum like coulomb+viscous";
    let mut used = Vec::new();
    let mut get = |name: &str, value: Option<f64>, law: &str| -> Result<f64, ScenarioError> {
        used.push(name.to_string());
        value.ok_or_else(|| {
            check.err(
                format!("{key}.{name}"),
                format!("missing: the `{law}` law needs `{name}`"),
            )
        })
    };
    let mut laws = Vec::new();
    let names: Vec<&str> = f.law.split('+').map(str::trim).collect();
    for law in &names {
        match *law {
            "viscous" => {
                let d = check.non_negative(&format!("{key}.d"), get("d", f.d, law)?)?;
                if d > 0.0 {
                    laws.push(FrictionLaw::Viscous { d });
                }
            }
            "coulomb" => {
                let coulomb = check
                    .non_negative(&format!("{key}.coulomb"), get("coulomb", f.coulomb, law)?)?;
                let smoothing = check.positive(
                    &format!("{key}.smoothing"),
                    get("smoothing", f.smoothing, law)?,
                )?;
                laws.push(FrictionLaw::Coulomb { coulomb, smoothing });
            }
            "stribeck" => {
                let coulomb = check
                    .non_negative(&format!("{key}.coulomb"), get("coulomb", f.coulomb, law)?)?;
                let static_peak = check.non_negative(
                    &format!("{key}.static_peak"),
                    get("static_peak", f.static_peak, law)?,
                )?;
                if static_peak < coulomb {
                    return Err(check.err(
                        format!("{key}.static_peak"),
                        format!("the static peak {static_peak} must not be below the Coulomb level {coulomb}"),
                    ));
                }
                let stribeck_rate = check.positive(
                    &format!("{key}.stribeck_rate"),
                    get("stribeck_rate", f.stribeck_rate, law)?,
                )?;
                let smoothing = check.positive(
                    &format!("{key}.smoothing"),
                    get("smoothing", f.smoothing, law)?,
                )?;
                let d = check.non_negative(
                    &format!("{key}.d"),
                    get("d", Some(f.d.unwrap_or(0.0)), law)?,
                )?;
                laws.push(FrictionLaw::Stribeck {
                    coulomb,
                    static_peak,
                    stribeck_rate,
                    d,
                    smoothing,
                });
            }
            other => {
                return Err(check.err(
                    format!("{key}.law"),
                    format!("unknown friction law `{other}` (known: {KNOWN})"),
                ));
            }
        }
    }
    if names.iter().filter(|n| **n == "viscous").count() > 1
        || (names.contains(&"viscous") && names.contains(&"stribeck"))
    {
        return Err(check.err(format!("{key}.law"), "`d` can belong to one law only: use viscous once, and not next to stribeck (which has its own `d`)"));
    }
    for (name, given) in [
        ("d", f.d.is_some()),
        ("coulomb", f.coulomb.is_some()),
        ("static_peak", f.static_peak.is_some()),
        ("stribeck_rate", f.stribeck_rate.is_some()),
        ("smoothing", f.smoothing.is_some()),
    ] {
        if given && !used.iter().any(|u| u == name) {
            return Err(check.err(
                format!("{key}.{name}"),
                format!("not used by the law `{}`", f.law),
            ));
        }
    }
    Ok(laws)
}
