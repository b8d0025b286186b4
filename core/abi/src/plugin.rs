//! The safe side of the boundary: a plugin implements [`SwarmAlgorithm`] and [`export_plugin!`]
//! generates the C entry point. The shims that catch panics need `std` (feature `std`, which
//! every plugin crate enables).

use crate::command::UpperCommand;
use crate::env::{
    ArenaView, EnvironmentView, Face, LidarView, ObstacleView, ShillAgent, TerrainView,
};
use crate::observation::AgentObservation;
use crate::params::ParamSpec;
use crate::random::RandomSource;
use crate::vtable::{Status, StepInput};

/// Fixed capacities the host guarantees at `create`, so `step` never needs to allocate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Capacity {
    pub max_agents: usize,
    pub max_shills: usize,
}

/// An error reported by a plugin, with the status it maps to. Messages are static strings, so
/// reporting an error never allocates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepError {
    pub status: Status,
    pub message: &'static str,
}

impl StepError {
    /// A plain error with a message.
    pub const fn msg(message: &'static str) -> Self {
        Self {
            status: Status::ERROR,
            message,
        }
    }

    /// The host passed unusable input.
    pub const fn invalid_input(message: &'static str) -> Self {
        Self {
            status: Status::INVALID_INPUT,
            message,
        }
    }

    /// The optional operation is not implemented.
    pub const fn unsupported() -> Self {
        Self {
            status: Status::UNSUPPORTED,
            message: "operation not supported",
        }
    }
}

/// Safe view of an elevation map.
#[derive(Clone, Copy, Debug)]
pub struct Terrain<'a> {
    /// Row-major heights (row follows +y, column +x), metres.
    pub heights_m: &'a [f64],
    pub rows: usize,
    pub cols: usize,
    pub origin_m: [f64; 3],
    pub cell_m: [f64; 3],
}

impl Terrain<'_> {
    /// Height of cell (row, col), 0-based.
    #[inline]
    pub fn height_m(&self, row: usize, col: usize) -> f64 {
        self.heights_m[row * self.cols + col]
    }
}

/// Safe view of the environment.
#[derive(Clone, Copy, Debug)]
pub struct Env<'a> {
    pub arena: ArenaView,
    pub shills: &'a [ShillAgent],
    pub obstacles: &'a [ObstacleView],
    pub faces: &'a [Face],
    pub terrain: Option<Terrain<'a>>,
}

/// Safe view of the lidar ranges.
#[derive(Clone, Copy, Debug)]
pub struct Lidar<'a> {
    pub n_azimuth: usize,
    pub n_elevation: usize,
    pub ranges_m: &'a [f64],
    pub azimuth_rad: &'a [f64],
    pub elevation_rad: &'a [f64],
}

impl Lidar<'_> {
    /// Ranges of agent `i`: `n_elevation` rows of `n_azimuth` values.
    pub fn agent(&self, i: usize) -> &[f64] {
        let n = self.n_azimuth * self.n_elevation;
        &self.ranges_m[i * n..(i + 1) * n]
    }
}

/// Whom each agent hears this tick (see [`crate::ObserverView`]).
#[derive(Clone, Copy, Debug)]
pub struct Heard<'a> {
    /// `n + 1` non-decreasing offsets into `ids`.
    pub offsets: &'a [u32],
    /// Ascending agent indices per observer.
    pub ids: &'a [u32],
}

impl Heard<'_> {
    /// The agents observer `i` hears, ascending (empty for an out-of-range `i`).
    pub fn of(&self, i: usize) -> &[u32] {
        match (self.offsets.get(i), self.offsets.get(i + 1)) {
            (Some(&a), Some(&b)) => self.ids.get(a as usize..b as usize).unwrap_or(&[]),
            _ => &[],
        }
    }
}

/// Safe view of one tick's input.
///
/// Row `j` of `agents` is what the others know of agent `j`. With a realistic unit model on
/// the host, agent `i` knows itself better ([`Input::own`]) and hears only some of the others
/// ([`Input::hears`]); a plugin that reads its own state through `own` and skips the pairs
/// `hears` refuses gets the degraded view, and behaves as before where the host has none.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    pub time_s: f64,
    pub dt_s: f64,
    pub agents: &'a [AgentObservation],
    /// Each agent's own measured state (empty: the `agents` rows).
    pub own: &'a [AgentObservation],
    /// Whom each agent hears (`None`: everyone hears everyone).
    pub heard: Option<Heard<'a>>,
    pub env: Env<'a>,
    pub lidar: Option<Lidar<'a>>,
}

impl Input<'_> {
    /// What agent `i` knows of itself.
    #[inline]
    pub fn own(&self, i: usize) -> &AgentObservation {
        self.own.get(i).unwrap_or(&self.agents[i])
    }

    /// True if agent `i` receives agent `j`'s state this tick (`j != i`).
    #[inline]
    pub fn hears(&self, i: usize, j: usize) -> bool {
        match &self.heard {
            None => true,
            Some(h) => h.of(i).binary_search(&(j as u32)).is_ok(),
        }
    }
}

unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> &'a [T] {
    if ptr.is_null() || n == 0 {
        &[]
    } else {
        // SAFETY: the host guarantees `n` valid elements for the call's duration.
        unsafe { core::slice::from_raw_parts(ptr, n) }
    }
}

impl<'a> Env<'a> {
    /// Borrows a C environment view.
    ///
    /// # Safety
    /// Every pointer in `env` must be valid for its stated length during `'a`.
    pub unsafe fn from_raw(env: &'a EnvironmentView) -> Self {
        // SAFETY: forwarded to the caller.
        unsafe {
            let terrain = if env.has_terrain != 0 {
                let t: &TerrainView = &env.terrain;
                Some(Terrain {
                    heights_m: slice(t.heights_m, t.rows as usize * t.cols as usize),
                    rows: t.rows as usize,
                    cols: t.cols as usize,
                    origin_m: t.origin_m,
                    cell_m: t.cell_m,
                })
            } else {
                None
            };
            Self {
                arena: env.arena,
                shills: slice(env.shills, env.n_shills as usize),
                obstacles: slice(env.obstacles, env.n_obstacles as usize),
                faces: slice(env.faces, env.n_faces as usize),
                terrain,
            }
        }
    }
}

impl<'a> Input<'a> {
    /// Borrows a C step input.
    ///
    /// # Safety
    /// Every pointer in `input` (and in its environment) must be valid during `'a`.
    pub unsafe fn from_raw(input: &'a StepInput) -> Self {
        // SAFETY: forwarded to the caller.
        unsafe {
            let n = input.n_agents as usize;
            let env = if input.env.is_null() {
                Env {
                    arena: ArenaView::default(),
                    shills: &[],
                    obstacles: &[],
                    faces: &[],
                    terrain: None,
                }
            } else {
                Env::from_raw(&*input.env)
            };
            let lidar = if input.has_lidar != 0 {
                let l: &LidarView = &input.lidar;
                let (na, ne) = (l.n_azimuth as usize, l.n_elevation as usize);
                Some(Lidar {
                    n_azimuth: na,
                    n_elevation: ne,
                    ranges_m: slice(l.ranges_m, n * na * ne),
                    azimuth_rad: slice(l.azimuth_rad, na),
                    elevation_rad: slice(l.elevation_rad, ne),
                })
            } else {
                None
            };
            let view = &input.view;
            let heard = if view.heard_offsets.is_null() {
                None
            } else {
                let offsets = slice(view.heard_offsets, n + 1);
                let total = offsets.last().map_or(0, |&t| t as usize);
                Some(Heard {
                    offsets,
                    ids: slice(view.heard, total),
                })
            };
            Self {
                time_s: input.time_s,
                dt_s: input.dt_s,
                agents: slice::<AgentObservation>(input.agents, n),
                own: slice::<AgentObservation>(view.own, n),
                heard,
                env,
                lidar,
            }
        }
    }
}

/// A swarm algorithm, written once and run by the simulator and the commander alike.
///
/// `step` must not allocate: size every buffer in `create` from [`Capacity`].
/// No `thread_local!` with a destructor (it pins the library in memory after unload).
pub trait SwarmAlgorithm: Sized + 'static {
    /// Short identifier used in configs (`swarm.<NAME>.<param>`).
    const NAME: &'static str;
    const VERSION: &'static str;
    const DESCRIPTION: &'static str;
    /// Declared parameters; `create` receives values in this order.
    const PARAMS: &'static [ParamSpec];

    /// Builds an instance from parameter values (already checked against `PARAMS` bounds).
    fn create(params: &[f64], capacity: Capacity) -> Result<Self, StepError>;

    /// Computes one command per agent (`out.len() == input.agents.len()`).
    fn step(
        &mut self,
        input: &Input<'_>,
        random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError>;

    /// Replaces the parameters of a live instance.
    fn set_params(&mut self, _params: &[f64]) -> Result<(), StepError> {
        Err(StepError::unsupported())
    }

    /// Writes internal state for hand-over; returns the bytes used, or `None` if stateless.
    fn save_state(&self, _buf: &mut [u8]) -> Result<Option<usize>, StepError> {
        Ok(None)
    }

    /// Restores state written by [`SwarmAlgorithm::save_state`].
    fn restore_state(&mut self, _buf: &[u8]) -> Result<(), StepError> {
        Err(StepError::unsupported())
    }
}

#[cfg(feature = "std")]
pub mod shims {
    //! Generic `extern "C"` shims; every call is wrapped in `catch_unwind`.
    extern crate std;

    use core::ffi::c_void;
    use std::boxed::Box;
    use std::panic::{AssertUnwindSafe, catch_unwind};

    use super::{Capacity, Input, StepError, SwarmAlgorithm};
    use crate::layout::LAYOUT_HASH;
    use crate::text::{ErrorText, StrRef};
    use crate::vtable::{ABI_VERSION, CreateInfo, PluginVTable, Status, StepInput, StepOutput};

    fn report(error: *mut ErrorText, e: &StepError) -> Status {
        if !error.is_null() {
            // SAFETY: host-owned buffer valid for the call.
            unsafe { (*error).set(e.message) };
        }
        e.status
    }

    fn panicked(error: *mut ErrorText, what: &'static str) -> Status {
        report(error, &StepError::msg(what));
        Status::PANIC
    }

    unsafe fn params<'a>(ptr: *const f64, n: u32) -> &'a [f64] {
        if ptr.is_null() || n == 0 {
            &[]
        } else {
            // SAFETY: the host passes n valid values.
            unsafe { core::slice::from_raw_parts(ptr, n as usize) }
        }
    }

    /// `create` shim.
    ///
    /// # Safety
    /// Called only by hosts through the vtable, with the pointers the ABI documents.
    pub unsafe extern "C" fn create<T: SwarmAlgorithm>(
        info: *const CreateInfo,
        out: *mut *mut c_void,
        error: *mut ErrorText,
    ) -> Status {
        if info.is_null() || out.is_null() {
            return report(error, &StepError::invalid_input("null create arguments"));
        }
        // SAFETY: checked non-null; the host keeps it valid for the call.
        let info = unsafe { &*info };
        if info.n_params as usize != T::PARAMS.len() {
            return report(
                error,
                &StepError::invalid_input("wrong number of parameters"),
            );
        }
        // SAFETY: as above.
        let values = unsafe { params(info.params, info.n_params) };
        let cap = Capacity {
            max_agents: info.max_agents as usize,
            max_shills: info.max_shills as usize,
        };
        match catch_unwind(|| T::create(values, cap)) {
            Ok(Ok(inst)) => {
                // SAFETY: out is non-null.
                unsafe { *out = Box::into_raw(Box::new(inst)) as *mut c_void };
                Status::OK
            }
            Ok(Err(e)) => report(error, &e),
            Err(_) => panicked(error, "plugin panicked in create"),
        }
    }

    /// `step` shim.
    ///
    /// # Safety
    /// Called only by hosts through the vtable, with the pointers the ABI documents.
    pub unsafe extern "C" fn step<T: SwarmAlgorithm>(
        inst: *mut c_void,
        input: *const StepInput,
        output: *mut StepOutput,
    ) -> Status {
        if inst.is_null() || input.is_null() || output.is_null() {
            return Status::INVALID_INPUT;
        }
        // SAFETY: the host passes valid, exclusive pointers for the call's duration.
        let (alg, raw, out) = unsafe { (&mut *(inst as *mut T), &*input, &mut *output) };
        if out.n_agents != raw.n_agents || (raw.n_agents > 0 && out.commands.is_null()) {
            out.error
                .set("output buffer does not match the agent count");
            return Status::INVALID_INPUT;
        }
        let mut random = raw.random;
        let result = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: pointers valid for the call (host contract).
            let view = unsafe { Input::from_raw(raw) };
            let cmds = if raw.n_agents == 0 {
                &mut [][..]
            } else {
                // SAFETY: n_agents host-owned commands.
                unsafe { core::slice::from_raw_parts_mut(out.commands, out.n_agents as usize) }
            };
            alg.step(&view, &mut random, cmds)
        }));
        match result {
            Ok(Ok(())) => Status::OK,
            Ok(Err(e)) => report(&mut out.error, &e),
            Err(_) => panicked(&mut out.error, "plugin panicked in step"),
        }
    }

    /// `destroy` shim.
    ///
    /// # Safety
    /// Called only by hosts through the vtable, with the pointers the ABI documents.
    pub unsafe extern "C" fn destroy<T: SwarmAlgorithm>(inst: *mut c_void) {
        if !inst.is_null() {
            // SAFETY: created by `create::<T>` via Box::into_raw.
            let boxed = unsafe { Box::from_raw(inst as *mut T) };
            let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
        }
    }

    /// `set_params` shim.
    ///
    /// # Safety
    /// Called only by hosts through the vtable, with the pointers the ABI documents.
    pub unsafe extern "C" fn set_params<T: SwarmAlgorithm>(
        inst: *mut c_void,
        p: *const f64,
        n: u32,
        error: *mut ErrorText,
    ) -> Status {
        if inst.is_null() {
            return Status::INVALID_INPUT;
        }
        if n as usize != T::PARAMS.len() {
            return report(
                error,
                &StepError::invalid_input("wrong number of parameters"),
            );
        }
        // SAFETY: host contract.
        let (alg, values) = unsafe { (&mut *(inst as *mut T), params(p, n)) };
        match catch_unwind(AssertUnwindSafe(|| alg.set_params(values))) {
            Ok(Ok(())) => Status::OK,
            Ok(Err(e)) => report(error, &e),
            Err(_) => panicked(error, "plugin panicked in set_params"),
        }
    }

    /// `save_state` shim.
    ///
    /// # Safety
    /// Called only by hosts through the vtable, with the pointers the ABI documents.
    pub unsafe extern "C" fn save_state<T: SwarmAlgorithm>(
        inst: *mut c_void,
        buf: *mut u8,
        cap: usize,
        len: *mut usize,
    ) -> Status {
        if inst.is_null() || len.is_null() || (buf.is_null() && cap > 0) {
            return Status::INVALID_INPUT;
        }
        // SAFETY: host contract.
        let alg = unsafe { &*(inst as *const T) };
        let bytes = if cap == 0 {
            &mut [][..]
        } else {
            // SAFETY: host-owned buffer of `cap` bytes.
            unsafe { core::slice::from_raw_parts_mut(buf, cap) }
        };
        match catch_unwind(AssertUnwindSafe(|| alg.save_state(bytes))) {
            Ok(Ok(Some(n))) => {
                // SAFETY: non-null.
                unsafe { *len = n };
                Status::OK
            }
            Ok(Ok(None)) => Status::UNSUPPORTED,
            Ok(Err(e)) => e.status,
            Err(_) => Status::PANIC,
        }
    }

    /// `restore_state` shim.
    ///
    /// # Safety
    /// Called only by hosts through the vtable, with the pointers the ABI documents.
    pub unsafe extern "C" fn restore_state<T: SwarmAlgorithm>(
        inst: *mut c_void,
        buf: *const u8,
        len: usize,
    ) -> Status {
        if inst.is_null() || (buf.is_null() && len > 0) {
            return Status::INVALID_INPUT;
        }
        // SAFETY: host contract.
        let alg = unsafe { &mut *(inst as *mut T) };
        let bytes = if len == 0 {
            &[][..]
        } else {
            unsafe { core::slice::from_raw_parts(buf, len) }
        };
        match catch_unwind(AssertUnwindSafe(|| alg.restore_state(bytes))) {
            Ok(Ok(())) => Status::OK,
            Ok(Err(e)) => e.status,
            Err(_) => Status::PANIC,
        }
    }

    /// The vtable of `T`; `export_plugin!` puts it in a `static`.
    pub const fn vtable<T: SwarmAlgorithm>() -> PluginVTable {
        PluginVTable {
            abi_version: ABI_VERSION,
            vtable_size: core::mem::size_of::<PluginVTable>() as u32,
            layout_hash: LAYOUT_HASH,
            name: StrRef::new(T::NAME),
            version: StrRef::new(T::VERSION),
            description: StrRef::new(T::DESCRIPTION),
            params: T::PARAMS.as_ptr(),
            n_params: T::PARAMS.len() as u32,
            _reserved: 0,
            create: create::<T>,
            step: step::<T>,
            destroy: destroy::<T>,
            set_params: Some(set_params::<T>),
            save_state: Some(save_state::<T>),
            restore_state: Some(restore_state::<T>),
        }
    }
}

/// Exports a [`SwarmAlgorithm`] as a plugin.
///
/// Generates `pub static VTABLE`, `pub fn vtable()` for static linking, and the C entry symbol
/// `coflyers_plugin_entry_v1_<crate name>` that hosts find in a `cdylib` (the crate name keeps
/// several plugins linkable into one binary). The crate must enable the `std` feature of
/// `coflyers-abi`.
#[macro_export]
macro_rules! export_plugin {
    ($ty:ty) => {
        /// This plugin's function table.
        pub static VTABLE: $crate::PluginVTable = $crate::plugin::shims::vtable::<$ty>();

        /// This plugin's function table, for hosts that link it statically.
        pub fn vtable() -> &'static $crate::PluginVTable {
            &VTABLE
        }

        /// The C entry point found by dynamic hosts.
        #[unsafe(export_name = concat!("coflyers_plugin_entry_v1_", env!("CARGO_CRATE_NAME")))]
        pub extern "C" fn coflyers_plugin_entry() -> *const $crate::PluginVTable {
            &VTABLE
        }
    };
}
