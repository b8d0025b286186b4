//! Flight-log events written beside the tick records: what the fixed-size records cannot hold
//! (plugin names, parameter values, operator commands). Written by the control side, never by
//! the loop.

use serde::{Deserialize, Serialize};

use super::identity::PluginIdentity;
use crate::control::api::{Drones, FlightCommand};

/// One event. `tick` is the tick at which it took effect in the loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum LogEvent {
    /// A new plugin instance, numbered `generation`, took over at `tick`.
    PluginSwap {
        generation: u32,
        tick: u64,
        /// Built-in name or library path, as requested.
        plugin: String,
        /// All parameter values in declaration order.
        params: Vec<f64>,
        /// The old instance's saved state was handed to the new one.
        handover: bool,
        /// Name, version and library hash of the new instance.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        identity: Option<PluginIdentity>,
    },
    /// The loop went back to the instance of `to_generation` after a fault; it now runs as
    /// `generation`.
    PluginRevert {
        generation: u32,
        tick: u64,
        to_generation: u32,
        reason: String,
    },
    /// The running plugin's parameters were replaced at `tick` (all values, declaration order).
    Params {
        generation: u32,
        tick: u64,
        values: Vec<f64>,
    },
    /// An operator's flight command took effect at `tick`.
    Control {
        tick: u64,
        command: FlightCommand,
        drones: Drones,
    },
    /// A plugin fault (error, panic, NaN) at `tick`.
    Fault {
        tick: u64,
        drone: Option<u32>,
        message: String,
    },
    /// A fleet link changed state.
    Link {
        tick: u64,
        fleet: String,
        status: String,
    },
    /// A mission step started, finished or failed (`status`: `start`, `done`, `failed: …`) at
    /// about `tick` (the control side's newest snapshot).
    Mission {
        tick: u64,
        /// 1-based step number.
        step: u32,
        /// Its line in the mission file (0 for a built-in mission).
        line: u32,
        action: String,
        drones: Drones,
        status: String,
    },
}
