//! Loading a scenario: parse with spans, apply overrides, resolve expressions, deserialize,
//! validate.

use std::path::Path;

use super::Scenario;
use super::error::ConfigError;
use super::places::Places;
use super::{
    deserialize, models, overrides, ranges, resolve, sensor, spans, terrain, unit, validate,
};

pub use super::overrides::Override;

/// Reads and loads the scenario file at `path` with `overrides` applied (in order).
pub fn load_file(path: &Path, overrides: &[Override]) -> Result<Scenario, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    load_str(&text, Some(path), overrides)
}

/// Loads a scenario from TOML `text`; `file_label` names it in errors and in
/// [`Scenario::origin`].
///
/// Order, as in the original: overrides replace values before expressions are resolved, so a
/// derived value such as `v_max = "=1.2 * swarm.vasarhelyi.v_flock"` follows an overridden
/// `v_flock`. An override must name a key of the file, a setting of the schema, or a plugin
/// parameter `swarm.<algorithm>.<name>`. Relative `map.model[].stl` and `map.terrain.png` paths are resolved
/// against the directory of `file_label` (left as they are without one).
pub fn load_str(
    text: &str,
    file_label: Option<&Path>,
    overrides: &[Override],
) -> Result<Scenario, ConfigError> {
    let label = file_label.map_or_else(|| "<scenario>".to_string(), |p| p.display().to_string());
    let (mut table, lines) = spans::parse(text, &label)?;
    let mut places = Places::new(file_label, lines);
    overrides::apply(&mut table, overrides, &mut places)?;
    resolve::resolve(&mut table, &places)?;
    let empty_ranges = ranges::take_empty(&mut table);
    let mut scenario = deserialize::scenario(table.clone(), &places)?;
    ranges::apply_empty(&mut scenario, empty_ranges);
    validate::check(&scenario, &table, &places)?;
    models::check(&scenario, &places)?;
    terrain::check(&scenario, &places)?;
    sensor::check(&scenario, &places)?;
    unit::check(&scenario, &places)?;
    models::resolve_paths(&mut scenario, file_label);
    terrain::resolve_path(&mut scenario, file_label);
    scenario.origin = places.source_map();
    Ok(scenario)
}
