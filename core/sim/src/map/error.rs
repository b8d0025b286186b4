//! Errors of map construction and shill generation; each names the offending field (and an
//! STL error its file).

use std::path::PathBuf;

use thiserror::Error;

use super::stl::StlError;
use super::terrain::TerrainError;
use crate::scenario::ModelParamsError;

/// An invalid `map` parameter.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MapError {
    /// A range whose bounds are not increasing.
    #[error("map.{axis}_range: min {min} must be < max {max}")]
    Range { axis: char, min: f64, max: f64 },
    /// A range with an infinite or NaN bound.
    #[error("map.{axis}_range: bounds [{min}, {max}] must be finite")]
    RangeNotFinite { axis: char, min: f64, max: f64 },
    /// A non-positive or non-finite shill spacing.
    #[error("map.shill.spacing_m: {0} must be finite and > 0")]
    ShillSpacing(f64),
    /// A non-finite cut height.
    #[error("map.shill.height_m: {0} must be finite")]
    ShillHeight(f64),
    /// A shill dimension other than 2 or 3.
    #[error("map.shill.dim: {0} must be 2 or 3")]
    ShillDim(u32),
    /// A model's STL file cannot be read.
    #[error("map.model[{index}]: {error}")]
    Stl { index: usize, error: StlError },
    /// `stl = "builtin:<name>"` with a name that is not a built-in mesh.
    #[error(
        "map.model[{index}]: no built-in mesh `{name}` (built in: cube, cylinder, sphere, ring)"
    )]
    Builtin { index: usize, name: String },
    /// A model's fields do not describe a set of instances.
    #[error("map.model[{index}] ({}): {error}", stl.display())]
    Model {
        index: usize,
        stl: PathBuf,
        error: ModelParamsError,
    },
    /// The terrain cannot be read or generated.
    #[error(transparent)]
    Terrain(#[from] TerrainError),
    /// `map.terrain` with both or neither of `png` and `builtin`.
    #[error("map.terrain: give exactly one of `png` and `builtin`")]
    TerrainSource,
}
