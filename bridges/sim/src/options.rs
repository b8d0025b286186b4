//! `[fleet.bridge_options]` of a `sim` fleet: defaults the command line may override.

use std::path::{Path, PathBuf};

use coflyers_bridge_runtime::COMMON_KEYS;
use coflyers_wire::fleet::FleetEntry;
use coflyers_wire::fleet::options::{BridgeOptionError, OptionReader};

/// The bridge options a fleet file may give a `coflyers-bridge-sim` fleet, besides the
/// runtime's common ones (`rate_hz`, `silence_hover_s`, `silence_land_s`, `stop_timeout_s`).
/// Every key is optional; unknown keys are errors naming the place.
///
/// ```toml
/// [fleet.bridge_options]
/// scenario = "vasarhelyi.toml"   # relative to the fleet file
/// set = ["motion_model_type=point_mass"]   # scenario overrides, as --set
/// airborne = false               # start at the scenario's heights
/// battery_flight_s = 900         # flight time of a full battery
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BridgeOptions {
    /// Scenario file, resolved against the fleet file's directory.
    pub scenario: Option<PathBuf>,
    /// Scenario overrides `key=value`, applied before the command line's `--set`.
    pub set: Vec<String>,
    /// Start in the air at the scenario's initial heights.
    pub airborne: Option<bool>,
    /// Flight time of a full battery, s.
    pub battery_flight_s: Option<f64>,
}

/// The sim bridge's own keys.
pub const KEYS: &[&str] = &["scenario", "set", "airborne", "battery_flight_s"];

impl BridgeOptions {
    /// Reads `entry.bridge_options`; relative paths are resolved against `base_dir`.
    pub fn from_entry(entry: &FleetEntry, base_dir: &Path) -> Result<Self, BridgeOptionError> {
        let r = OptionReader::new(entry, crate::SimBridge::PROGRAM_NAME);
        let keys: Vec<&str> = KEYS.iter().chain(COMMON_KEYS).copied().collect();
        r.reject_unknown(&keys)?;
        Ok(Self {
            scenario: r.path_in("scenario", base_dir)?,
            set: r.strings("set")?.unwrap_or_default(),
            airborne: r.bool("airborne")?,
            battery_flight_s: r.positive("battery_flight_s")?,
        })
    }
}
