//! The parameter form of a scenario: every scalar key of its file (dotted, as `--set` takes
//! it) and every declared parameter of its plugin, with units, bounds and defaults.

use serde::Serialize;

use crate::backend::PluginInfo;

/// Deepest table nesting walked.
const MAX_DEPTH: usize = 8;
/// Most fields listed.
const MAX_FIELDS: usize = 2000;

/// One form field.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Field {
    /// Dotted key (`map.x_range`, `swarm.pso.c_local`).
    pub key: String,
    /// Section heading.
    pub group: String,
    /// `number`, `bool`, `text` (strings, expressions and arrays, as TOML).
    pub kind: &'static str,
    /// The value as `--set` takes it.
    pub value: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub default: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub doc: Option<String>,
}

/// The fields of a scenario text (its `swarm` table replaced by the plugin's parameters).
pub fn fields(text: &str, plugin: Option<&PluginInfo>) -> Result<Vec<Field>, String> {
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
    let mut out = Vec::new();
    walk(&table, "", 0, &mut out);
    out.retain(|f| !f.key.starts_with("swarm."));
    if let Some(p) = plugin {
        let given = table
            .get("swarm")
            .and_then(|s| s.get(&p.name))
            .and_then(|t| t.as_table());
        for spec in &p.params {
            let value = given
                .and_then(|g| g.get(&spec.name))
                .map_or_else(|| number_text(spec.default), value_text);
            out.push(Field {
                key: format!("swarm.{}.{}", p.name, spec.name),
                group: format!("plugin {}", p.name),
                kind: "number",
                value,
                unit: Some(spec.unit.clone()),
                lower: Some(spec.lower),
                upper: Some(spec.upper),
                default: Some(spec.default),
                doc: Some(spec.doc.clone()),
            });
        }
    }
    Ok(out)
}

fn walk(table: &toml::Table, prefix: &str, depth: usize, out: &mut Vec<Field>) {
    if depth > MAX_DEPTH {
        return;
    }
    for (k, v) in table {
        if out.len() >= MAX_FIELDS {
            return;
        }
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let group = key
            .split_once('.')
            .map_or("general", |(g, _)| g)
            .to_string();
        let kind = match v {
            toml::Value::Table(t) => {
                walk(t, &key, depth + 1, out);
                continue;
            }
            // Arrays of tables (map models) belong to the map editor.
            toml::Value::Array(a) if a.iter().any(toml::Value::is_table) => continue,
            toml::Value::Integer(_) | toml::Value::Float(_) => "number",
            toml::Value::Boolean(_) => "bool",
            _ => "text",
        };
        out.push(Field {
            unit: unit_of(&key),
            key,
            group,
            kind,
            value: value_text(v),
            lower: None,
            upper: None,
            default: None,
            doc: None,
        });
    }
}

/// The unit a key's name carries (`_m`, `_mps`, `_s`, `sample_time_*`, `time_*`).
fn unit_of(key: &str) -> Option<String> {
    let last = key.rsplit('.').next().unwrap_or(key);
    let suffixes = [
        ("_mps2", "m/s²"),
        ("_mps", "m/s"),
        ("_rad", "rad"),
        ("_deg", "°"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    for (s, u) in suffixes {
        if last.ends_with(s) {
            return Some(u.into());
        }
    }
    (last.starts_with("sample_time") || last.starts_with("time_")).then(|| "s".into())
}

fn number_text(x: f64) -> String {
    toml::Value::Float(x).to_string()
}

/// A value as `--set` parses it back (TOML syntax; a plain string unquoted).
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}
