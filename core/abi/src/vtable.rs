//! The C-ABI function table every plugin exports.

use core::ffi::c_void;

use crate::command::UpperCommand;
use crate::env::{EnvironmentView, LidarView};
use crate::observation::{AgentObservation, ObserverView};
use crate::params::ParamSpec;
use crate::random::RandomSource;
use crate::text::{ErrorText, StrRef};

/// Bumped on any incompatible change of the types in this crate.
pub const ABI_VERSION: u32 = 3;

/// Prefix of the symbol a `cdylib` plugin exports (`extern "C" fn() -> *const PluginVTable`);
/// the rest is the crate name, so several plugins can be linked into one binary.
pub const ENTRY_SYMBOL_PREFIX: &str = "coflyers_plugin_entry_v1_";

/// Result of a plugin call.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status(pub i32);

impl Status {
    pub const OK: Self = Self(0);
    /// The plugin reported an error (message in the `ErrorText`).
    pub const ERROR: Self = Self(1);
    /// The plugin panicked; the panic was caught at the boundary.
    pub const PANIC: Self = Self(2);
    /// The host passed something the plugin cannot use (wrong parameter count, capacity).
    pub const INVALID_INPUT: Self = Self(3);
    /// The optional operation is not supported.
    pub const UNSUPPORTED: Self = Self(4);
    /// A caller-supplied buffer was too small.
    pub const BUFFER_TOO_SMALL: Self = Self(5);
}

/// Arguments of `create`: parameter values in declaration order and fixed capacities.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct CreateInfo {
    pub params: *const f64,
    pub n_params: u32,
    /// Largest agent count `step` will ever be called with.
    pub max_agents: u32,
    /// Largest shill count in the environment.
    pub max_shills: u32,
    pub _reserved: u32,
}

/// Input of one upper-control tick.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct StepInput {
    pub time_s: f64,
    /// Upper-control period.
    pub dt_s: f64,
    pub n_agents: u32,
    /// 1 if `lidar` is valid.
    pub has_lidar: u32,
    pub agents: *const AgentObservation,
    pub env: *const EnvironmentView,
    pub lidar: LidarView,
    pub random: RandomSource,
    /// What each agent knows of itself and whom it hears (all null: the `agents` rows are
    /// everyone's view, and everyone hears everyone).
    pub view: ObserverView,
}

/// Output of one tick: one command per agent, same order as the input.
#[repr(C)]
#[derive(Debug)]
pub struct StepOutput {
    pub n_agents: u32,
    pub _reserved: u32,
    pub commands: *mut UpperCommand,
    pub error: ErrorText,
}

/// Plugin metadata and entry points.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct PluginVTable {
    pub abi_version: u32,
    /// `size_of::<PluginVTable>()` as the plugin sees it.
    pub vtable_size: u32,
    /// [`crate::LAYOUT_HASH`] of the plugin's copy of this crate.
    pub layout_hash: u64,
    pub name: StrRef,
    pub version: StrRef,
    pub description: StrRef,
    pub params: *const ParamSpec,
    pub n_params: u32,
    pub _reserved: u32,
    pub create: unsafe extern "C" fn(
        info: *const CreateInfo,
        out_instance: *mut *mut c_void,
        error: *mut ErrorText,
    ) -> Status,
    pub step: unsafe extern "C" fn(
        instance: *mut c_void,
        input: *const StepInput,
        output: *mut StepOutput,
    ) -> Status,
    pub destroy: unsafe extern "C" fn(instance: *mut c_void),
    /// Replace the parameters of a live instance (same count and order as `params`).
    pub set_params: Option<
        unsafe extern "C" fn(
            instance: *mut c_void,
            params: *const f64,
            n: u32,
            error: *mut ErrorText,
        ) -> Status,
    >,
    /// Serialise the instance's internal state into `buf`; writes the length to `len`.
    pub save_state: Option<
        unsafe extern "C" fn(
            instance: *mut c_void,
            buf: *mut u8,
            cap: usize,
            len: *mut usize,
        ) -> Status,
    >,
    /// Restore state saved by the same plugin (possibly an older build) before the first step.
    pub restore_state:
        Option<unsafe extern "C" fn(instance: *mut c_void, buf: *const u8, len: usize) -> Status>,
}

// SAFETY: the vtable is immutable static data (function pointers and 'static strings).
unsafe impl Sync for PluginVTable {}
unsafe impl Send for PluginVTable {}
