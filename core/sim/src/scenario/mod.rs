//! Scenario configuration: the original's `parameters.xml` module tree, in TOML.
//!
//! A scenario file is parsed with spans, `--set dotted.name=value` overrides are applied, then
//! expression values (strings starting with `=`, e.g. `v_max = "=1.2 * swarm.vasarhelyi.v_flock"`)
//! are resolved, so derived values follow overrides as in the original. Every error names the
//! file, line and dotted key.

mod bounds;
mod deserialize;
mod error;
mod expr;
pub(crate) mod limits;
mod load;
mod models;
mod overrides;
mod places;
mod positions;
mod ranges;
mod resolve;
mod sample_times;
mod schema;
mod sensor;
mod spans;
mod terrain;
mod unit;
mod validate;
mod write;

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use error::{ConfigError, Place};
pub use expr::{Expr, ExprError, ExprValue, Lookup, Reference};
pub use limits::{
    MAX_AGENTS, MAX_EXPRESSION_DEPTH, MAX_MOTION_STEPS, MAX_POSITION_M, MAX_RECORDED_STATES,
};
pub use load::{Override, load_file, load_str};
pub use models::{ModelInstance, ModelParams, ModelParamsError, PerInstance};
pub use sample_times::steps_per_period;
pub(crate) use sample_times::whole_steps;
pub use sensor::{MAX_BEAMS, SensorParams};
pub use terrain::{DEFAULT_BUILTIN_COLS, DEFAULT_BUILTIN_ROWS, TerrainParams};
pub use unit::{MAX_DELAY_TICKS, MAX_PAIRS, MAX_RING_STATES, UnitParams, whole_ticks};

use crate::evaluation::params::{Couzin2002EvaParams, Evaluation0Params, Vicsek1995EvaParams};
use crate::motion::params::{MotionModelKind, MotionParams};

/// Which random stream drives the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RngKind {
    /// ChaCha8, seeded from `seed`: fast and platform-independent.
    #[default]
    Fast,
    /// MATLAB's default stream (mt19937ar, `seed` 0 means MATLAB's 5489), for reference runs.
    Matlab,
}

/// Initial positions of the agents (`initial`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialPositions {
    /// Row-by-row grid: agent k at `origin + (k mod columns, k div columns, 0) · spacing`.
    Grid {
        columns: usize,
        spacing_m: f64,
        origin_m: [f64; 3],
    },
    /// Per-axis expressions in `k` (0-based agent index) and `number`, evaluated left to right
    /// as MATLAB does, so imported scenarios reproduce the original's start bit for bit.
    Formula { x: String, y: String, z: String },
    /// Uniform in a box, drawn from the scenario stream: all x, then all y, then all z
    /// (MATLAB's `rand(1,N)*(max-min)+min` per row). An axis with `min == max` is set to `min`
    /// without drawing, as the original's `zeros(1,N)+z` rows.
    Uniform { min_m: [f64; 3], max_m: [f64; 3] },
    /// One position per agent.
    Explicit { positions_m: Vec<[f64; 3]> },
}

/// `noise`: the observation noise the swarm algorithm sees.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseParams {
    /// Std of the additive Gaussian noise on each observed velocity component, m/s.
    pub velocity_noise: f64,
}

/// `map.shill`: how shill agents are generated from the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShillParams {
    /// Generate shill agents at all.
    pub activate: bool,
    /// Spacing along the wall, m (Vásárhelyi's `dr_shill`).
    pub spacing_m: f64,
    /// Height of the horizontal cut plane, m (the algorithm's flight height).
    pub height_m: f64,
    /// 2 (points on the cut at `height_m`) or 3 (points on the faces).
    pub dim: u32,
}

impl Default for ShillParams {
    fn default() -> Self {
        Self {
            activate: true,
            spacing_m: 0.1,
            height_m: 0.7,
            dim: 2,
        }
    }
}

/// `map`: arena range walls (floor and ceiling included), placed STL models and shill agents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapParams {
    /// Build a map at all (the original's `activate`).
    pub activate: bool,
    /// Wrap positions around the range on each axis.
    pub activate_periodic_boundary: bool,
    /// [min, max] in m; absent means no walls on that axis.
    pub x_range: Option<[f64; 2]>,
    pub y_range: Option<[f64; 2]>,
    pub z_range: Option<[f64; 2]>,
    pub shill: ShillParams,
    /// Placed STL models (`[[map.model]]`), in map order before the range walls.
    #[serde(default)]
    pub model: Vec<ModelParams>,
    /// The elevation map (`[map.terrain]`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terrain: Option<TerrainParams>,
}

impl Default for MapParams {
    fn default() -> Self {
        Self {
            activate: true,
            activate_periodic_boundary: false,
            x_range: Some([-15.0, 15.0]),
            y_range: Some([-15.0, 15.0]),
            z_range: Some([0.0, 2.0]),
            shill: ShillParams::default(),
            model: Vec::new(),
            terrain: None,
        }
    }
}

/// `evaluation`: parameters of each metric.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaluationParams {
    pub evaluation_0: Evaluation0Params,
    /// `evaluation.vicsek1995_eva`.
    pub vicsek1995_eva: Vicsek1995EvaParams,
    /// `evaluation.couzin2002_eva`.
    pub couzin2002_eva: Couzin2002EvaParams,
}

/// Switches that reproduce a bug of the original where a reference comparison needs it.
/// All off by default: we do the right thing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompatParams {}

/// A fully resolved scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Used in the run directory name.
    pub name: String,
    /// Number of agents N.
    pub number: usize,
    /// Simulated duration, s.
    pub time_max: f64,
    /// Integration step, s.
    pub sample_time_motion: f64,
    /// Swarm algorithm + evaluation period, s.
    pub sample_time_control_upper: f64,
    /// Low-level controller period, s.
    pub sample_time_control_bottom: f64,
    /// Trajectory recording interval, s.
    #[serde(default = "one")]
    pub time_interval_save: f64,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub rng: RngKind,
    pub motion_model_type: MotionModelKind,
    /// Plugin name; its parameters live in `swarm.<name>`.
    pub swarm_algorithm_type: String,
    pub evaluation_metric_type: String,
    pub initial: InitialPositions,
    #[serde(default)]
    pub noise: NoiseParams,
    /// Parameters per algorithm (`swarm.<algorithm>.<param>`), checked against the plugin's
    /// declared parameters when the world is built.
    #[serde(default)]
    pub swarm: BTreeMap<String, BTreeMap<String, f64>>,
    #[serde(default)]
    pub evaluation: EvaluationParams,
    #[serde(default)]
    pub motion: MotionParams,
    #[serde(default)]
    pub map: MapParams,
    /// The lidar (`[sensor]`); off by default.
    #[serde(default)]
    pub sensor: SensorParams,
    /// robotsim's realistic unit model (`[unit]`); off by default.
    #[serde(default)]
    pub unit: UnitParams,
    #[serde(default)]
    pub compat: CompatParams,
    /// Where each key was defined, for error messages after loading.
    #[serde(skip)]
    pub origin: SourceMap,
}

fn one() -> f64 {
    1.0
}

/// Maps dotted keys to the file and line that defined them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceMap {
    pub file: Option<PathBuf>,
    /// Dotted key → 1-based line.
    pub lines: BTreeMap<String, usize>,
}

impl SourceMap {
    /// `"file:line: key"`, or just the key where its place is unknown (e.g. a default).
    pub fn describe(&self, key: &str) -> String {
        let file = self
            .file
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "<scenario>".into());
        // Array elements on their array's line have no entry of their own.
        let line = self.lines.get(key).copied().or_else(|| {
            key.ends_with(']')
                .then(|| error::nearest_line(&self.lines, key))
                .flatten()
        });
        match line {
            Some(line) => format!("{file}:{line}: {key}"),
            None => format!("{file}: {key}"),
        }
    }
}
