#![doc = include_str!("../README.md")]

pub mod auth;
pub mod backend;
pub mod config;
mod error;
mod events;
pub mod flight;
mod form;
pub mod render;
mod routes;
pub mod runs;
pub mod scenarios;
mod server;
pub mod sim_run;

pub use backend::{Backend, ParamInfo, PluginInfo};
pub use config::StudioConfig;
pub use error::StudioError;
pub use server::{Studio, serve};
