//! `[map.terrain]`: the elevation map (the original's `<map><terrain>`), a 16-bit grey PNG or a
//! built-in procedural terrain.
//!
//! ```toml
//! [map.terrain]
//! png = "terrain/canyon.png"     # relative to the scenario file; or instead:
//! # builtin = "canyon"           # with rows = 321, cols = 515 (the defaults)
//! position_m = [-236, -185, 122.84]   # x0, y0, z0
//! scale = [1, 1, 0.01]                # dx, dy (m per cell), dz (m per pixel step)
//! ```
//!
//! Heights are `(pixel − 32768)·dz + z0`; the 1-based cell (r, c) sits at `(c·dx + x0, r·dy + y0)`,
//! rows along +y. The terrain is not loaded when `map.activate = false` (as in the original).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Scenario;
use super::error::ConfigError;
use super::places::Places;
use crate::map::terrain::{BUILTIN_NAMES, MAX_TERRAIN_CELLS};

/// Rows of the built-in terrain when `rows` is not given (the original's `canyon_snow_sub.png`).
pub const DEFAULT_BUILTIN_ROWS: usize = 321;
/// Columns of the built-in terrain when `cols` is not given.
pub const DEFAULT_BUILTIN_COLS: usize = 515;

/// `map.terrain`: where the heights come from and how cells map to the world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainParams {
    /// A 16-bit greyscale PNG; a relative path is resolved against the scenario file's
    /// directory. Exactly one of `png` and `builtin` is given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub png: Option<PathBuf>,
    /// A built-in terrain: `"canyon"` (see `coflyers_sim::map::terrain`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub builtin: Option<String>,
    /// Rows (along +y) of the built-in terrain; only with `builtin`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<usize>,
    /// Columns (along +x) of the built-in terrain; only with `builtin`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cols: Option<usize>,
    /// (x0, y0, z0), m.
    pub position_m: [f64; 3],
    /// (dx, dy, dz): cell size in x and y, m, and height per pixel step, m.
    pub scale: [f64; 3],
}

impl TerrainParams {
    /// The built-in terrain's size (rows, cols), defaults filled in.
    pub fn builtin_size(&self) -> (usize, usize) {
        (
            self.rows.unwrap_or(DEFAULT_BUILTIN_ROWS),
            self.cols.unwrap_or(DEFAULT_BUILTIN_COLS),
        )
    }
}

/// Makes a relative `png` path absolute against the directory of `file`.
pub(crate) fn resolve_path(s: &mut Scenario, file: Option<&Path>) {
    let Some(dir) = file.and_then(Path::parent) else {
        return;
    };
    if let Some(png) = s.map.terrain.as_mut().and_then(|t| t.png.as_mut())
        && png.is_relative()
    {
        *png = dir.join(&*png);
    }
}

/// Checks the terrain fields, naming the file, line and key of a bad one.
pub(crate) fn check(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    let Some(t) = &s.map.terrain else {
        return Ok(());
    };
    let bad = |key: &str, message: String| {
        Err(ConfigError::invalid(
            places.place(&format!("map.terrain{key}")),
            message,
        ))
    };
    match (&t.png, &t.builtin) {
        (Some(_), Some(_)) => {
            return bad("", "give either `png` or `builtin`, not both".into());
        }
        (None, None) => {
            return bad(
                "",
                format!(
                    "needs `png = \"<16-bit grey PNG>\"` or `builtin = \"<name>\"` (built in: {})",
                    BUILTIN_NAMES.join(", ")
                ),
            );
        }
        (Some(_), None) => {
            if t.rows.is_some() || t.cols.is_some() {
                let key = if t.rows.is_some() { ".rows" } else { ".cols" };
                return bad(key, "only a built-in terrain takes a size".into());
            }
        }
        (None, Some(name)) => {
            if !BUILTIN_NAMES.contains(&name.as_str()) {
                return bad(
                    ".builtin",
                    format!(
                        "no built-in terrain `{name}` (built in: {})",
                        BUILTIN_NAMES.join(", ")
                    ),
                );
            }
            let (rows, cols) = t.builtin_size();
            for (key, n) in [(".rows", rows), (".cols", cols)] {
                if !(1..=65535).contains(&n) {
                    return bad(key, format!("must be in 1..=65535, found {n}"));
                }
            }
            if rows * cols > MAX_TERRAIN_CELLS {
                return bad(
                    "",
                    format!("{rows} × {cols} cells, above the limit of {MAX_TERRAIN_CELLS}"),
                );
            }
        }
    }
    for (k, v) in t.scale.iter().enumerate() {
        if v.is_nan() || *v <= 0.0 {
            return bad(
                &format!(".scale[{k}]"),
                format!("must be greater than 0, found {v}"),
            );
        }
    }
    Ok(())
}
