//! Tello bridge: flies Tello EDU drones in station mode over the text SDK, closing the position
//! loop on motion-capture poses; [`TelloBridge`] is its bridge-runtime device.
mod bridge;
pub mod controller;
pub mod drone;
pub mod fleet;
pub mod gains;
pub mod options;
pub mod resolve;
pub mod sdk;

pub use bridge::TelloBridge;
pub use resolve::TelloBridgeArgs;
