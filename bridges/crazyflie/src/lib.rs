#![doc = include_str!("../README.md")]

pub mod commands;
pub mod crtp;
pub mod device;
pub mod drone;
pub mod message;
pub mod options;
#[cfg(feature = "radio")]
pub mod radio;
pub mod session;
pub mod state;
pub mod toc;
pub mod transport;
