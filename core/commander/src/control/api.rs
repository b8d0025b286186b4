//! What the control plane can ask of a running commander, independent of the transport.

use serde::{Deserialize, Serialize};

/// Which drones a flight command addresses.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drones {
    All,
    Ids(Vec<u32>),
}

/// A per-drone flight command from an operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightCommand {
    Takeoff,
    /// Hand the drones to the swarm algorithm.
    Algorithm,
    Hover,
    Land,
    /// Motors off now.
    Emergency,
}

/// Which plugin to swap in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PluginRequest {
    /// A built-in plugin name, or a path to a `.so`.
    pub plugin: String,
    /// Parameter overrides by name; the rest take the scenario's values or the plugin defaults.
    #[serde(default)]
    pub params: Vec<(String, f64)>,
    /// Hand the old instance's saved state to the new one (both must support it).
    #[serde(default)]
    pub handover: bool,
}

/// One drone's live status.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DroneStatus {
    pub id: u32,
    pub fleet: String,
    /// Flight mode name.
    pub mode: String,
    /// Age of the newest pose, s; `None` if none has arrived.
    pub pose_age_s: Option<f64>,
    pub lost: bool,
    pub position_m: [f64; 3],
    pub battery_frac: Option<f64>,
    /// The bridge's flags on the newest state (`flying`, `failsafe`, `battery_low`, …; see
    /// `coflyers_wire::message::DroneState::FLAG_NAMES`).
    #[serde(default)]
    pub bridge_flags: Vec<String>,
    /// States of this drone the commander refused before any plugin saw them (non-finite,
    /// beyond the physical bounds, battery outside 0..=1, out of order).
    #[serde(default)]
    pub rejected_states: u64,
}

/// One fleet's link health.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FleetStatus {
    pub name: String,
    pub link: String,
    /// `waiting`, `alive` or `lost`.
    pub peer: String,
    pub sent: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub malformed: u64,
    pub forged: u64,
    pub replayed: u64,
    pub stale: u64,
    /// Well-formed but with values that cannot be right (non-finite, out of range, wrong
    /// type for the port).
    #[serde(default)]
    pub invalid: u64,
    /// From an address, role or drone the link does not serve.
    #[serde(default)]
    pub foreign: u64,
}

/// A snapshot of the running commander.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Version of the control protocol the commander speaks ([`super::PROTOCOL_VERSION`];
    /// docs/control-protocol.md). 0 from a commander older than the field.
    #[serde(default)]
    pub protocol_version: u32,
    pub rate_hz: f64,
    pub ticks: u64,
    pub overruns: u64,
    pub realtime: bool,
    pub lateness_us_p50: f64,
    pub lateness_us_p99: f64,
    pub lateness_us_max: f64,
    pub tick_us_p50: f64,
    pub tick_us_p99: f64,
    pub tick_us_max: f64,
    pub plugin: String,
    pub plugin_generation: u32,
    pub faults: u64,
    pub drones: Vec<DroneStatus>,
    pub fleets: Vec<FleetStatus>,
}

/// The operations the control plane exposes. Implemented by the commander's handle; each call
/// runs on the caller's (control) thread and hands work to the loop at a tick boundary.
pub trait ControlApi: Send + Sync {
    fn status(&self) -> Status;
    /// Loads and creates the plugin off the loop, then has the loop switch at a tick boundary.
    /// Returns the new generation once the loop has taken it.
    fn swap(&self, request: &PluginRequest) -> Result<u32, String>;
    /// Sets named parameters of the running plugin at the next tick boundary.
    fn set_params(&self, params: &[(String, f64)]) -> Result<(), String>;
    fn flight(&self, command: FlightCommand, drones: &Drones) -> Result<(), String>;
    /// Asks the loop to stop (land first is the operator's job).
    fn shutdown(&self) -> Result<(), String>;
}
