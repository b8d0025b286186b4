//! The settings every bridge shares: the common command-line arguments, the same keys in
//! `[fleet.bridge_options]`, one default and one validation rule for each.

use std::path::PathBuf;

use anyhow::{Result, bail};
use coflyers_wire::fleet::FleetEntry;
use coflyers_wire::fleet::options::OptionReader;

/// Loop rates every bridge accepts, Hz (inclusive).
pub const RATE_RANGE_HZ: (f64, f64) = (20.0, 1000.0);
/// Commander silence after which a flying drone holds its position, s (default).
pub const DEFAULT_SILENCE_HOVER_S: f64 = 0.5;
/// Commander silence after which a flying drone lands, s (default).
pub const DEFAULT_SILENCE_LAND_S: f64 = 3.0;
/// How long the stop policy waits for landings to be confirmed, s (default).
pub const DEFAULT_STOP_TIMEOUT_S: f64 = 30.0;

/// The `[fleet.bridge_options]` keys the runtime reads for every bridge.
pub const COMMON_KEYS: &[&str] = &[
    "rate_hz",
    "silence_hover_s",
    "silence_land_s",
    "stop_timeout_s",
];

/// The arguments every bridge program takes (each bridge flattens its own after them).
#[derive(clap::Args, Debug, Clone)]
pub struct CommonArgs {
    /// The fleet file (TOML).
    pub fleet_file: PathBuf,
    /// Name of the fleet to fly.
    #[arg(long)]
    pub fleet: String,
    /// Loop rate, Hz, in [20, 1000] (default: `bridge_options.rate_hz`, else the bridge's).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Commander silence after which a flying drone hovers, s (default
    /// `bridge_options.silence_hover_s`, else 0.5).
    #[arg(long)]
    pub silence_hover_s: Option<f64>,
    /// Commander silence after which a flying drone lands, s; must exceed the hover time
    /// (default `bridge_options.silence_land_s`, else 3).
    #[arg(long)]
    pub silence_land_s: Option<f64>,
    /// On SIGINT / SIGTERM, how long to wait for the landings to be confirmed, s (default
    /// `bridge_options.stop_timeout_s`, else 30).
    #[arg(long)]
    pub stop_timeout_s: Option<f64>,
    /// Run without a commander link (the drones sit, or hover): checks the setup.
    #[arg(long)]
    pub no_link: bool,
    /// Only warnings and errors (no start-up line, events or periodic counters).
    #[arg(short, long)]
    pub quiet: bool,
}

/// The runtime's settings of one fleet, resolved and validated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Commander silence → hover, s.
    pub silence_hover_s: f64,
    /// Commander silence → land, s.
    pub silence_land_s: f64,
    /// Stop policy's wait for confirmed landings, s.
    pub stop_timeout_s: f64,
}

impl Settings {
    /// Command line, then `entry`'s `bridge_options`, then the defaults (`default_rate_hz` for
    /// the rate). Errors name the setting, the fleet and (for file values) the place.
    pub fn resolve(
        args: &CommonArgs,
        entry: &FleetEntry,
        program: &str,
        default_rate_hz: f64,
    ) -> Result<Self> {
        let r = OptionReader::new(entry, program);
        let file = |key: &str| r.positive(key);
        let s = Self {
            rate_hz: args.rate_hz.or(file("rate_hz")?).unwrap_or(default_rate_hz),
            silence_hover_s: args
                .silence_hover_s
                .or(file("silence_hover_s")?)
                .unwrap_or(DEFAULT_SILENCE_HOVER_S),
            silence_land_s: args
                .silence_land_s
                .or(file("silence_land_s")?)
                .unwrap_or(DEFAULT_SILENCE_LAND_S),
            stop_timeout_s: args
                .stop_timeout_s
                .or(file("stop_timeout_s")?)
                .unwrap_or(DEFAULT_STOP_TIMEOUT_S),
        };
        if r.get("silence_hold_s").is_some() {
            bail!(r.error(
                "silence_hold_s",
                "renamed `silence_hover_s` (one name in every bridge)"
            ));
        }
        s.validate()
            .map_err(|m| anyhow::anyhow!("fleet `{}`: {m}", entry.name))?;
        Ok(s)
    }

    /// The one rule: rate in [`RATE_RANGE_HZ`], 0 < silence_hover_s < silence_land_s, a
    /// positive stop timeout, all finite.
    pub fn validate(&self) -> Result<(), String> {
        let (lo, hi) = RATE_RANGE_HZ;
        if !(self.rate_hz.is_finite() && (lo..=hi).contains(&self.rate_hz)) {
            return Err(format!("rate_hz {}: must be in [{lo}, {hi}]", self.rate_hz));
        }
        let (h, l) = (self.silence_hover_s, self.silence_land_s);
        if !(h.is_finite() && l.is_finite() && h > 0.0 && l > h) {
            return Err(format!(
                "silence_hover_s {h} and silence_land_s {l}: need 0 < silence_hover_s < silence_land_s"
            ));
        }
        if !(self.stop_timeout_s.is_finite() && self.stop_timeout_s > 0.0) {
            return Err(format!(
                "stop_timeout_s {}: must be a positive number of seconds",
                self.stop_timeout_s
            ));
        }
        Ok(())
    }
}
