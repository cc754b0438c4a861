//! `--set KEY=VALUE` overrides and the other patches of a scenario's table (comparison
//! settings): a key is a TOML dotted path whose segments select array entries by name.

use super::ScenarioError;

/// Arrays of named entries, which `--set` keys may address by entry name.
const NAMED_ARRAYS: [&str; 9] = [
    "bodies",
    "particles",
    "joints",
    "spatial_bodies",
    "spatial_joints",
    "springs",
    "dampers",
    "servos",
    "actuators",
];

/// A key may start with an entry name instead of its array: `joint3.friction.d` stands for
/// `joints.joint3.friction.d` when `joint3` is not a top-level key.
pub fn resolve_key(table: &toml::Table, key: &str) -> String {
    let first = key.split('.').next().unwrap_or("");
    if table.contains_key(first) {
        return key.to_string();
    }
    for array in NAMED_ARRAYS {
        if let Some(toml::Value::Array(items)) = table.get(array)
            && items
                .iter()
                .any(|v| v.get("name").and_then(|n| n.as_str()) == Some(first))
        {
            return format!("{array}.{key}");
        }
    }
    key.to_string()
}

/// Parses the value of `--set KEY=VALUE` as TOML, or as a bare string when it is not TOML.
pub fn parse_value(raw: &str) -> Result<toml::Value, String> {
    let raw = raw.trim();
    if raw.is_empty() {
        return Err("no value after `=` (e.g. KEY=0.01, KEY=[0, 0], KEY=viscous)".into());
    }
    match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => Ok(t.remove("v").unwrap_or(toml::Value::String(raw.into()))),
        // A bare word is a string: `law=viscous` for `law="viscous"`.
        Err(_) if bare_word(raw) => Ok(toml::Value::String(raw.to_string())),
        Err(e) => Err(format!(
            "`{raw}` is not a TOML value ({}); a string with other characters than letters, digits, _ and - needs quotes",
            e.message().trim()
        )),
    }
}

/// Letters, digits, `_` and `-`, starting with a letter.
fn bare_word(raw: &str) -> bool {
    raw.starts_with(|c: char| c.is_alphabetic())
        && raw
            .chars()
            .all(|c| c.is_alphanumeric() || c == '_' || c == '-')
}

/// Applies `--set KEY=VALUE`: the value is TOML, or a bare string when it is not TOML.
pub fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ScenarioError> {
    let fail = |message: String| ScenarioError::Override {
        arg: arg.to_string(),
        message,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| fail("expected KEY=VALUE, e.g. joints.hinge.friction.d=0".into()))?;
    set_value(table, key.trim(), parse_value(raw).map_err(fail)?).map_err(fail)
}

/// Sets the dotted key `key` (which may start with an entry's name, see [`resolve_key`]) to
/// `value`. In an array of tables a segment selects the element whose `name` is the segment,
/// or the element with that index.
pub fn set_value(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let key = resolve_key(table, key);
    let segments: Vec<&str> = key.split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(format!("`{key}` is not a dotted key path"));
    }
    let mut current = table;
    let mut i = 0;
    while i + 1 < segments.len() {
        let seg = segments[i];
        let entry = current
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(items) => {
                i += 1;
                if i + 1 == segments.len() {
                    return Err(format!("`{seg}.{}` is a table, not a value", segments[i]));
                }
                named_entry(items, seg, segments[i])?
            }
            _ => return Err(format!("`{seg}` is a value, not a table")),
        };
        i += 1;
    }
    current.insert(segments[segments.len() - 1].to_string(), value);
    Ok(())
}

/// The entry of the array `seg` named `selector` (or with that index).
fn named_entry<'a>(
    items: &'a mut [toml::Value],
    seg: &str,
    selector: &str,
) -> Result<&'a mut toml::Table, String> {
    let name_of = |v: &toml::Value| v.get("name").and_then(|n| n.as_str()).map(String::from);
    let index = items
        .iter()
        .position(|v| name_of(v).as_deref() == Some(selector))
        .or_else(|| selector.parse::<usize>().ok().filter(|&k| k < items.len()))
        .ok_or_else(|| {
            let names: Vec<String> = items.iter().filter_map(name_of).collect();
            format!(
                "`{seg}` has no entry named `{selector}` (names: {})",
                names.join(", ")
            )
        })?;
    match &mut items[index] {
        toml::Value::Table(t) => Ok(t),
        _ => Err(format!("`{seg}.{selector}` is not a table")),
    }
}
