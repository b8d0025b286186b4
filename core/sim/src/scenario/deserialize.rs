//! Turning the resolved table into a [`Scenario`], with serde's errors (unknown key, wrong
//! type, missing key) mapped to the file, line and dotted key.

use serde_path_to_error::Segment;

use super::Scenario;
use super::error::ConfigError;
use super::places::Places;

/// Deserializes the resolved table.
pub(crate) fn scenario(table: toml::Table, places: &Places) -> Result<Scenario, ConfigError> {
    let probe = table.clone();
    serde_path_to_error::deserialize::<_, Scenario>(table).map_err(|e| {
        let key = dotted(e.path());
        map_error(key, e.inner().message(), &probe, places)
    })
}

fn dotted(path: &serde_path_to_error::Path) -> String {
    let mut key = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => key.push_str(&format!("[{index}]")),
            Segment::Map { key: k } => {
                if !key.is_empty() {
                    key.push('.');
                }
                key.push_str(k);
            }
            Segment::Enum { .. } | Segment::Unknown => {}
        }
    }
    key
}

fn join(parent: &str, child: &str) -> String {
    if parent.is_empty() {
        child.to_string()
    } else {
        format!("{parent}.{child}")
    }
}

/// The name between the first pair of backticks of a serde message.
fn quoted(message: &str) -> Option<&str> {
    let rest = &message[message.find('`')? + 1..];
    Some(&rest[..rest.find('`')?])
}

fn map_error(key: String, message: &str, table: &toml::Table, places: &Places) -> ConfigError {
    if let Some(rest) = message.strip_prefix("unknown field ") {
        let field = quoted(message).unwrap_or_default();
        // Inside an internally tagged enum (`initial`) the path stops at the enum.
        let named = key == field || key.ends_with(&format!(".{field}"));
        let key = if named { key } else { join(&key, field) };
        let expected = rest
            .split_once(", ")
            .map_or(String::new(), |(_, e)| e.to_string());
        return ConfigError::UnknownKey {
            place: places.place(&key),
            expected,
        };
    }
    if message.starts_with("missing field ") {
        let field = quoted(message).unwrap_or_default();
        return ConfigError::Missing {
            place: places.place(&join(&key, field)),
        };
    }
    if message.starts_with("unknown variant ") {
        let key = if is_tagged_table(table, &key) {
            join(&key, "kind")
        } else {
            key
        };
        let message = message.replacen("unknown variant", "unknown value", 1);
        return ConfigError::invalid(places.place(&key), message);
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = message.strip_prefix(prefix)
            && let Some((found, expected)) = rest.rsplit_once(", expected ")
        {
            let found = friendly_found(found);
            let key = tagged_field(table, &key, &found).unwrap_or(key);
            return ConfigError::Type {
                place: places.place(&key),
                expected: friendly_expected(expected),
                found,
            };
        }
    }
    ConfigError::invalid(places.place(&key), message.to_string())
}

/// The table at dotted `key`, if it is an internally tagged enum (it has a `kind`).
fn tagged_table<'t>(table: &'t toml::Table, key: &str) -> Option<&'t toml::Table> {
    let mut t = table;
    for part in key.split('.') {
        t = t.get(part)?.as_table()?;
    }
    t.contains_key("kind").then_some(t)
}

fn is_tagged_table(table: &toml::Table, key: &str) -> bool {
    tagged_table(table, key).is_some()
}

/// Inside a tagged enum serde reports type errors at the enum: the field is the only one
/// whose value is of the kind found (`a string "x"` → the one string field), if there is one.
fn tagged_field(table: &toml::Table, key: &str, found: &str) -> Option<String> {
    let t = tagged_table(table, key)?;
    let kind = found
        .trim_start_matches("a ")
        .trim_start_matches("an ")
        .split(' ')
        .next()?;
    let mut fields = t
        .iter()
        .filter(|(k, v)| *k != "kind" && v.type_str() == kind);
    let (field, _) = fields.next()?;
    fields.next().is_none().then(|| join(key, field))
}

fn friendly_expected(serde: &str) -> String {
    match serde {
        "f64" | "f32" => "a number".into(),
        "usize" | "u64" | "u32" | "u16" | "u8" => "a non-negative integer".into(),
        "i64" | "i32" => "an integer".into(),
        "a boolean" | "bool" => "a boolean (true or false)".into(),
        "a string" => "a string".into(),
        "a sequence" => "an array".into(),
        s if s.starts_with("struct ") || s == "a map" => "a table".into(),
        s if s.starts_with("an array of length ") => s.into(),
        s => s.into(),
    }
}

fn friendly_found(serde: &str) -> String {
    let article = |kind: &str, rest: &str| {
        let rest = rest.trim().trim_matches('`');
        if rest.is_empty() {
            kind.to_string()
        } else {
            format!("{kind} {rest}")
        }
    };
    for (prefix, kind) in [
        ("string", "a string"),
        ("floating point", "a float"),
        ("integer", "an integer"),
        ("boolean", "a boolean"),
        ("sequence", "an array"),
        ("map", "a table"),
    ] {
        if let Some(rest) = serde.strip_prefix(prefix) {
            return article(kind, rest);
        }
    }
    serde.to_string()
}
