//! Semantic checks of a deserialized scenario, each error naming the file, line and key.

use super::bounds;
use super::error::{ConfigError, Place};
use super::places::Places;
use super::{InitialPositions, Scenario};

/// Checks the values that have the right type but are not allowed.
pub(crate) fn check(s: &Scenario, table: &toml::Table, places: &Places) -> Result<(), ConfigError> {
    let bad = |key: &str, message: String| Err(ConfigError::invalid(places.place(key), message));
    finite(table, "", &|key| places.place(key))?;
    if s.number < 1 {
        return bad("number", "the number of agents must be at least 1".into());
    }
    bounds::agents(s, places)?;
    let positive = [
        ("time_max", s.time_max),
        ("sample_time_motion", s.sample_time_motion),
        ("sample_time_control_upper", s.sample_time_control_upper),
        ("sample_time_control_bottom", s.sample_time_control_bottom),
        ("time_interval_save", s.time_interval_save),
    ];
    for (key, x) in positive {
        if x.is_nan() || x <= 0.0 {
            return bad(key, format!("must be greater than 0, found {x}"));
        }
    }
    let ranges = [
        ("map.x_range", s.map.x_range),
        ("map.y_range", s.map.y_range),
        ("map.z_range", s.map.z_range),
    ];
    for (key, range) in ranges {
        if let Some([lo, hi]) = range
            && lo >= hi
        {
            return bad(
                key,
                format!("the minimum must be below the maximum, found [{lo}, {hi}]"),
            );
        }
    }
    if s.map.shill.spacing_m.is_nan() || s.map.shill.spacing_m <= 0.0 {
        return bad(
            "map.shill.spacing_m",
            format!("must be greater than 0, found {}", s.map.shill.spacing_m),
        );
    }
    if !matches!(s.map.shill.dim, 2 | 3) {
        return bad(
            "map.shill.dim",
            format!("must be 2 or 3, found {}", s.map.shill.dim),
        );
    }
    match &s.initial {
        InitialPositions::Grid { columns, .. } if *columns < 1 => {
            bad("initial.columns", "must be at least 1".into())
        }
        InitialPositions::Explicit { positions_m } if positions_m.len() != s.number => bad(
            "initial.positions_m",
            format!(
                "{} positions for {} agents (`number`)",
                positions_m.len(),
                s.number
            ),
        ),
        InitialPositions::Uniform { min_m, max_m } => match (0..3).find(|&a| min_m[a] > max_m[a]) {
            Some(a) => bad(
                &format!("initial.min_m[{a}]"),
                format!("the minimum {} is above the maximum {}", min_m[a], max_m[a]),
            ),
            None => Ok(()),
        },
        _ => Ok(()),
    }?;
    // Step counts, control periods, motion parameters and the (evaluated) initial positions.
    bounds::check(s, places)
}

/// Every float of the table is finite.
fn finite(t: &toml::Table, prefix: &str, place: &dyn Fn(&str) -> Place) -> Result<(), ConfigError> {
    for (k, v) in t {
        if let Some((path, x)) = non_finite(v) {
            let key = if prefix.is_empty() {
                format!("{k}{path}")
            } else {
                format!("{prefix}.{k}{path}")
            };
            return Err(ConfigError::invalid(
                place(&key),
                format!("must be a finite number, found {x}"),
            ));
        }
    }
    Ok(())
}

/// The first non-finite float in `v` and its path below `v` (`.a[2]`); no key is built for the
/// values that are fine, so a huge array costs no allocation per element.
fn non_finite(v: &toml::Value) -> Option<(String, f64)> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some((String::new(), *x)),
        toml::Value::Table(t) => t
            .iter()
            .find_map(|(k, v)| non_finite(v).map(|(p, x)| (format!(".{k}{p}"), x))),
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| non_finite(v).map(|(p, x)| (format!("[{i}]{p}"), x))),
        _ => None,
    }
}
