//! `extends = "base.toml"`: a scenario written as changes to another.

use std::path::Path;

use super::ScenarioError;

/// Replaces `extends = "base.toml"` (relative to the file) by the base scenario with this
/// file's keys merged over it: tables merge key by key, arrays of named tables (bodies,
/// joints, …) merge entry by entry by `name` (new names are appended), other values replace.
pub(crate) fn resolve_extends(
    mut table: toml::Table,
    file: &Path,
    depth: usize,
) -> Result<toml::Table, ScenarioError> {
    let Some(base) = table.remove("extends") else {
        return Ok(table);
    };
    let invalid = |message: String| ScenarioError::Invalid {
        file: file.display().to_string(),
        key: "extends".into(),
        message,
    };
    let toml::Value::String(base) = base else {
        return Err(invalid(
            "expected the path of a scenario file (a string)".into(),
        ));
    };
    if depth >= 8 {
        return Err(invalid("more than 8 levels of `extends` (a cycle?)".into()));
    }
    let base_path = file.parent().unwrap_or(Path::new(".")).join(&base);
    let base_file = base_path.display().to_string();
    let text = super::read_input(&base_path)
        .map_err(|e| invalid(format!("cannot read `{base_file}`: {e}")))?;
    let base_table: toml::Table = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
        file: base_file.clone(),
        message: e.to_string(),
    })?;
    let mut merged = resolve_extends(base_table, &base_path, depth + 1)?;
    merge(&mut merged, table);
    Ok(merged)
}

pub(crate) fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            // A servo's path is one value (its kinds exclude each other): replaced whole.
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) if key != "path" => merge(b, o),
            (Some(toml::Value::Array(b)), toml::Value::Array(o))
                if o.iter().all(|v| v.get("name").is_some())
                    && b.iter().all(|v| v.get("name").is_some()) =>
            {
                for item in o {
                    let name = item.get("name").cloned();
                    match b.iter_mut().find(|x| x.get("name") == name.as_ref()) {
                        Some(toml::Value::Table(existing)) => {
                            if let toml::Value::Table(t) = item {
                                merge(existing, t);
                            }
                        }
                        _ => b.push(item),
                    }
                }
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}
