//! Joint friction laws (a joint's `friction` table) and the loads on a joint coordinate.

use crate::math::num;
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
    /// Viscous coefficient d (`viscous`, `stribeck`): N m s/rad on an angle, N s/m on a
    /// slide.
    pub d: Option<f64>,
    /// Coulomb level τ_C: N m on an angle, N on a slide.
    pub coulomb: Option<f64>,
    /// Static peak τ_S ≥ τ_C of the Stribeck law, in the unit of `coulomb`.
    pub static_peak: Option<f64>,
    /// Stribeck rate ω_S, rad/s on an angle (m/s on a slide), over which the static peak
    /// falls to the Coulomb level.
    pub stribeck_rate: Option<f64>,
    /// Smoothing rate ε of the dry-friction sign (Coulomb, Stribeck): rad/s or m/s.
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

/// Reads the values a law needs from a `friction` table and remembers which were used.
struct LawKeys<'a> {
    check: &'a Check<'a>,
    key: &'a str,
    law: &'a str,
    used: Vec<&'static str>,
}

impl LawKeys<'_> {
    /// The value of `name`, which the law needs: ≥ 0, or > 0 when `positive`.
    fn get(
        &mut self,
        name: &'static str,
        value: Option<f64>,
        positive: bool,
    ) -> Result<f64, ScenarioError> {
        self.used.push(name);
        let key = format!("{}.{name}", self.key);
        let v = value.ok_or_else(|| {
            let law = self.law;
            self.check
                .err(&key, format!("missing: the `{law}` law needs `{name}`"))
        })?;
        if positive {
            self.check.positive(&key, v)
        } else {
            self.check.non_negative(&key, v)
        }
    }

    /// The law `self.law`; viscous friction with d = 0 is none.
    fn law(&mut self, f: &FrictionSpec) -> Result<Option<FrictionLaw>, ScenarioError> {
        const KNOWN: &str = "viscous, coulomb, stribeck, or a sum like coulomb+viscous";
        Ok(match self.law {
            "viscous" => {
                let d = self.get("d", f.d, false)?;
                (d > 0.0).then_some(FrictionLaw::Viscous { d })
            }
            "coulomb" => Some(FrictionLaw::Coulomb {
                coulomb: self.get("coulomb", f.coulomb, false)?,
                smoothing: self.get("smoothing", f.smoothing, true)?,
            }),
            "stribeck" => Some(self.stribeck(f)?),
            other => {
                return Err(self.check.err(
                    format!("{}.law", self.key),
                    format!("unknown friction law `{other}` (known: {KNOWN})"),
                ));
            }
        })
    }

    fn stribeck(&mut self, f: &FrictionSpec) -> Result<FrictionLaw, ScenarioError> {
        let coulomb = self.get("coulomb", f.coulomb, false)?;
        let static_peak = self.get("static_peak", f.static_peak, false)?;
        if static_peak < coulomb {
            return Err(self.check.err(
                format!("{}.static_peak", self.key),
                format!(
                    "the static peak {} must not be below the Coulomb level {}",
                    num(static_peak),
                    num(coulomb)
                ),
            ));
        }
        Ok(FrictionLaw::Stribeck {
            coulomb,
            static_peak,
            stribeck_rate: self.get("stribeck_rate", f.stribeck_rate, true)?,
            smoothing: self.get("smoothing", f.smoothing, true)?,
            d: self.get("d", Some(f.d.unwrap_or(0.0)), false)?,
        })
    }
}

/// The friction laws of a joint's `friction` table; viscous friction with d = 0 gives none.
pub(crate) fn friction_laws(
    check: &Check,
    key: &str,
    f: &FrictionSpec,
) -> Result<Vec<FrictionLaw>, ScenarioError> {
    let names: Vec<&str> = f.law.split('+').map(str::trim).collect();
    let mut keys = LawKeys {
        check,
        key,
        law: "",
        used: Vec::new(),
    };
    let mut laws = Vec::new();
    for law in &names {
        keys.law = law;
        laws.extend(keys.law(f)?);
    }
    let used = keys.used;
    if let Some(twice) = names
        .iter()
        .find(|n| names.iter().filter(|m| m == n).count() > 1)
    {
        return Err(check.err(
            format!("{key}.law"),
            format!(
                "`{twice}` appears twice in `{}`: each law once (its keys give its size)",
                f.law
            ),
        ));
    }
    if names.contains(&"viscous") && names.contains(&"stribeck") {
        return Err(check.err(format!("{key}.law"), "`d` can belong to one law only: use viscous once, and not next to stribeck (which has its own `d`)"));
    }
    for (name, given) in [
        ("d", f.d.is_some()),
        ("coulomb", f.coulomb.is_some()),
        ("static_peak", f.static_peak.is_some()),
        ("stribeck_rate", f.stribeck_rate.is_some()),
        ("smoothing", f.smoothing.is_some()),
    ] {
        if given && !used.contains(&name) {
            return Err(check.err(
                format!("{key}.{name}"),
                format!("not used by the law `{}`", f.law),
            ));
        }
    }
    Ok(laws)
}
