//! The contract between swarm-algorithm plugins and their hosts (simulator and commander).
//!
//! Everything here is `#[repr(C)]` plain data or an `extern "C"` function pointer, so a plugin
//! built as a `cdylib` by another compiler version can be loaded safely. The host owns every
//! buffer; a plugin never allocates in [`PluginVTable::step`].
//!
//! A plugin author implements [`SwarmAlgorithm`] and calls [`export_plugin!`]; a host wraps a
//! vtable (static or `dlopen`ed) in [`host::PluginInstance`].
#![no_std]

pub mod command;
pub mod env;
pub mod host;
pub mod layout;
pub mod observation;
pub mod params;
pub mod plugin;
pub mod random;
pub mod text;
pub mod vtable;

pub use command::{CommandFault, CommandVerdict, ControlMode, UpperCommand};
pub use env::{ArenaView, EnvironmentView, Face, LidarView, ObstacleView, ShillAgent, TerrainView};
pub use layout::LAYOUT_HASH;
pub use observation::{AgentObservation, ObserverView};
pub use params::ParamSpec;
pub use plugin::{Capacity, Env, Heard, Input, Lidar, StepError, SwarmAlgorithm};
pub use random::{RandomSource, RandomStream};
pub use text::{ErrorText, StrRef};
pub use vtable::{
    ABI_VERSION, CreateInfo, ENTRY_SYMBOL_PREFIX, PluginVTable, Status, StepInput, StepOutput,
};
