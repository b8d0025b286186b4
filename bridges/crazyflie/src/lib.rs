#![doc = include_str!("../README.md")]

pub mod commands;
pub mod crtp;
pub mod message;
pub mod session;
pub mod state;
pub mod toc;
pub mod transport;
