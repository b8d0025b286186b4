//! Why a commander could not be built or run.

use coflyers_wire::message::{MAX_DRONES, MAX_FLEET_DRONES};

use crate::config::ConfigError;
use crate::rt::RtError;

/// Why the commander could not be built or run.
#[derive(Debug, thiserror::Error)]
pub enum CommanderError {
    /// A config field is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A fleet names an id at or above `MAX_DRONES`.
    #[error("fleet `{fleet}`: drone id {drone} is not below MAX_DRONES ({max})", max = MAX_DRONES)]
    DroneOutOfRange { fleet: String, drone: u32 },
    /// Two fleets claim the same drone.
    #[error("drone {drone} is listed by fleet `{first}` and by fleet `{second}`")]
    DuplicateDrone {
        drone: u32,
        first: String,
        second: String,
    },
    /// A fleet is larger than one link carries.
    #[error("fleet `{fleet}` lists {count} drones; a link carries at most {max}", max = MAX_FLEET_DRONES)]
    FleetTooLarge { fleet: String, count: usize },
    /// No initial plugin was given to the builder.
    #[error("no plugin: the commander needs an initial plugin instance")]
    NoPlugin,
    /// Nothing to fly.
    #[error("no drones to fly: every fleet is empty")]
    NoDrones,
    /// The initial plugin instance was created for too few agents or shills.
    #[error(
        "plugin `{name}` was created for {capacity} agents and {shills} shills; the commander needs {agents} and {needed_shills}"
    )]
    PluginCapacity {
        name: String,
        capacity: usize,
        shills: usize,
        agents: usize,
        needed_shills: usize,
    },
    /// The initial parameter values do not match the plugin's declaration.
    #[error("plugin `{name}`: {given} parameter values for {declared} declared parameters")]
    PluginParams {
        name: String,
        given: usize,
        declared: usize,
    },
    /// The map's buffers are inconsistent.
    #[error("environment: {0}")]
    Environment(String),
    /// Real-time setup failed under the `require` policy.
    #[error(transparent)]
    Realtime(#[from] RtError),
}
