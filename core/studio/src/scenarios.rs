//! Scenario sources: a shipped file of `configs/`, an uploaded TOML, or a CoFlyers XML through
//! the importer; and loading one with the form's overrides exactly as `coflyers sim --set` does.

use std::path::{Path, PathBuf};

use coflyers_sim::import::{ImportOptions, default_name, import_str};
use coflyers_sim::scenario::{Override, Scenario, load_file, load_str};
use serde::{Deserialize, Serialize};

use crate::backend::PluginInfo;

/// Largest uploaded scenario or XML, bytes.
pub const MAX_UPLOAD_BYTES: usize = 4 << 20;

/// Where a scenario comes from.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Source {
    /// A file name in the configs directory (`pso.toml`).
    Shipped { name: String },
    /// An uploaded TOML scenario.
    Toml { name: String, text: String },
    /// An uploaded CoFlyers `parameters*.xml`, converted by the importer.
    Xml { name: String, text: String },
}

/// A scenario's TOML text and the label its errors name.
#[derive(Clone, Debug)]
pub struct ScenarioText {
    /// The file the text came from (relative paths inside resolve against its directory).
    pub label: PathBuf,
    pub text: String,
    /// The importer's notes on an XML (what was mapped how).
    pub notes: Vec<String>,
}

/// One shipped scenario.
#[derive(Clone, Debug, Serialize)]
pub struct Shipped {
    pub file: String,
    pub name: String,
    pub number: usize,
    pub algorithm: String,
    pub time_max_s: f64,
}

/// The scenario files of `dir` that load (fleet, tune and batch files do not), by file name.
pub fn list_shipped(dir: &Path) -> Vec<Shipped> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<Shipped> = entries
        .flatten()
        .filter_map(|e| {
            let file = e.file_name().to_str()?.to_string();
            if !file.ends_with(".toml") {
                return None;
            }
            let s = load_file(&e.path(), &[]).ok()?;
            Some(Shipped {
                file,
                name: s.name,
                number: s.number,
                algorithm: s.swarm_algorithm_type,
                time_max_s: s.time_max,
            })
        })
        .collect();
    out.sort_by(|a, b| a.file.cmp(&b.file));
    out
}

fn plain_file_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
}

/// Reads a source into TOML text. Shipped names are plain file names of `configs_dir` (no
/// path); uploads are bounded by [`MAX_UPLOAD_BYTES`].
/// An XML is imported as `coflyers import` does, knowing the `plugins`' parameter names.
pub fn read(
    source: &Source,
    configs_dir: &Path,
    plugins: &[PluginInfo],
) -> Result<ScenarioText, String> {
    match source {
        Source::Shipped { name } => {
            if !plain_file_name(name) || !name.ends_with(".toml") {
                return Err(format!(
                    "`{name}`: not a scenario file name of the configs directory"
                ));
            }
            let label = configs_dir.join(name);
            let text =
                std::fs::read_to_string(&label).map_err(|e| format!("{}: {e}", label.display()))?;
            Ok(ScenarioText {
                label,
                text,
                notes: Vec::new(),
            })
        }
        Source::Toml { name, text } => {
            check_upload(name, text)?;
            Ok(ScenarioText {
                label: PathBuf::from(name),
                text: text.clone(),
                notes: Vec::new(),
            })
        }
        Source::Xml { name, text } => {
            check_upload(name, text)?;
            let stem = name.trim_end_matches(".xml");
            let opts = ImportOptions {
                name: Some(default_name(stem)),
                plugins: Some(
                    plugins
                        .iter()
                        .map(|p| {
                            (
                                p.name.clone(),
                                p.params.iter().map(|q| q.name.clone()).collect(),
                            )
                        })
                        .collect(),
                ),
                ..ImportOptions::default()
            };
            let imported = import_str(text, name, &opts).map_err(|e| error_chain(&e))?;
            Ok(ScenarioText {
                label: PathBuf::from(format!("{stem}.toml")),
                text: imported.toml,
                notes: imported.notes,
            })
        }
    }
}

fn check_upload(name: &str, text: &str) -> Result<(), String> {
    if !plain_file_name(name) {
        return Err(format!("`{name}`: give the upload a plain file name"));
    }
    if text.len() > MAX_UPLOAD_BYTES {
        return Err(format!("{name}: larger than {MAX_UPLOAD_BYTES} bytes"));
    }
    Ok(())
}

/// One form value: a dotted key and its value as `--set` takes it.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct SetValue {
    pub key: String,
    pub value: String,
}

/// Loads the text with the form's values applied as `--set key=value` overrides, in order.
pub fn load(text: &ScenarioText, set: &[SetValue]) -> Result<Scenario, String> {
    let mut overrides = Vec::with_capacity(set.len());
    for s in set {
        let spec = format!("{}={}", s.key, s.value);
        overrides.push(
            Override::parse(&spec).map_err(|e| format!("--set {spec}: {}", error_chain(&e)))?,
        );
    }
    load_str(&text.text, Some(&text.label), &overrides).map_err(|e| error_chain(&e))
}

/// `e` and its sources joined by `: ` (what anyhow's `{:#}` prints in the CLI).
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let next = s.to_string();
        if !out.ends_with(&next) {
            out.push_str(": ");
            out.push_str(&next);
        }
        source = s.source();
    }
    out
}
