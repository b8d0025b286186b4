//! Host side: one wrapper over a plugin vtable, whether linked statically or `dlopen`ed, so
//! callers cannot tell the two apart.
//!
//! Errors carry the plugin's fixed-size message by value so that no error path allocates.
#![allow(clippy::result_large_err)]

use core::ffi::c_void;
use core::fmt;

use crate::command::UpperCommand;
use crate::env::{EnvironmentView, LidarView};
use crate::layout::LAYOUT_HASH;
use crate::observation::{AgentObservation, ObserverView};
use crate::params::ParamSpec;
use crate::plugin::Capacity;
use crate::random::RandomSource;
use crate::text::ErrorText;
use crate::vtable::{ABI_VERSION, CreateInfo, PluginVTable, Status, StepInput, StepOutput};

/// Why a vtable or an instance was refused.
#[derive(Clone, Copy, Debug)]
pub enum HostError {
    AbiVersion {
        plugin: u32,
        host: u32,
    },
    VTableSize {
        plugin: u32,
        host: u32,
    },
    LayoutHash {
        plugin: u64,
        host: u64,
    },
    ParamCount {
        given: usize,
        declared: usize,
    },
    /// A plugin call failed with this status and message.
    Plugin {
        status: Status,
        message: ErrorText,
    },
    /// Output size does not match the agent count.
    BufferMismatch {
        agents: usize,
        commands: usize,
    },
    TooManyAgents {
        agents: usize,
        capacity: usize,
    },
    /// A per-observer view does not fit the agent count (see [`Views`]).
    BadView,
}

impl fmt::Display for HostError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::AbiVersion { plugin, host } => {
                write!(f, "plugin ABI version {plugin}, host expects {host}")
            }
            Self::VTableSize { plugin, host } => {
                write!(f, "plugin vtable is {plugin} bytes, host expects {host}")
            }
            Self::LayoutHash { plugin, host } => write!(
                f,
                "plugin layout hash {plugin:#018x} differs from host {host:#018x} (built against another coflyers-abi)"
            ),
            Self::ParamCount { given, declared } => {
                write!(
                    f,
                    "{given} parameter values given, plugin declares {declared}"
                )
            }
            Self::Plugin { status, message } => {
                let kind = match *status {
                    Status::PANIC => "panicked",
                    Status::INVALID_INPUT => "rejected its input",
                    Status::UNSUPPORTED => "does not support this operation",
                    _ => "failed",
                };
                if message.as_str().is_empty() {
                    write!(f, "plugin {kind} (status {})", status.0)
                } else {
                    write!(f, "plugin {kind}: {}", message.as_str())
                }
            }
            Self::BufferMismatch { agents, commands } => {
                write!(f, "{agents} agents but {commands} command slots")
            }
            Self::TooManyAgents { agents, capacity } => {
                write!(
                    f,
                    "{agents} agents exceed the capacity of {capacity} given at create"
                )
            }
            Self::BadView => write!(
                f,
                "the per-observer view does not match the agent count or is not ascending"
            ),
        }
    }
}

impl core::error::Error for HostError {}

/// Checks that a vtable was built against this crate's ABI.
pub fn check_vtable(vt: &PluginVTable) -> Result<(), HostError> {
    if vt.abi_version != ABI_VERSION {
        return Err(HostError::AbiVersion {
            plugin: vt.abi_version,
            host: ABI_VERSION,
        });
    }
    let host_size = core::mem::size_of::<PluginVTable>() as u32;
    if vt.vtable_size != host_size {
        return Err(HostError::VTableSize {
            plugin: vt.vtable_size,
            host: host_size,
        });
    }
    if vt.layout_hash != LAYOUT_HASH {
        return Err(HostError::LayoutHash {
            plugin: vt.layout_hash,
            host: LAYOUT_HASH,
        });
    }
    Ok(())
}

/// Name of a vtable's plugin.
pub fn plugin_name(vt: &PluginVTable) -> &str {
    // SAFETY: checked vtables point at 'static strings of the loaded image.
    unsafe { vt.name.as_str() }
}

/// Declared parameters of a vtable.
pub fn plugin_params(vt: &PluginVTable) -> &[ParamSpec] {
    if vt.params.is_null() || vt.n_params == 0 {
        &[]
    } else {
        // SAFETY: the plugin's static table of n_params entries.
        unsafe { core::slice::from_raw_parts(vt.params, vt.n_params as usize) }
    }
}

/// Per-observer knowledge handed to [`PluginInstance::step_with_views`] (the safe side of
/// [`ObserverView`]); empty slices mean none.
#[derive(Clone, Copy, Debug, Default)]
pub struct Views<'a> {
    /// One row per agent, or empty.
    pub own: &'a [AgentObservation],
    /// `n + 1` offsets into `heard`, or empty.
    pub heard_offsets: &'a [u32],
    /// Ascending agent indices per observer.
    pub heard: &'a [u32],
}

impl Views<'_> {
    /// Checks the shapes against `n` agents (O(n + heard), no allocation) and builds the C view.
    fn raw(&self, n: usize) -> Result<ObserverView, HostError> {
        if !self.own.is_empty() && self.own.len() != n {
            return Err(HostError::BadView);
        }
        if self.heard_offsets.is_empty() {
            return Ok(ObserverView {
                own: ptr_or_null(self.own),
                ..ObserverView::NONE
            });
        }
        let o = self.heard_offsets;
        let ok = o.len() == n + 1
            && o[0] == 0
            && o[n] as usize <= self.heard.len()
            && o.windows(2).enumerate().all(|(i, w)| {
                w[0] <= w[1]
                    && w[1] as usize <= self.heard.len()
                    && self.heard[w[0] as usize..w[1] as usize]
                        .windows(2)
                        .all(|p| p[0] < p[1])
                    && self.heard[w[0] as usize..w[1] as usize]
                        .iter()
                        .all(|&j| (j as usize) < n && j as usize != i)
            });
        if !ok {
            return Err(HostError::BadView);
        }
        Ok(ObserverView {
            own: ptr_or_null(self.own),
            heard_offsets: o.as_ptr(),
            heard: self.heard.as_ptr(),
        })
    }
}

fn ptr_or_null<T>(s: &[T]) -> *const T {
    if s.is_empty() {
        core::ptr::null()
    } else {
        s.as_ptr()
    }
}

/// A live plugin instance. Dropping it calls the plugin's `destroy`.
///
/// The vtable (and the library it lives in) must outlive the instance; hosts that `dlopen`
/// keep the library alive beside it.
pub struct PluginInstance {
    vtable: *const PluginVTable,
    instance: *mut c_void,
    capacity: Capacity,
}

// SAFETY: an instance is used from one thread at a time (`&mut self` for every call); plugins
// must not use thread-local state (ABI rule), so moving it between threads is sound.
unsafe impl Send for PluginInstance {}

impl PluginInstance {
    /// Checks the vtable and creates an instance.
    ///
    /// # Safety
    /// `vtable` must point at a valid plugin table that outlives the returned instance.
    pub unsafe fn create(
        vtable: *const PluginVTable,
        params: &[f64],
        capacity: Capacity,
    ) -> Result<Self, HostError> {
        // SAFETY: caller guarantees validity.
        let vt = unsafe { &*vtable };
        check_vtable(vt)?;
        if params.len() != vt.n_params as usize {
            return Err(HostError::ParamCount {
                given: params.len(),
                declared: vt.n_params as usize,
            });
        }
        let info = CreateInfo {
            params: params.as_ptr(),
            n_params: params.len() as u32,
            max_agents: capacity.max_agents as u32,
            max_shills: capacity.max_shills as u32,
            _reserved: 0,
        };
        let mut instance = core::ptr::null_mut();
        let mut message = ErrorText::default();
        // SAFETY: all pointers valid for the call.
        let status = unsafe { (vt.create)(&info, &mut instance, &mut message) };
        if status != Status::OK || instance.is_null() {
            return Err(HostError::Plugin { status, message });
        }
        Ok(Self {
            vtable,
            instance,
            capacity,
        })
    }

    fn vt(&self) -> &PluginVTable {
        // SAFETY: valid for the instance's life (constructor contract).
        unsafe { &*self.vtable }
    }

    /// The plugin's name.
    pub fn name(&self) -> &str {
        plugin_name(self.vt())
    }

    /// The plugin's version string.
    pub fn version(&self) -> &str {
        // SAFETY: 'static string of the loaded image.
        unsafe { self.vt().version.as_str() }
    }

    /// Declared parameters.
    pub fn params(&self) -> &[ParamSpec] {
        plugin_params(self.vt())
    }

    /// Capacities given at create.
    pub fn capacity(&self) -> Capacity {
        self.capacity
    }

    /// Runs one tick. Allocation-free; a plugin error or caught panic is returned.
    #[allow(clippy::too_many_arguments)] // mirrors the C `StepInput` fields one to one
    pub fn step(
        &mut self,
        time_s: f64,
        dt_s: f64,
        agents: &[AgentObservation],
        env: &EnvironmentView,
        lidar: Option<&LidarView>,
        random: RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), HostError> {
        let views = Views::default();
        self.step_with_views(time_s, dt_s, agents, views, env, lidar, random, out)
    }

    /// [`PluginInstance::step`] with per-observer knowledge (own states, whom each hears).
    #[allow(clippy::too_many_arguments)] // mirrors the C `StepInput` fields one to one
    pub fn step_with_views(
        &mut self,
        time_s: f64,
        dt_s: f64,
        agents: &[AgentObservation],
        views: Views<'_>,
        env: &EnvironmentView,
        lidar: Option<&LidarView>,
        random: RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), HostError> {
        let view = views.raw(agents.len())?;
        if agents.len() != out.len() {
            return Err(HostError::BufferMismatch {
                agents: agents.len(),
                commands: out.len(),
            });
        }
        if agents.len() > self.capacity.max_agents {
            return Err(HostError::TooManyAgents {
                agents: agents.len(),
                capacity: self.capacity.max_agents,
            });
        }
        let input = StepInput {
            time_s,
            dt_s,
            n_agents: agents.len() as u32,
            has_lidar: lidar.is_some() as u32,
            agents: agents.as_ptr(),
            env,
            lidar: match lidar {
                Some(l) => *l,
                None => LidarView {
                    n_azimuth: 0,
                    n_elevation: 0,
                    ranges_m: core::ptr::null(),
                    azimuth_rad: core::ptr::null(),
                    elevation_rad: core::ptr::null(),
                },
            },
            random,
            view,
        };
        let mut output = StepOutput {
            n_agents: out.len() as u32,
            _reserved: 0,
            commands: out.as_mut_ptr(),
            error: ErrorText::default(),
        };
        // SAFETY: every pointer is valid for the call; the instance is exclusively borrowed.
        let status = unsafe { (self.vt().step)(self.instance, &input, &mut output) };
        if status == Status::OK {
            Ok(())
        } else {
            Err(HostError::Plugin {
                status,
                message: output.error,
            })
        }
    }

    /// Replaces the parameters of the live instance.
    pub fn set_params(&mut self, params: &[f64]) -> Result<(), HostError> {
        let Some(f) = self.vt().set_params else {
            return Err(HostError::Plugin {
                status: Status::UNSUPPORTED,
                message: ErrorText::default(),
            });
        };
        let mut message = ErrorText::default();
        // SAFETY: valid pointers for the call.
        let status = unsafe {
            f(
                self.instance,
                params.as_ptr(),
                params.len() as u32,
                &mut message,
            )
        };
        if status == Status::OK {
            Ok(())
        } else {
            Err(HostError::Plugin { status, message })
        }
    }

    /// Saves internal state into `buf`; `Ok(None)` if the plugin is stateless.
    pub fn save_state(&mut self, buf: &mut [u8]) -> Result<Option<usize>, HostError> {
        let Some(f) = self.vt().save_state else {
            return Ok(None);
        };
        let mut len = 0usize;
        // SAFETY: valid pointers for the call.
        let status = unsafe { f(self.instance, buf.as_mut_ptr(), buf.len(), &mut len) };
        match status {
            Status::OK => Ok(Some(len.min(buf.len()))),
            Status::UNSUPPORTED => Ok(None),
            s => Err(HostError::Plugin {
                status: s,
                message: ErrorText::default(),
            }),
        }
    }

    /// Restores state saved by [`PluginInstance::save_state`].
    pub fn restore_state(&mut self, buf: &[u8]) -> Result<(), HostError> {
        let Some(f) = self.vt().restore_state else {
            return Err(HostError::Plugin {
                status: Status::UNSUPPORTED,
                message: ErrorText::default(),
            });
        };
        // SAFETY: valid pointers for the call.
        let status = unsafe { f(self.instance, buf.as_ptr(), buf.len()) };
        if status == Status::OK {
            Ok(())
        } else {
            Err(HostError::Plugin {
                status,
                message: ErrorText::default(),
            })
        }
    }
}

impl Drop for PluginInstance {
    fn drop(&mut self) {
        // SAFETY: created by this vtable's `create`, destroyed exactly once.
        unsafe { (self.vt().destroy)(self.instance) };
    }
}

/// Something that owns a live plugin instance (and whatever keeps its code loaded).
pub trait PluginHandle: Send {
    /// The instance to call.
    fn instance(&mut self) -> &mut PluginInstance;
}

impl PluginHandle for PluginInstance {
    fn instance(&mut self) -> &mut PluginInstance {
        self
    }
}
