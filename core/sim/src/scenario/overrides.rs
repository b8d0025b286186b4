//! `--set dotted.key=value` overrides, applied to the parsed table before expressions are
//! resolved (so `v_max = "=1.2 * swarm.vasarhelyi.v_flock"` follows an overridden `v_flock`).

use std::collections::BTreeSet;
use std::fmt;
use std::str::FromStr;

use super::error::ConfigError;
use super::places::Places;
use super::schema;

/// One `key=value` override.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Dotted key; the last part may carry a 0-based index (`map.x_range[0]`).
    pub key: String,
    /// The new value (a string starting with `=` is an expression).
    pub value: toml::Value,
}

impl Override {
    /// An override of `key` with `value`.
    pub fn new(key: impl Into<String>, value: impl Into<toml::Value>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
        }
    }

    /// Parses `key=value`. The value is read as a TOML value (number, bool, array, inline table,
    /// quoted string), else taken as a bare string, so `--set rng=matlab` and
    /// `--set swarm.vasarhelyi.v_max==2*swarm.vasarhelyi.v_flock` both work.
    pub fn parse(spec: &str) -> Result<Self, ConfigError> {
        let bad = |message: &str| ConfigError::Override {
            spec: spec.to_string(),
            message: message.into(),
        };
        let (key, text) = spec
            .split_once('=')
            .ok_or_else(|| bad("expected `key=value`"))?;
        let key = key.trim();
        if parse_path(key).is_none() {
            return Err(bad(
                "the key must be dotted names like `swarm.vasarhelyi.v_flock`",
            ));
        }
        let text = text.trim();
        if text.is_empty() {
            return Err(bad("missing value after `=`"));
        }
        let value = text
            .parse::<toml::Value>()
            .unwrap_or_else(|_| toml::Value::String(text.to_string()));
        Ok(Self {
            key: key.to_string(),
            value,
        })
    }
}

impl FromStr for Override {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.value {
            toml::Value::String(s) => write!(f, "{}={s}", self.key),
            v => write!(f, "{}={v}", self.key),
        }
    }
}

/// One step of a dotted path: a table key, optionally followed by an array index.
#[derive(Debug)]
struct Step<'a> {
    name: &'a str,
    index: Option<usize>,
}

fn parse_path(key: &str) -> Option<Vec<Step<'_>>> {
    key.split('.')
        .enumerate()
        .map(|(i, part)| {
            let (name, index) = match part.split_once('[') {
                Some((name, rest)) => (name, Some(rest.strip_suffix(']')?.parse().ok()?)),
                None => (part, None),
            };
            let ok = !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                && (index.is_none() || i + 1 == key.split('.').count());
            ok.then_some(Step { name, index })
        })
        .collect()
}

/// Applies the overrides in order, recording the replaced keys in `places`.
pub(crate) fn apply(
    table: &mut toml::Table,
    overrides: &[Override],
    places: &mut Places,
) -> Result<(), ConfigError> {
    let known = schema::known_keys();
    for o in overrides {
        let spec = o.to_string();
        let bad = |message: String| ConfigError::Override {
            spec: spec.clone(),
            message,
        };
        let path = parse_path(&o.key).ok_or_else(|| bad("the key must be dotted names".into()))?;
        let exists = get(table, &path);
        if !exists && !allowed_new(&o.key, &path, &known) {
            return Err(bad(format!(
                "unknown key `{}`: it is not in the scenario file and is not a scenario setting",
                o.key
            )));
        }
        set(table, &path, o.value.clone()).map_err(bad)?;
        places.overridden.push(o.key.clone());
    }
    Ok(())
}

/// A key absent from the file may be set if the schema has it, or if it is a plugin
/// parameter `swarm.<algorithm>.<name>` (the plugin checks it later).
fn allowed_new(key: &str, path: &[Step<'_>], known: &BTreeSet<String>) -> bool {
    known.contains(key) || (path.len() == 3 && path[0].name == "swarm" && path[2].index.is_none())
}

fn get(table: &toml::Table, path: &[Step<'_>]) -> bool {
    let mut t = table;
    for (i, step) in path.iter().enumerate() {
        let Some(v) = t.get(step.name) else {
            return false;
        };
        let v = match step.index {
            Some(idx) => match v.as_array().and_then(|a| a.get(idx)) {
                Some(v) => v,
                None => return false,
            },
            None => v,
        };
        if i + 1 == path.len() {
            return true;
        }
        match v.as_table() {
            Some(inner) => t = inner,
            None => return false,
        }
    }
    false
}

fn set(table: &mut toml::Table, path: &[Step<'_>], value: toml::Value) -> Result<(), String> {
    let (last, parents) = path.split_last().expect("a path has at least one step");
    let mut t = table;
    let mut done = String::new();
    for step in parents {
        done = if done.is_empty() {
            step.name.to_string()
        } else {
            format!("{done}.{}", step.name)
        };
        let entry = t
            .entry(step.name.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{done}` is not a table"))?;
    }
    match last.index {
        None => {
            t.insert(last.name.to_string(), value);
        }
        Some(i) => {
            let slot = t
                .get_mut(last.name)
                .and_then(|v| v.as_array_mut())
                .and_then(|a| a.get_mut(i))
                .ok_or_else(|| format!("`{}` has no element {i}", last.name))?;
            *slot = value;
        }
    }
    Ok(())
}
