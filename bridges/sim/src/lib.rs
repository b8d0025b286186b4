//! Virtual drones for the commander: a fleet of coflyers-sim motion-model agents that behaves
//! like a fleet of real drones behind a bridge.
//!
//! [`VirtualFleet`] holds the logic and is driven without sockets: [`VirtualFleet::apply`] a
//! received [`coflyers_wire::message::DroneCommand`], [`VirtualFleet::advance`] the motion
//! model to a time, read [`VirtualFleet::states`]. The `coflyers-bridge-sim` binary wraps it in
//! the bridge runtime's loop as the [`SimBridge`] device. [`BridgeOptions`] reads the fleet
//! file's `[fleet.bridge_options]`.

mod bridge;
mod fleet;
mod options;

pub use bridge::{SimBridge, SimBridgeArgs};
pub use fleet::{
    BATTERY_CRITICAL_FRAC, BATTERY_LOW_FRAC, DronePhase, FleetCounters, LAND_SPEED_MPS,
    LAND_TOLERANCE_M, SimBridgeError, VERTICAL_SPEED_MPS, VirtualFleet, VirtualFleetConfig,
};
pub use options::BridgeOptions;
