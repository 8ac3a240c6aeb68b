//! Reading TOML with overrides, finiteness and schema checks.

use crate::ConfigError;
use serde::de::DeserializeOwned;
use toml::{Table, Value};

/// Parses `text` (labelled `file` in errors), applies `overrides`
/// (`dotted.key=value`), rejects non-finite numbers and deserializes with
/// unknown keys rejected.
pub(crate) fn parse<T: DeserializeOwned>(
    text: &str,
    file: &str,
    overrides: &[String],
) -> Result<T, ConfigError> {
    let table = table(text, file, overrides)?;
    check_removed(&table, file)?;
    deserialize(table, file, "")
}

/// Parses `text` (labelled `file` in errors) into a table and applies
/// `overrides` (`dotted.key=value`, keys from the top of the file).
pub(crate) fn table(text: &str, file: &str, overrides: &[String]) -> Result<Table, ConfigError> {
    let mut table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Syntax {
            file: file.to_string(),
            message: e.to_string().trim().to_string(),
        })?;
    for spec in overrides {
        apply_override(&mut table, spec)?;
    }
    Ok(table)
}

/// The table `name` of `table`, to be read alone (the rest of the file is
/// someone else's).
pub(crate) fn section(mut table: Table, name: &str, file: &str) -> Result<Table, ConfigError> {
    let schema = |message: String| ConfigError::Schema {
        file: file.to_string(),
        key: name.to_string(),
        message,
    };
    match table.remove(name) {
        Some(Value::Table(t)) => Ok(t),
        Some(v) => Err(schema(format!("expected a table, got {}", v.type_str()))),
        None => Err(ConfigError::Schema {
            file: file.to_string(),
            key: "(top level)".into(),
            message: format!("missing table `[{name}]`"),
        }),
    }
}

/// Rejects non-finite numbers and deserializes `table` with unknown keys
/// rejected; `prefix` (`""` or `"mission."`) is where the table sits in
/// the file, so that errors name the file's keys.
pub(crate) fn deserialize<T: DeserializeOwned>(
    table: Table,
    file: &str,
    prefix: &str,
) -> Result<T, ConfigError> {
    let root = Value::Table(table);
    check_finite(&root, prefix.trim_end_matches('.'), file)?;
    let Value::Table(table) = root else {
        unreachable!("root is a table")
    };
    serde_path_to_error::deserialize(table).map_err(|e| {
        let key = e.path().to_string();
        ConfigError::Schema {
            file: file.to_string(),
            key: match (key.as_str(), prefix) {
                (".", "") => "(top level)".into(),
                (".", p) => p.trim_end_matches('.').to_string(),
                (k, p) => format!("{p}{k}"),
            },
            message: e.into_inner().to_string().trim().to_string(),
        }
    })
}

/// Top-level tables of a scenario that moved into `[mission]` or `[sim]`,
/// with where they are now.
pub(crate) const MOVED_SCENARIO_TABLES: &[(&str, &str)] = &[
    ("phases", "mission.phases"),
    ("duration_s", "sim.duration_s"),
    ("initial", "sim.initial"),
    ("target", "sim.target"),
    ("mocap", "sim.mocap"),
    ("plant", "sim.plant"),
    ("pilot", "sim.pilot"),
];

/// Refuses a file that still has one of the `moved` top-level keys, naming
/// where it lives now (rather than the generic "unknown field").
pub(crate) fn check_moved(
    table: &Table,
    file: &str,
    moved: &[(&str, &str)],
) -> Result<(), ConfigError> {
    match moved.iter().find(|(old, _)| table.contains_key(*old)) {
        Some((old, new)) => Err(ConfigError::Schema {
            file: file.to_string(),
            key: (*old).to_string(),
            message: format!("moved: it is `{new}` now"),
        }),
        None => Ok(()),
    }
}

/// Keys that no longer exist, with what to use instead. A file that still
/// has one is refused with that text rather than the generic "unknown field".
const REMOVED_KEYS: &[(&str, &str, &str)] = &[(
    "mavlink",
    "arm",
    "removed: the companion no longer arms or takes OFFBOARD on its own, the pilot does; \
     for the bench only, use mavlink.request_offboard and mavlink.request_arm",
)];

fn check_removed(table: &Table, file: &str) -> Result<(), ConfigError> {
    for (section, key, message) in REMOVED_KEYS {
        if table
            .get(*section)
            .and_then(Value::as_table)
            .is_some_and(|t| t.contains_key(*key))
        {
            return Err(ConfigError::Schema {
                file: file.to_string(),
                key: format!("{section}.{key}"),
                message: (*message).to_string(),
            });
        }
    }
    Ok(())
}

fn check_finite(v: &Value, path: &str, file: &str) -> Result<(), ConfigError> {
    match v {
        Value::Float(f) if !f.is_finite() => Err(ConfigError::Invalid {
            file: file.to_string(),
            key: path.to_string(),
            rule: format!("must be finite, got {f}"),
        }),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, x)| check_finite(x, &format!("{path}[{i}]"), file)),
        Value::Table(t) => t.iter().try_for_each(|(k, x)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            check_finite(x, &p, file)
        }),
        _ => Ok(()),
    }
}

/// One segment of a dotted key: a table key with optional array indices.
fn segments(key: &str) -> Option<Vec<(String, Vec<usize>)>> {
    key.split('.')
        .map(|seg| {
            let (name, mut rest) = match seg.find('[') {
                Some(i) => (&seg[..i], &seg[i..]),
                None => (seg, ""),
            };
            if name.is_empty() {
                return None;
            }
            let mut idx = Vec::new();
            while !rest.is_empty() {
                let close = rest.find(']')?;
                idx.push(rest.get(1..close)?.parse().ok()?);
                rest = &rest[close + 1..];
                if !rest.is_empty() && !rest.starts_with('[') {
                    return None;
                }
            }
            Some((name.to_string(), idx))
        })
        .collect()
}

/// Applies one `dotted.key=value` override. The value is TOML
/// (`1.5`, `[0, 1]`, `"text"`, `true`); a bare word that is not TOML is
/// taken as a string.
pub(crate) fn apply_override(table: &mut Table, spec: &str) -> Result<(), ConfigError> {
    let err = |message: String| ConfigError::Override {
        spec: spec.to_string(),
        message,
    };
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| err("expected dotted.key=value".into()))?;
    let (key, raw) = (key.trim(), raw.trim());
    let segs = segments(key).ok_or_else(|| err(format!("malformed key `{key}`")))?;
    let value = match format!("v = {raw}").parse::<Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    };
    let mut cur = table;
    for (n, (name, idx)) in segs.iter().enumerate() {
        let last = n + 1 == segs.len();
        if last && idx.is_empty() {
            cur.insert(name.clone(), value);
            return Ok(());
        }
        let mut node = cur
            .entry(name.clone())
            .or_insert_with(|| Value::Table(Table::new()));
        for (k, i) in idx.iter().enumerate() {
            let arr = node
                .as_array_mut()
                .ok_or_else(|| err(format!("`{name}` is not an array")))?;
            let len = arr.len();
            node = arr.get_mut(*i).ok_or_else(|| {
                err(format!(
                    "index {i} out of range: `{name}` has {len} entries"
                ))
            })?;
            if last && k + 1 == idx.len() {
                *node = value;
                return Ok(());
            }
        }
        cur = node
            .as_table_mut()
            .ok_or_else(|| err(format!("`{name}` is not a table")))?;
    }
    Ok(())
}
