//! PX4 bridge: flies PX4 vehicles in OFFBOARD mode over MAVLink UDP, without ROS or MAVROS.
//!
//! [`frames`] converts between our ENU world and each vehicle's local NED frame, [`setpoint`]
//! maps [`coflyers_wire::message::DroneCommand`]s to MAVLink setpoints and commands,
//! [`vehicle`] runs one vehicle's MAVLink session (heartbeats, mode, arming, acks, telemetry,
//! failsafes), [`options`] reads `[fleet.bridge_options]`, [`resolve`] turns them and the
//! arguments into vehicle configurations, and [`Px4Bridge`] is the bridge-runtime device.
mod bridge;
pub mod frames;
pub mod options;
pub mod resolve;
pub mod setpoint;
pub mod vehicle;

pub use bridge::Px4Bridge;
pub use resolve::Px4BridgeArgs;
