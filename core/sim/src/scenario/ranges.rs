//! `map.x_range = []` (and y, z): no walls on that axis, the original's `""`. TOML has no null,
//! so the loader turns an empty array into `None` and the writer does the reverse.

use super::Scenario;

const AXES: [&str; 3] = ["x_range", "y_range", "z_range"];

/// Removes the empty range arrays from `table`; `true` per axis that had one.
pub(crate) fn take_empty(table: &mut toml::Table) -> [bool; 3] {
    let mut empty = [false; 3];
    if let Some(map) = table.get_mut("map").and_then(|m| m.as_table_mut()) {
        for (flag, axis) in empty.iter_mut().zip(AXES) {
            if map
                .get(axis)
                .and_then(|v| v.as_array())
                .is_some_and(|a| a.is_empty())
            {
                map.remove(axis);
                *flag = true;
            }
        }
    }
    empty
}

/// Sets the ranges that were empty to `None`.
pub(crate) fn apply_empty(s: &mut Scenario, empty: [bool; 3]) {
    for (flag, range) in
        empty
            .into_iter()
            .zip([&mut s.map.x_range, &mut s.map.y_range, &mut s.map.z_range])
    {
        if flag {
            *range = None;
        }
    }
}

/// Writes `[]` for each absent range of `s` into its serialized `table`.
pub(crate) fn put_empty(s: &Scenario, table: &mut toml::Table) {
    let Some(map) = table.get_mut("map").and_then(|m| m.as_table_mut()) else {
        return;
    };
    for (range, axis) in [s.map.x_range, s.map.y_range, s.map.z_range]
        .into_iter()
        .zip(AXES)
    {
        if range.is_none() {
            map.insert(axis.to_string(), toml::Value::Array(Vec::new()));
        }
    }
}
