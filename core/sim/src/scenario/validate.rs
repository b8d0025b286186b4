//! Semantic checks of a deserialized scenario, each error naming the file, line and key.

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
        InitialPositions::Formula { .. } => s
            .initial_positions_at(&mut || 0.5, &|key| places.place(key))
            .map(|_| ()),
        _ => Ok(()),
    }
}

/// Every float of the table is finite.
fn finite(t: &toml::Table, prefix: &str, place: &dyn Fn(&str) -> Place) -> Result<(), ConfigError> {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        finite_value(v, &key, place)?;
    }
    Ok(())
}

fn finite_value(
    v: &toml::Value,
    key: &str,
    place: &dyn Fn(&str) -> Place,
) -> Result<(), ConfigError> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => Err(ConfigError::invalid(
            place(key),
            format!("must be a finite number, found {x}"),
        )),
        toml::Value::Table(t) => finite(t, key, place),
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                finite_value(item, &format!("{key}[{i}]"), place)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}
