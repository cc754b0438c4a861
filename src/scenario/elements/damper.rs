//! Viscous dampers (`[[dampers]]`) between two ends (body points, particles or ground
//! points).

use serde::Deserialize;

use super::spring::ends;
use crate::model::forces::damper::ViscousDamper;
use crate::scenario::context::{Context, EndSpec};
use crate::scenario::error::ScenarioError;

/// A `[[dampers]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamperSpec {
    /// Name used in messages and output.
    pub name: String,
    /// Damping coefficient c \[N s/m\].
    pub coefficient: f64,
    /// The first end.
    pub a: EndSpec,
    /// The second end.
    pub b: EndSpec,
}

/// Adds the damper's dissipative force.
pub(crate) fn build(d: &DamperSpec, cx: &mut Context) -> Result<(), ScenarioError> {
    let c = cx
        .check
        .non_negative(&format!("dampers[{}].coefficient", d.name), d.coefficient)?;
    let (a, b) = ends(cx, "dampers", &d.name, &d.a, &d.b)?;
    let components = a
        .iter()
        .zip(&b)
        .map(|(p, r)| {
            let mut terms = p.linear.clone();
            terms.extend(r.linear.iter().map(|&(k, w)| (k, -w)));
            terms
        })
        .collect();
    cx.sys.dissipators.push(Box::new(ViscousDamper {
        name: d.name.clone(),
        components,
        d: c,
    }));
    Ok(())
}
