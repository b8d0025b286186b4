//! Plugin hot-swap: the loop owns the active instance (and the previous one, for revert); a
//! control-side [`SwapHandle`] creates new instances on its own thread and hands them over
//! through a fixed-size lock-free queue. The loop switches at a tick boundary, acknowledges
//! with (generation, tick), and sends instances it lets go of back to the control side, which
//! drops them there, so a library is unloaded only after the loop has let go and the loop
//! never allocates or frees.
//!
//! Three queues: control → loop requests (swap, parameters, flight commands), loop → control
//! acknowledgements (also faults and reverts), loop → control retired instances. The control
//! side turns acknowledgements into [`LogEvent`]s for an [`EventSink`].

use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex, MutexGuard, RwLock};
use std::time::{Duration, Instant};

use coflyers_abi::ErrorText;
use coflyers_abi::host::{PluginHandle, PluginInstance};
use coflyers_wire::message::MAX_DRONES;

use crate::control::api::{Drones, FlightCommand, PluginRequest};
use crate::log::PluginIdentity;
use crate::log::event::LogEvent;
use crate::rt::queue::{Receiver, Sender, channel};

/// Most parameters a plugin may declare for `set_params` through the loop.
pub const MAX_PARAMS: usize = 64;
const REQUESTS: usize = 9;
const ACKS: usize = 65;
const RETIRED: usize = 9;
const PARKED: usize = 8;

/// What the CLI provides to turn a swap request into a live instance (on the caller's
/// thread): the instance, its full parameter values (declaration order) and its name.
pub type PluginFactory = dyn Fn(&PluginRequest) -> Result<(Box<dyn PluginHandle>, Vec<f64>, String), String>
    + Send
    + Sync;

/// Receives the flight-log events the control side derives from the loop's acknowledgements.
/// Implemented by the flight-log writer.
pub trait EventSink: Send + Sync {
    /// One event (already stamped with the tick it took effect at).
    fn event(&self, event: LogEvent);
}

/// A set of drone ids below `MAX_DRONES` (fixed size, crosses the queue by value).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DroneMask([u64; MAX_DRONES / 64]);

impl DroneMask {
    /// Every id.
    pub const ALL: Self = Self([u64::MAX; MAX_DRONES / 64]);

    /// Adds `id` (ignored if out of range).
    pub fn insert(&mut self, id: u32) {
        if let Some(w) = self.0.get_mut(id as usize / 64) {
            *w |= 1 << (id % 64);
        }
    }

    /// True if `id` is in the set.
    pub fn contains(&self, id: u32) -> bool {
        self.0
            .get(id as usize / 64)
            .is_some_and(|w| w & (1 << (id % 64)) != 0)
    }
}

// Parameters travel inline: boxing them would make the loop free the box.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Request {
    Swap {
        id: u64,
        handle: Box<dyn PluginHandle>,
        handover: bool,
    },
    SetParams {
        id: u64,
        generation: u32,
        values: [f64; MAX_PARAMS],
        n: usize,
    },
    Flight {
        id: u64,
        command: FlightCommand,
        drones: DroneMask,
    },
}

/// What the loop tells the control side.
#[derive(Clone, Copy, Debug)]
pub enum LoopAck {
    /// Swap request `id` took effect at `tick` as `generation`.
    Swapped {
        id: u64,
        generation: u32,
        tick: u64,
        /// The old instance's state was handed to the new one.
        handover: bool,
    },
    /// Parameter request `id` was applied at `tick`.
    ParamsSet { id: u64, generation: u32, tick: u64 },
    /// Parameter request `id` was refused (by the plugin or because it changed).
    ParamsFailed { id: u64, message: ErrorText },
    /// Flight request `id` took effect at `tick`.
    Flight { id: u64, tick: u64 },
    /// The plugin failed at `tick` (for one drone, or for all if `None`).
    Fault {
        tick: u64,
        drone: Option<u32>,
        message: ErrorText,
    },
    /// The previous instance (`to_generation`) was put back as `generation`.
    Reverted {
        generation: u32,
        to_generation: u32,
        tick: u64,
        reason: ErrorText,
    },
}

/// The loop's side: the active instance, the previous one, and the queue ends.
pub struct PluginSlot {
    active: Box<dyn PluginHandle>,
    generation: u32,
    previous: Option<(Box<dyn PluginHandle>, u32)>,
    next_generation: u32,
    requests: Receiver<Request, REQUESTS>,
    acks: Sender<LoopAck, ACKS>,
    retired: Sender<Box<dyn PluginHandle>, RETIRED>,
    parked: [Option<Box<dyn PluginHandle>>; PARKED],
    state_buf: Box<[u8]>,
    /// Acknowledgements lost because the control side did not drain them.
    pub acks_dropped: u64,
    /// Instances dropped on the loop thread because every queue and slot was full.
    pub dropped_in_loop: u64,
}

/// Text into a fixed buffer (never allocates).
pub fn error_text(args: std::fmt::Arguments<'_>) -> ErrorText {
    let mut t = ErrorText::default();
    let _ = t.write_fmt(args);
    t
}

impl PluginSlot {
    /// The instance to step this tick.
    pub fn instance(&mut self) -> &mut PluginInstance {
        self.active.instance()
    }

    /// Generation of the active instance (1 = the initial plugin).
    pub fn generation(&self) -> u32 {
        self.generation
    }

    /// True if a previous instance is kept for revert.
    pub fn has_previous(&self) -> bool {
        self.previous.is_some()
    }

    /// Posts an acknowledgement (counted and dropped if the control side lags).
    pub fn ack(&mut self, ack: LoopAck) {
        if self.acks.send(ack).is_err() {
            self.acks_dropped += 1;
        }
    }

    fn retire(&mut self, h: Box<dyn PluginHandle>) {
        let mut h = h;
        // Parked ones first, to keep order.
        for slot in self.parked.iter_mut() {
            if let Some(p) = slot.take()
                && let Err(back) = self.retired.send(p)
            {
                *slot = Some(back);
                break;
            }
        }
        match self.retired.send(h) {
            Ok(()) => return,
            Err(back) => h = back,
        }
        for slot in self.parked.iter_mut() {
            if slot.is_none() {
                *slot = Some(h);
                return;
            }
        }
        self.dropped_in_loop += 1;
        drop(h);
    }

    /// Handles the control side's requests at a tick boundary; flight commands go to
    /// `on_flight`. Returns `TickRecord::EVENT_*` bits (swap, params, control).
    pub fn service(
        &mut self,
        tick: u64,
        on_flight: &mut dyn FnMut(FlightCommand, &DroneMask),
    ) -> u32 {
        use crate::log::record::TickRecord as R;
        let mut events = 0;
        // Retry parked instances.
        if self.parked.iter().any(Option::is_some) {
            for i in 0..PARKED {
                if let Some(p) = self.parked[i].take()
                    && let Err(back) = self.retired.send(p)
                {
                    self.parked[i] = Some(back);
                }
            }
        }
        while let Some(req) = self.requests.recv() {
            match req {
                Request::Swap {
                    id,
                    mut handle,
                    handover,
                } => {
                    let mut handed = false;
                    if handover
                        && let Ok(Some(n)) = self.active.instance().save_state(&mut self.state_buf)
                    {
                        handed = handle
                            .instance()
                            .restore_state(&self.state_buf[..n])
                            .is_ok();
                    }
                    let generation = self.next_generation;
                    self.next_generation += 1;
                    let old = std::mem::replace(&mut self.active, handle);
                    let old_generation = std::mem::replace(&mut self.generation, generation);
                    if let Some((p, _)) = self.previous.replace((old, old_generation)) {
                        self.retire(p);
                    }
                    self.ack(LoopAck::Swapped {
                        id,
                        generation,
                        tick,
                        handover: handed,
                    });
                    events |= R::EVENT_SWAP;
                }
                Request::SetParams {
                    id,
                    generation,
                    values,
                    n,
                } => {
                    let ack = if generation != self.generation {
                        LoopAck::ParamsFailed {
                            id,
                            message: error_text(format_args!(
                                "the plugin changed (generation {} is running, not {generation})",
                                self.generation
                            )),
                        }
                    } else {
                        match self
                            .active
                            .instance()
                            .set_params(&values[..n.min(MAX_PARAMS)])
                        {
                            Ok(()) => {
                                events |= R::EVENT_PARAMS;
                                LoopAck::ParamsSet {
                                    id,
                                    generation,
                                    tick,
                                }
                            }
                            Err(e) => LoopAck::ParamsFailed {
                                id,
                                message: error_text(format_args!("{e}")),
                            },
                        }
                    };
                    self.ack(ack);
                }
                Request::Flight {
                    id,
                    command,
                    drones,
                } => {
                    on_flight(command, &drones);
                    self.ack(LoopAck::Flight { id, tick });
                    events |= R::EVENT_CONTROL;
                }
            }
        }
        events
    }

    /// Puts the previous instance back after a fault (as a new generation) and retires the
    /// faulty one. Returns false if there is no previous instance.
    pub fn revert(&mut self, tick: u64, reason: &ErrorText) -> bool {
        let Some((prev, prev_generation)) = self.previous.take() else {
            return false;
        };
        let generation = self.next_generation;
        self.next_generation += 1;
        let faulty = std::mem::replace(&mut self.active, prev);
        self.generation = generation;
        self.retire(faulty);
        self.ack(LoopAck::Reverted {
            generation,
            to_generation: prev_generation,
            tick,
            reason: *reason,
        });
        true
    }
}

/// One parameter of the running plugin as the control side knows it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    pub name: String,
    pub lower: f64,
    pub upper: f64,
}

/// The control side's view of a plugin instance the loop runs (or ran).
#[derive(Clone, Debug, PartialEq)]
pub struct PluginInfo {
    pub name: String,
    pub generation: u32,
    pub params: Vec<ParamInfo>,
    pub values: Vec<f64>,
}

impl PluginInfo {
    fn of(handle: &mut dyn PluginHandle, name: String, values: Vec<f64>, generation: u32) -> Self {
        let params = handle
            .instance()
            .params()
            .iter()
            .map(|p| ParamInfo {
                // SAFETY: a checked vtable's names are 'static strings of the loaded image,
                // alive while the instance is.
                name: unsafe { p.name.as_str() }.to_string(),
                lower: p.lower,
                upper: p.upper,
            })
            .collect();
        Self {
            name,
            generation,
            params,
            values,
        }
    }
}

enum Pending {
    Swap {
        info: PluginInfo,
        plugin: String,
        identity: PluginIdentity,
    },
    Params {
        values: Vec<f64>,
    },
    Flight {
        command: FlightCommand,
        drones: Drones,
    },
}

enum Done {
    Swapped(u32),
    Ok,
    Failed(String),
}

struct ControlSide {
    requests: Sender<Request, REQUESTS>,
    acks: Receiver<LoopAck, ACKS>,
    retired: Receiver<Box<dyn PluginHandle>, RETIRED>,
    next_id: u64,
    current: PluginInfo,
    previous: Option<PluginInfo>,
    pending: HashMap<u64, Pending>,
    done: HashMap<u64, Done>,
    faults: u64,
    reverts: u64,
    dropped: u64,
}

/// The control side of the slot (Send + Sync): swaps, parameter changes and flight commands
/// are queued for the loop from here, and the loop's acknowledgements are turned into events.
pub struct SwapHandle {
    factory: Arc<PluginFactory>,
    inner: Mutex<ControlSide>,
    events: RwLock<Option<Arc<dyn EventSink>>>,
    timeout: Duration,
    max_agents: usize,
}

/// Builds the loop's slot and its control handle around the initial instance.
#[allow(clippy::too_many_arguments)]
pub fn slot_pair(
    mut initial: Box<dyn PluginHandle>,
    name: String,
    values: Vec<f64>,
    factory: Arc<PluginFactory>,
    max_agents: usize,
    handover_buffer_bytes: usize,
    timeout: Duration,
) -> (PluginSlot, SwapHandle) {
    let (req_tx, req_rx) = channel();
    let (ack_tx, ack_rx) = channel();
    let (ret_tx, ret_rx) = channel();
    let current = PluginInfo::of(initial.as_mut(), name, values, 1);
    let slot = PluginSlot {
        active: initial,
        generation: 1,
        previous: None,
        next_generation: 2,
        requests: req_rx,
        acks: ack_tx,
        retired: ret_tx,
        parked: Default::default(),
        state_buf: vec![0u8; handover_buffer_bytes].into_boxed_slice(),
        acks_dropped: 0,
        dropped_in_loop: 0,
    };
    let handle = SwapHandle {
        factory,
        inner: Mutex::new(ControlSide {
            requests: req_tx,
            acks: ack_rx,
            retired: ret_rx,
            next_id: 1,
            current,
            previous: None,
            pending: HashMap::new(),
            done: HashMap::new(),
            faults: 0,
            reverts: 0,
            dropped: 0,
        }),
        events: RwLock::new(None),
        timeout,
        max_agents,
    };
    (slot, handle)
}

impl ControlSide {
    /// Records a finished request; forgets ones nobody waited for long ago.
    fn finish(&mut self, id: u64, d: Done) {
        if self.done.len() >= 256 {
            self.done.retain(|&k, _| k + 256 > id);
        }
        self.done.insert(id, d);
    }
}

impl SwapHandle {
    fn lock(&self) -> MutexGuard<'_, ControlSide> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Sets where events go (the flight-log writer).
    pub fn set_event_sink(&self, sink: Arc<dyn EventSink>) {
        *self.events.write().unwrap_or_else(|e| e.into_inner()) = Some(sink);
    }

    fn emit(&self, e: LogEvent) {
        if let Some(s) = self
            .events
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .as_ref()
        {
            s.event(e);
        }
    }

    /// Drains the loop's acknowledgements (emitting events) and drops the instances it let
    /// go of. Call it regularly from a control thread; every other call does it too.
    pub fn pump(&self) {
        let mut events = Vec::new();
        {
            let mut c = self.lock();
            while let Some(h) = c.retired.recv() {
                drop(h);
                c.dropped += 1;
            }
            while let Some(ack) = c.acks.recv() {
                match ack {
                    LoopAck::Swapped {
                        id,
                        generation,
                        tick,
                        handover,
                    } => {
                        if let Some(Pending::Swap {
                            mut info,
                            plugin,
                            identity,
                        }) = c.pending.remove(&id)
                        {
                            info.generation = generation;
                            events.push(LogEvent::PluginSwap {
                                generation,
                                tick,
                                plugin,
                                params: info.values.clone(),
                                handover,
                                identity: Some(identity),
                            });
                            let old = std::mem::replace(&mut c.current, info);
                            c.previous = Some(old);
                        }
                        c.finish(id, Done::Swapped(generation));
                    }
                    LoopAck::ParamsSet {
                        id,
                        generation,
                        tick,
                    } => {
                        if let Some(Pending::Params { values }) = c.pending.remove(&id) {
                            events.push(LogEvent::Params {
                                generation,
                                tick,
                                values: values.clone(),
                            });
                            if c.current.generation == generation {
                                c.current.values = values;
                            }
                        }
                        c.finish(id, Done::Ok);
                    }
                    LoopAck::ParamsFailed { id, message } => {
                        c.pending.remove(&id);
                        c.finish(id, Done::Failed(message.as_str().to_string()));
                    }
                    LoopAck::Flight { id, tick } => {
                        if let Some(Pending::Flight { command, drones }) = c.pending.remove(&id) {
                            events.push(LogEvent::Control {
                                tick,
                                command,
                                drones,
                            });
                        }
                        c.finish(id, Done::Ok);
                    }
                    LoopAck::Fault {
                        tick,
                        drone,
                        message,
                    } => {
                        c.faults += 1;
                        events.push(LogEvent::Fault {
                            tick,
                            drone,
                            message: message.as_str().to_string(),
                        });
                    }
                    LoopAck::Reverted {
                        generation,
                        to_generation,
                        tick,
                        reason,
                    } => {
                        c.reverts += 1;
                        let mut back = c.previous.take().unwrap_or_else(|| PluginInfo {
                            name: format!("generation {to_generation}"),
                            generation: to_generation,
                            params: Vec::new(),
                            values: Vec::new(),
                        });
                        back.generation = generation;
                        c.current = back;
                        events.push(LogEvent::PluginRevert {
                            generation,
                            tick,
                            to_generation,
                            reason: reason.as_str().to_string(),
                        });
                    }
                }
            }
        }
        for e in events {
            self.emit(e);
        }
    }

    fn enqueue(&self, make: impl FnOnce(u64) -> (Request, Pending)) -> Result<u64, String> {
        self.pump();
        let mut c = self.lock();
        let id = c.next_id;
        c.next_id += 1;
        let (req, pending) = make(id);
        if c.requests.send(req).is_err() {
            return Err("the loop's request queue is full (is the loop running?)".into());
        }
        c.pending.insert(id, pending);
        Ok(id)
    }

    /// Waits (bounded by the control timeout) for the loop to acknowledge request `id`;
    /// returns the new generation for a swap, 0 otherwise.
    pub fn wait(&self, id: u64) -> Result<u32, String> {
        let start = Instant::now();
        loop {
            self.pump();
            if let Some(d) = self.lock().done.remove(&id) {
                return match d {
                    Done::Swapped(g) => Ok(g),
                    Done::Ok => Ok(0),
                    Done::Failed(m) => Err(m),
                };
            }
            if start.elapsed() > self.timeout {
                return Err(format!(
                    "the loop did not acknowledge within {:.1} s (is it running?)",
                    self.timeout.as_secs_f64()
                ));
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }

    /// Creates the requested instance on this thread and queues it for the loop; returns the
    /// request id to [`SwapHandle::wait`] for.
    pub fn request_swap(&self, request: &PluginRequest) -> Result<u64, String> {
        let (mut handle, values, name) = (self.factory)(request)?;
        let capacity = handle.instance().capacity().max_agents;
        if capacity < self.max_agents {
            return Err(format!(
                "plugin `{name}` was created for {capacity} agents, the commander flies {}",
                self.max_agents
            ));
        }
        let info = PluginInfo::of(handle.as_mut(), name, values, 0);
        if info.values.len() != info.params.len() {
            return Err(format!(
                "plugin `{}`: {} parameter values for {} declared parameters",
                info.name,
                info.values.len(),
                info.params.len()
            ));
        }
        let plugin = request.plugin.clone();
        let identity = PluginIdentity::of(&plugin, handle.instance())?;
        let handover = request.handover;
        self.enqueue(move |id| {
            (
                Request::Swap {
                    id,
                    handle,
                    handover,
                },
                Pending::Swap {
                    info,
                    plugin,
                    identity,
                },
            )
        })
    }

    /// Swaps in a new instance and waits for the loop to take it; returns its generation.
    pub fn swap(&self, request: &PluginRequest) -> Result<u32, String> {
        let id = self.request_swap(request)?;
        self.wait(id)
    }

    /// Queues named parameter values for the running plugin (the others keep their values).
    pub fn request_set_params(&self, params: &[(String, f64)]) -> Result<u64, String> {
        self.pump();
        let (generation, values) = {
            let c = self.lock();
            let cur = &c.current;
            let mut values = cur.values.clone();
            for (name, v) in params {
                let Some(i) = cur.params.iter().position(|p| &p.name == name) else {
                    let names: Vec<&str> = cur.params.iter().map(|p| p.name.as_str()).collect();
                    return Err(format!(
                        "plugin `{}` has no parameter `{name}` (it has: {})",
                        cur.name,
                        names.join(", ")
                    ));
                };
                let p = &cur.params[i];
                if !(v.is_finite() && *v >= p.lower && *v <= p.upper) {
                    return Err(format!(
                        "parameter `{name}` = {v} is outside [{}, {}]",
                        p.lower, p.upper
                    ));
                }
                values[i] = *v;
            }
            if values.len() > MAX_PARAMS {
                return Err(format!(
                    "plugin `{}` declares {} parameters, the loop carries at most {MAX_PARAMS}",
                    cur.name,
                    values.len()
                ));
            }
            (cur.generation, values)
        };
        let mut fixed = [0.0; MAX_PARAMS];
        fixed[..values.len()].copy_from_slice(&values);
        let n = values.len();
        self.enqueue(move |id| {
            (
                Request::SetParams {
                    id,
                    generation,
                    values: fixed,
                    n,
                },
                Pending::Params { values },
            )
        })
    }

    /// Sets named parameters and waits for the loop to apply them.
    pub fn set_params(&self, params: &[(String, f64)]) -> Result<(), String> {
        let id = self.request_set_params(params)?;
        self.wait(id).map(|_| ())
    }

    /// Queues a flight command for the drones in `mask` (`drones` is what the log records).
    pub fn request_flight(
        &self,
        command: FlightCommand,
        drones: &Drones,
        mask: DroneMask,
    ) -> Result<u64, String> {
        let drones = drones.clone();
        self.enqueue(move |id| {
            (
                Request::Flight {
                    id,
                    command,
                    drones: mask,
                },
                Pending::Flight { command, drones },
            )
        })
    }

    /// How long a control call waits for the loop.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// The running plugin as far as the control side knows (after the last pump).
    pub fn current(&self) -> PluginInfo {
        self.pump();
        self.lock().current.clone()
    }

    /// The instance kept for revert, if any.
    pub fn previous(&self) -> Option<PluginInfo> {
        self.lock().previous.clone()
    }

    /// Instances the loop let go of and this side dropped.
    pub fn dropped_instances(&self) -> u64 {
        self.lock().dropped
    }

    /// Faults and reverts the loop has reported.
    pub fn faults_and_reverts(&self) -> (u64, u64) {
        let c = self.lock();
        (c.faults, c.reverts)
    }
}
