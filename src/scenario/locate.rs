//! Where a message points: the line of a key in the scenario text, and "did you mean" for
//! misspelt keys.

/// Levenshtein distance of two short strings.
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Adds "did you mean `x`?" to toml's "unknown field `y`, expected one of `a`, `b`" errors.
pub(crate) fn suggest_field(message: &str) -> String {
    let Some(start) = message.find("unknown field `") else {
        return message.to_string();
    };
    let rest = &message[start + "unknown field `".len()..];
    let Some(end) = rest.find('`') else {
        return message.to_string();
    };
    let unknown = &rest[..end];
    let Some(list) = rest.find("expected one of ").map(|i| &rest[i..]) else {
        return message.to_string();
    };
    let known: Vec<&str> = list.split('`').skip(1).step_by(2).collect();
    let best = known
        .iter()
        .map(|k| (edit_distance(unknown, k), *k))
        .min()
        .filter(|(d, k)| *d <= 2.max(k.len() / 3));
    match best {
        Some((_, k)) => format!("{}\ndid you mean `{k}`?", message.trim_end()),
        None => message.to_string(),
    }
}

/// The line of a key such as `bodies[bar].mass` or `time.dt` in the scenario text, found by
/// its table header or entry name and then the key's line; `None` when it is not written
/// there (a default, an override, or a key of an extended base).
pub(crate) fn locate(text: &str, key: &str) -> Option<(usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let (head, field) = match key.rsplit_once('.') {
        Some((h, f)) => (h, f),
        None => ("", key),
    };
    let field = field.split(['[', ',']).next()?.trim();
    // Where the enclosing table starts: `[head]`, or the entry `name = "x"` of `group[x]`.
    let start = if head.is_empty() {
        Some(0)
    } else if let Some((group, rest)) = head.split_once('[') {
        let name = rest.split(']').next()?;
        let header = format!("[[{group}]]");
        let mut found = None;
        let mut in_group = false;
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim();
            if t.starts_with("[[") || (t.starts_with('[') && !t.starts_with("[[")) {
                in_group = t == header;
            }
            let is_name = t.starts_with("name")
                && (t.contains(&format!("\"{name}\"")) || t.contains(&format!("'{name}'")));
            if in_group && is_name {
                found = Some(i);
                break;
            }
        }
        found
    } else {
        let header = format!("[{head}]");
        lines.iter().position(|l| l.trim() == header)
    }?;
    for (i, l) in lines.iter().enumerate().skip(start) {
        let t = l.trim_start();
        if i > start && (t.starts_with("[[") || t.starts_with('[')) && !t.starts_with("[ ") {
            break;
        }
        let key_here = t.split(['=', ' ']).next().unwrap_or("");
        if key_here == field
            || t.starts_with(&format!("{field} ="))
            || t.contains(&format!(" {field} ="))
            || t.contains(&format!("{{ {field} ="))
        {
            let column = l
                .find(&format!("{field} ="))
                .or_else(|| l.find(field))
                .unwrap_or(0)
                + 1;
            return Some((i + 1, column));
        }
    }
    None
}
