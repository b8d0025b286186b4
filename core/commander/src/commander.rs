//! The commander's loop: poll the fleet links, run the plugin, apply the flight modes and the
//! safety filter, send the commands, log the tick. [`Commander::tick`] is the whole
//! allocation-free body (callable from a test thread); [`Commander::run`] sets up real-time
//! scheduling and calls it at the configured rate. [`CommanderControl`] is the handle the
//! control plane uses (it implements [`ControlApi`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use coflyers_abi::host::PluginHandle;
use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, EnvironmentView, ErrorText, Face, ObstacleView,
    RandomSource, ShillAgent, TerrainView, UpperCommand,
};
use coflyers_wire::link::{CommanderLink, LinkStats, PeerStatus};
use coflyers_wire::message::{DroneCommand, DroneState, MAX_DRONES, MAX_FLEET_DRONES};

use crate::config::{CommanderConfig, ConfigError, InitialMode};
use crate::control::api::{
    ControlApi, DroneStatus, Drones, FleetStatus, FlightCommand, PluginRequest, Status,
};
use crate::log::record::TickRecord;
use crate::modes::{
    CommandFault, DroneMode, Mission, Mode, ModeSettings, Setpoint, plugin_setpoint,
};
use crate::poses::{PoseHealth, PoseTable};
use crate::random::PluginRandom;
use crate::rt::hist::{Histogram, Summary};
use crate::rt::{PeriodicTimer, RtError, RtReport, TickTime};
use crate::safety::{DroneView, SafetyFilter, SafetyLimits};
use crate::slot::{DroneMask, LoopAck, PluginSlot, SwapHandle, error_text, slot_pair};

pub use crate::slot::{EventSink, PluginFactory};

/// Set in a [`TickRecord`] row's `observation.flags` when the drone was left out of the plugin
/// input that tick (no pose yet, or lost); replay skips such rows.
pub const OBS_EXCLUDED: u32 = 1 << 31;

/// Where the loop puts one [`TickRecord`] per tick (the flight log's lock-free ring).
///
/// `record` calls `fill` on a record slot (whose rows beyond `n_drones` may hold old data) and
/// returns true, or returns false at once if the ring is full; it must never block or
/// allocate. The loop counts the drops.
pub trait TickSink: Send {
    /// Fills and publishes one record, or returns false if there is no room.
    fn record(&mut self, fill: &mut dyn FnMut(&mut TickRecord)) -> bool;
}

/// A sink that fills one scratch record and keeps nothing (tests, benches).
pub struct NullSink {
    scratch: Box<TickRecord>,
    /// Records filled.
    pub records: u64,
}

impl Default for NullSink {
    fn default() -> Self {
        Self::new()
    }
}

impl NullSink {
    /// A sink with its scratch record allocated.
    pub fn new() -> Self {
        let scratch = Box::new(blank_record());
        Self {
            scratch,
            records: 0,
        }
    }

    /// The last record filled.
    pub fn last(&self) -> &TickRecord {
        &self.scratch
    }
}

/// An all-zero record.
pub fn blank_record() -> TickRecord {
    TickRecord {
        tick: 0,
        time_s: 0.0,
        dt_s: 0.0,
        stamp_ns: 0,
        lateness_ns: 0,
        duration_ns: 0,
        plugin_generation: 0,
        events: 0,
        rng_draws: 0,
        n_drones: 0,
        plugin_ran: 0,
        drones: [Default::default(); MAX_DRONES],
    }
}

impl TickSink for NullSink {
    fn record(&mut self, fill: &mut dyn FnMut(&mut TickRecord)) -> bool {
        fill(&mut self.scratch);
        self.records += 1;
        true
    }
}

/// Why the commander could not be built or run.
#[derive(Debug, thiserror::Error)]
pub enum CommanderError {
    /// A config field is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A fleet names an id at or above `MAX_DRONES`.
    #[error("fleet `{fleet}`: drone id {drone} is not below MAX_DRONES ({max})", max = MAX_DRONES)]
    DroneOutOfRange { fleet: String, drone: u32 },
    /// Two fleets claim the same drone.
    #[error("drone {drone} is listed by fleet `{first}` and by fleet `{second}`")]
    DuplicateDrone {
        drone: u32,
        first: String,
        second: String,
    },
    /// A fleet is larger than one link carries.
    #[error("fleet `{fleet}` lists {count} drones; a link carries at most {max}", max = MAX_FLEET_DRONES)]
    FleetTooLarge { fleet: String, count: usize },
    /// Nothing to fly.
    #[error("no drones to fly: every fleet is empty")]
    NoDrones,
    /// The initial plugin instance was created for too few agents or shills.
    #[error(
        "plugin `{name}` was created for {capacity} agents and {shills} shills; the commander needs {agents} and {needed_shills}"
    )]
    PluginCapacity {
        name: String,
        capacity: usize,
        shills: usize,
        agents: usize,
        needed_shills: usize,
    },
    /// The initial parameter values do not match the plugin's declaration.
    #[error("plugin `{name}`: {given} parameter values for {declared} declared parameters")]
    PluginParams {
        name: String,
        given: usize,
        declared: usize,
    },
    /// The map's buffers are inconsistent.
    #[error("environment: {0}")]
    Environment(String),
    /// Real-time setup failed under the `require` policy.
    #[error(transparent)]
    Realtime(#[from] RtError),
}

/// One fleet: a name, its drones' global ids, and the link to its bridge.
pub struct FleetLink {
    pub name: String,
    pub drones: Vec<u32>,
    pub link: Box<dyn CommanderLink>,
}

struct TerrainBuf {
    heights_m: Vec<f64>,
    rows: u32,
    cols: u32,
    origin_m: [f64; 3],
    cell_m: [f64; 3],
}

/// The map the plugin sees: arena, shill agents, obstacles with their faces, terrain. Owns the
/// buffers its [`EnvironmentView`] points into (filled by the CLI from a scenario's map).
pub struct Environment {
    arena: ArenaView,
    shills: Vec<ShillAgent>,
    obstacles: Vec<ObstacleView>,
    faces: Vec<Face>,
    terrain: Option<TerrainBuf>,
}

impl Environment {
    /// Only an arena.
    pub fn new(arena: ArenaView) -> Self {
        Self {
            arena,
            shills: Vec::new(),
            obstacles: Vec::new(),
            faces: Vec::new(),
            terrain: None,
        }
    }

    /// No arena, nothing (no geofence from it).
    pub fn empty() -> Self {
        Self::new(ArenaView::default())
    }

    /// Adds shill agents.
    pub fn with_shills(mut self, shills: Vec<ShillAgent>) -> Self {
        self.shills = shills;
        self
    }

    /// Adds obstacles and the faces they index (`first_face .. first_face + face_count`).
    pub fn with_obstacles(
        mut self,
        obstacles: Vec<ObstacleView>,
        faces: Vec<Face>,
    ) -> Result<Self, CommanderError> {
        for (i, o) in obstacles.iter().enumerate() {
            let end = o.first_face as usize + o.face_count as usize;
            if end > faces.len() {
                return Err(CommanderError::Environment(format!(
                    "obstacle {i} (id {}) indexes faces up to {end}, only {} given",
                    o.id,
                    faces.len()
                )));
            }
        }
        self.obstacles = obstacles;
        self.faces = faces;
        Ok(self)
    }

    /// Adds a row-major elevation map of `rows × cols` heights.
    pub fn with_terrain(
        mut self,
        heights_m: Vec<f64>,
        rows: u32,
        cols: u32,
        origin_m: [f64; 3],
        cell_m: [f64; 3],
    ) -> Result<Self, CommanderError> {
        if heights_m.len() != rows as usize * cols as usize {
            return Err(CommanderError::Environment(format!(
                "terrain has {} heights for {rows} x {cols} cells",
                heights_m.len()
            )));
        }
        self.terrain = Some(TerrainBuf {
            heights_m,
            rows,
            cols,
            origin_m,
            cell_m,
        });
        Ok(self)
    }

    /// The arena.
    pub fn arena(&self) -> &ArenaView {
        &self.arena
    }

    /// The arena as a box, if it has volume on every axis.
    pub fn arena_box(&self) -> Option<([f64; 3], [f64; 3])> {
        let a = &self.arena;
        (0..3)
            .all(|k| a.max_m[k] > a.min_m[k] && a.min_m[k].is_finite() && a.max_m[k].is_finite())
            .then_some((a.min_m, a.max_m))
    }

    /// Number of shill agents.
    pub fn n_shills(&self) -> usize {
        self.shills.len()
    }

    /// The C view for one `step` call (valid while `self` is borrowed).
    pub fn view(&self) -> EnvironmentView {
        let (has_terrain, terrain) = match &self.terrain {
            Some(t) => (
                1,
                TerrainView {
                    heights_m: t.heights_m.as_ptr(),
                    rows: t.rows,
                    cols: t.cols,
                    origin_m: t.origin_m,
                    cell_m: t.cell_m,
                },
            ),
            None => (
                0,
                TerrainView {
                    heights_m: std::ptr::null(),
                    rows: 0,
                    cols: 0,
                    origin_m: [0.0; 3],
                    cell_m: [0.0; 3],
                },
            ),
        };
        EnvironmentView {
            arena: self.arena,
            shills: self.shills.as_ptr(),
            n_shills: self.shills.len() as u32,
            n_obstacles: self.obstacles.len() as u32,
            obstacles: self.obstacles.as_ptr(),
            faces: self.faces.as_ptr(),
            n_faces: self.faces.len() as u32,
            has_terrain,
            terrain,
        }
    }
}

/// The capacities a plugin instance needs for these fleets and this map.
pub fn plugin_capacity(fleets: &[FleetLink], env: &Environment) -> Capacity {
    Capacity {
        max_agents: fleets.iter().map(|f| f.drones.len()).sum(),
        max_shills: env.n_shills(),
    }
}

/// What one tick did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickOutcome {
    /// The tick's number.
    pub tick: u64,
    /// `TickRecord::EVENT_*` bits.
    pub events: u32,
    /// The plugin was stepped.
    pub plugin_ran: bool,
    /// The control plane asked the loop to stop.
    pub stop: bool,
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RunReport {
    pub ticks: u64,
    pub overruns: u64,
    /// Deadlines skipped after overruns.
    pub missed_periods: u64,
    pub lateness: Summary,
    pub tick_duration: Summary,
    pub realtime: RtReport,
    /// Ticks at which the plugin faulted.
    pub faults: u64,
    pub reverts: u64,
    /// Tick records the log ring had no room for.
    pub records_dropped: u64,
    /// Failed link calls (send / poll / heartbeat).
    pub link_errors: u64,
}

/// Loop counters.
#[derive(Clone, Debug, Default)]
pub struct LoopStats {
    pub ticks: u64,
    pub overruns: u64,
    pub missed_periods: u64,
    pub lateness: Histogram,
    pub tick_duration: Histogram,
    pub faults: u64,
    pub reverts: u64,
    pub records_dropped: u64,
    pub link_errors: u64,
    /// States naming a drone that is not in the fleet they came from.
    pub foreign_states: u64,
}

/// One drone in a [`Snapshot`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DroneSnap {
    pub id: u32,
    pub mode: Mode,
    /// NaN if no pose has arrived.
    pub pose_age_s: f64,
    pub lost: bool,
    pub position_m: [f64; 3],
    pub battery_frac: f64,
    /// `DroneState::flags` of the newest state (0 before any).
    pub bridge_flags: u32,
    /// Ticks at which the pose was stale or lost.
    pub stale_ticks: u64,
    /// Largest pose age seen while a pose was known, s.
    pub max_age_s: f64,
    /// States refused before the plugin (`PoseTable::rejected`).
    pub rejected_states: u64,
}

/// One fleet link in a [`Snapshot`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FleetSnap {
    pub stats: LinkStats,
    pub peer: PeerStatus,
}

/// What the loop publishes for the control plane every `status_every_ticks` (copied in place
/// under a `try_lock`, so the loop never waits).
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub tick: u64,
    pub overruns: u64,
    pub lateness: Histogram,
    pub tick_duration: Histogram,
    pub generation: u32,
    pub faults: u64,
    pub reverts: u64,
    pub records_dropped: u64,
    pub drones: Vec<DroneSnap>,
    pub fleets: Vec<FleetSnap>,
}

struct FleetRt {
    link: Box<dyn CommanderLink>,
    rows: Vec<usize>,
    commands: Vec<DroneCommand>,
    peer: PeerStatus,
}

/// The control plane's handle on a commander (Send + Sync; implements [`ControlApi`]).
pub struct CommanderControl {
    swap: SwapHandle,
    snapshot: Mutex<Snapshot>,
    shutdown: AtomicBool,
    realtime: AtomicBool,
    rate_hz: f64,
    drone_ids: Vec<u32>,
    row_fleet: Vec<usize>,
    fleet_names: Vec<String>,
    link_names: Vec<String>,
}

impl CommanderControl {
    /// The hot-swap handle.
    pub fn swap_handle(&self) -> &SwapHandle {
        &self.swap
    }

    /// Sets where plugin / parameter / control / fault events go (the flight-log writer).
    pub fn set_event_sink(&self, sink: Arc<dyn EventSink>) {
        self.swap.set_event_sink(sink);
    }

    /// Drains the loop's acknowledgements and drops instances it let go of.
    pub fn pump(&self) {
        self.swap.pump();
    }

    /// True once [`ControlApi::shutdown`] was called.
    pub fn shutdown_requested(&self) -> bool {
        self.shutdown.load(Ordering::Acquire)
    }

    /// A copy of the newest snapshot.
    pub fn snapshot(&self) -> Snapshot {
        self.snapshot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// The drones this commander flies, in id order.
    pub fn drone_ids(&self) -> &[u32] {
        &self.drone_ids
    }

    fn mask(&self, drones: &Drones) -> Result<DroneMask, String> {
        match drones {
            Drones::All => Ok(DroneMask::ALL),
            Drones::Ids(ids) => {
                let mut m = DroneMask::default();
                for &id in ids {
                    if self.drone_ids.binary_search(&id).is_err() {
                        return Err(format!(
                            "drone {id} is not flown by this commander (it flies {:?})",
                            self.drone_ids
                        ));
                    }
                    m.insert(id);
                }
                Ok(m)
            }
        }
    }

    /// Queues a flight command without waiting; returns the request id for
    /// [`SwapHandle::wait`].
    pub fn request_flight(&self, command: FlightCommand, drones: &Drones) -> Result<u64, String> {
        let mask = self.mask(drones)?;
        self.swap.request_flight(command, drones, mask)
    }
}

fn peer_name(p: PeerStatus) -> &'static str {
    match p {
        PeerStatus::Waiting => "waiting",
        PeerStatus::Alive => "alive",
        PeerStatus::Lost => "lost",
    }
}

impl ControlApi for CommanderControl {
    fn status(&self) -> Status {
        let plugin = self.swap.current();
        let s = self.snapshot();
        let (lat, dur) = (s.lateness.summary(), s.tick_duration.summary());
        Status {
            rate_hz: self.rate_hz,
            ticks: s.tick,
            overruns: s.overruns,
            realtime: self.realtime.load(Ordering::Relaxed),
            lateness_us_p50: lat.p50_us,
            lateness_us_p99: lat.p99_us,
            lateness_us_max: lat.max_us,
            tick_us_p50: dur.p50_us,
            tick_us_p99: dur.p99_us,
            tick_us_max: dur.max_us,
            plugin: plugin.name,
            plugin_generation: s.generation,
            faults: s.faults,
            drones: s
                .drones
                .iter()
                .enumerate()
                .map(|(r, d)| DroneStatus {
                    id: d.id,
                    fleet: self.fleet_names[self.row_fleet[r]].clone(),
                    // A drone never heard from flies nothing, whatever its mode says.
                    mode: if d.pose_age_s.is_finite() {
                        d.mode.name().to_string()
                    } else {
                        "no_pose".to_string()
                    },
                    pose_age_s: d.pose_age_s.is_finite().then_some(d.pose_age_s),
                    lost: d.lost,
                    position_m: d.position_m,
                    battery_frac: d.battery_frac.is_finite().then_some(d.battery_frac),
                    bridge_flags: DroneState::flag_names(d.bridge_flags)
                        .map(str::to_string)
                        .collect(),
                    rejected_states: d.rejected_states,
                })
                .collect(),
            fleets: s
                .fleets
                .iter()
                .enumerate()
                .map(|(i, f)| FleetStatus {
                    name: self.fleet_names[i].clone(),
                    link: self.link_names[i].clone(),
                    peer: peer_name(f.peer).to_string(),
                    sent: f.stats.sent,
                    accepted: f.stats.accepted,
                    rejected: f.stats.rejected(),
                    malformed: f.stats.malformed,
                    forged: f.stats.forged,
                    replayed: f.stats.replayed,
                    stale: f.stats.stale,
                    invalid: f.stats.invalid,
                    foreign: f.stats.foreign,
                })
                .collect(),
        }
    }

    fn swap(&self, request: &PluginRequest) -> Result<u32, String> {
        self.swap.swap(request)
    }

    fn set_params(&self, params: &[(String, f64)]) -> Result<(), String> {
        self.swap.set_params(params)
    }

    fn flight(&self, command: FlightCommand, drones: &Drones) -> Result<(), String> {
        let id = self.request_flight(command, drones)?;
        self.swap.wait(id).map(|_| ())
    }

    fn shutdown(&self) -> Result<(), String> {
        self.shutdown.store(true, Ordering::Release);
        Ok(())
    }
}

/// The commander: fleets, poses, plugin slot, modes, safety filter, statistics.
pub struct Commander {
    config: CommanderConfig,
    period_s: f64,
    settings: ModeSettings,
    fleets: Vec<FleetRt>,
    /// Drone id per row (rows in id order).
    ids: Vec<u32>,
    row_fleet: Vec<usize>,
    /// Row of each drone id (`usize::MAX` = not flown).
    row_of: Box<[usize]>,
    poses: PoseTable,
    modes: Vec<DroneMode>,
    health: Vec<PoseHealth>,
    env: Environment,
    random: PluginRandom,
    slot: PluginSlot,
    agents: Vec<AgentObservation>,
    agent_row: Vec<usize>,
    plugin_out: Vec<UpperCommand>,
    row_obs: Vec<AgentObservation>,
    row_plugin: Vec<Option<Setpoint>>,
    row_plugin_cmd: Vec<UpperCommand>,
    setpoints: Vec<Setpoint>,
    views: Vec<DroneView>,
    safety_flags: Vec<u32>,
    sent: Vec<DroneCommand>,
    stale_ticks: Vec<u64>,
    max_age_s: Vec<f64>,
    safety: SafetyFilter,
    mission: Option<Mission>,
    sink: Box<dyn TickSink>,
    tick: u64,
    /// Monotonic time of the last tick, ns.
    last_mono_ns: u64,
    fault_active: bool,
    stats: LoopStats,
    control: Arc<CommanderControl>,
}

impl Commander {
    /// Builds the loop: checks the config and the fleets (ids below `MAX_DRONES`, each in one
    /// fleet, at most `MAX_FLEET_DRONES` per fleet), and sizes every buffer. `plugin` is the
    /// initial instance (generation 1); `factory` creates later ones for swaps.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config: CommanderConfig,
        fleets: Vec<FleetLink>,
        env: Environment,
        mut plugin: Box<dyn PluginHandle>,
        plugin_name: String,
        param_values: Vec<f64>,
        factory: Arc<PluginFactory>,
        sink: Box<dyn TickSink>,
    ) -> Result<Commander, CommanderError> {
        config.validate()?;
        let mut owner: Vec<Option<usize>> = vec![None; MAX_DRONES];
        for (fi, f) in fleets.iter().enumerate() {
            if f.drones.len() > MAX_FLEET_DRONES {
                return Err(CommanderError::FleetTooLarge {
                    fleet: f.name.clone(),
                    count: f.drones.len(),
                });
            }
            for &d in &f.drones {
                let Some(slot) = owner.get_mut(d as usize) else {
                    return Err(CommanderError::DroneOutOfRange {
                        fleet: f.name.clone(),
                        drone: d,
                    });
                };
                if let Some(first) = *slot {
                    return Err(CommanderError::DuplicateDrone {
                        drone: d,
                        first: fleets[first].name.clone(),
                        second: f.name.clone(),
                    });
                }
                *slot = Some(fi);
            }
        }
        let mut ids: Vec<u32> = (0..MAX_DRONES as u32)
            .filter(|&d| owner[d as usize].is_some())
            .collect();
        ids.shrink_to_fit();
        let n = ids.len();
        if n == 0 {
            return Err(CommanderError::NoDrones);
        }
        let capacity = plugin_capacity(&fleets, &env);
        {
            let inst = plugin.instance();
            let have = inst.capacity();
            if have.max_agents < capacity.max_agents || have.max_shills < capacity.max_shills {
                return Err(CommanderError::PluginCapacity {
                    name: plugin_name,
                    capacity: have.max_agents,
                    shills: have.max_shills,
                    agents: capacity.max_agents,
                    needed_shills: capacity.max_shills,
                });
            }
            if inst.params().len() != param_values.len() {
                return Err(CommanderError::PluginParams {
                    name: plugin_name,
                    given: param_values.len(),
                    declared: inst.params().len(),
                });
            }
        }
        let mut row_of = vec![usize::MAX; MAX_DRONES].into_boxed_slice();
        for (r, &d) in ids.iter().enumerate() {
            row_of[d as usize] = r;
        }
        let row_fleet: Vec<usize> = ids
            .iter()
            .map(|&d| owner[d as usize].unwrap_or(0))
            .collect();
        let fleet_names: Vec<String> = fleets.iter().map(|f| f.name.clone()).collect();
        let link_names: Vec<String> = fleets
            .iter()
            .map(|f| f.link.describe().to_string())
            .collect();
        let fleets: Vec<FleetRt> = fleets
            .into_iter()
            .map(|f| FleetRt {
                rows: f.drones.iter().map(|&d| row_of[d as usize]).collect(),
                commands: f
                    .drones
                    .iter()
                    .map(|&d| DroneCommand {
                        drone: d,
                        ..Default::default()
                    })
                    .collect(),
                link: f.link,
                peer: PeerStatus::Waiting,
            })
            .collect();
        let (slot, swap) = slot_pair(
            plugin,
            plugin_name,
            param_values,
            factory,
            n,
            config.handover_buffer_bytes,
            Duration::from_secs_f64(config.control_timeout_s),
        );
        let initial = match config.initial_mode {
            InitialMode::Idle => Mode::Idle,
            InitialMode::Algorithm => Mode::Algorithm,
        };
        let snapshot = Snapshot {
            tick: 0,
            overruns: 0,
            lateness: Histogram::new(),
            tick_duration: Histogram::new(),
            generation: 1,
            faults: 0,
            reverts: 0,
            records_dropped: 0,
            drones: ids
                .iter()
                .map(|&id| DroneSnap {
                    id,
                    mode: initial,
                    pose_age_s: f64::NAN,
                    battery_frac: f64::NAN,
                    ..Default::default()
                })
                .collect(),
            fleets: fleets
                .iter()
                .map(|f| FleetSnap {
                    stats: f.link.stats(),
                    peer: PeerStatus::Waiting,
                })
                .collect(),
        };
        let control = Arc::new(CommanderControl {
            swap,
            snapshot: Mutex::new(snapshot),
            shutdown: AtomicBool::new(false),
            realtime: AtomicBool::new(false),
            rate_hz: config.rate_hz,
            drone_ids: ids.clone(),
            row_fleet: row_fleet.clone(),
            fleet_names,
            link_names,
        });
        let limits = SafetyLimits::from_config(&config.safety, env.arena_box());
        Ok(Commander {
            period_s: config.period_s(),
            settings: ModeSettings {
                takeoff_height_m: config.takeoff_height_m,
                fallback: config.fallback,
            },
            fleets,
            row_of,
            row_fleet,
            poses: PoseTable::new(),
            modes: vec![DroneMode::new(initial); n],
            health: vec![PoseHealth::NoPose; n],
            env,
            random: PluginRandom::new(config.seed),
            slot,
            agents: Vec::with_capacity(n),
            agent_row: Vec::with_capacity(n),
            plugin_out: vec![UpperCommand::default(); n],
            row_obs: vec![AgentObservation::default(); n],
            row_plugin: vec![None; n],
            row_plugin_cmd: vec![UpperCommand::default(); n],
            setpoints: vec![Setpoint::default(); n],
            views: vec![DroneView::default(); n],
            safety_flags: vec![0; n],
            sent: ids
                .iter()
                .map(|&d| DroneCommand {
                    drone: d,
                    ..Default::default()
                })
                .collect(),
            stale_ticks: vec![0; n],
            max_age_s: vec![0.0; n],
            safety: SafetyFilter::new(limits, n),
            mission: config.mission.clone().map(Mission::new),
            ids,
            sink,
            tick: 0,
            last_mono_ns: 0,
            fault_active: false,
            stats: LoopStats::default(),
            control,
            config,
        })
    }

    /// The control plane's handle.
    pub fn control(&self) -> Arc<CommanderControl> {
        self.control.clone()
    }

    /// The configuration.
    pub fn config(&self) -> &CommanderConfig {
        &self.config
    }

    /// Drone ids in row order (ascending).
    pub fn drone_ids(&self) -> &[u32] {
        &self.ids
    }

    /// The mode of `drone`, if it is flown.
    pub fn mode_of(&self, drone: u32) -> Option<Mode> {
        self.row(drone).map(|r| self.modes[r].mode())
    }

    /// The command last sent to `drone`.
    pub fn last_sent(&self, drone: u32) -> Option<&DroneCommand> {
        self.row(drone).map(|r| &self.sent[r])
    }

    /// The safety flags of `drone`'s last command.
    pub fn last_safety_flags(&self, drone: u32) -> Option<u32> {
        self.row(drone).map(|r| self.safety_flags[r])
    }

    /// Generation of the running plugin instance.
    pub fn generation(&self) -> u32 {
        self.slot.generation()
    }

    /// Counters so far.
    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// Ticks run so far.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// A plugin fault affects only the drones it flies.
    fn plugin_fallback(&mut self, r: usize) {
        if self.modes[r].mode() == Mode::Algorithm {
            self.modes[r].fall_back(self.poses.state(self.ids[r]));
        }
    }

    fn row(&self, drone: u32) -> Option<usize> {
        self.row_of
            .get(drone as usize)
            .copied()
            .filter(|&r| r != usize::MAX)
    }

    /// One tick at `now`: poll, control requests, plugin, modes, safety, send, log, status.
    /// Allocation-free.
    pub fn tick(&mut self, now: TickTime) -> TickOutcome {
        use TickRecord as R;
        let tick = self.tick;
        let time_s = tick as f64 * self.period_s;
        self.last_mono_ns = now.monotonic_ns;
        let mut events = 0;
        if now.overrun {
            events |= R::EVENT_OVERRUN;
            self.stats.overruns += 1;
            self.stats.missed_periods += now.missed;
        }
        self.stats.lateness.record_signed(now.lateness_ns);

        // 1. Poll every fleet link, keep the newest state per drone.
        for (fi, f) in self.fleets.iter_mut().enumerate() {
            let poses = &mut self.poses;
            let row_of = &self.row_of;
            let row_fleet = &self.row_fleet;
            let mut foreign = 0;
            let polled = f.link.poll(now.unix_ns, &mut |s: &DroneState| match row_of
                .get(s.drone as usize)
                .copied()
            {
                Some(r) if r != usize::MAX && row_fleet[r] == fi => {
                    poses.update(s, now.monotonic_ns);
                }
                _ => foreign += 1,
            });
            self.stats.foreign_states += foreign;
            if polled.is_err() {
                self.stats.link_errors += 1;
            }
            let peer = f.link.peer(now.unix_ns);
            if peer != f.peer {
                f.peer = peer;
                events |= R::EVENT_LINK;
            }
        }

        // 2. Control requests (swap, parameters, flight commands) and the mission.
        {
            let modes = &mut self.modes;
            let ids = &self.ids;
            let poses = &self.poses;
            events |= self.slot.service(tick, &mut |cmd, mask| {
                for (r, &id) in ids.iter().enumerate() {
                    if mask.contains(id) {
                        modes[r].apply(cmd, poses.state(id));
                    }
                }
            });
            if let Some(m) = &mut self.mission
                && m.step(time_s, modes, &|r| poses.state(ids[r]).copied())
                    .is_some()
            {
                events |= R::EVENT_CONTROL;
            }
        }

        // 3. Pose health; 4. the plugin input in drone-id order.
        self.agents.clear();
        self.agent_row.clear();
        for r in 0..self.ids.len() {
            let id = self.ids[r];
            let link_lost = self.fleets[self.row_fleet[r]].peer == PeerStatus::Lost;
            let h = self.poses.health(
                id,
                now.monotonic_ns,
                self.config.stale_after_s,
                self.config.lost_after_s,
                link_lost,
            );
            let was_lost = self.health[r] == PoseHealth::Lost;
            if (h == PoseHealth::Lost) != was_lost && self.health[r] != PoseHealth::NoPose {
                events |= R::EVENT_LINK;
            }
            self.health[r] = h;
            if matches!(h, PoseHealth::Stale | PoseHealth::Lost) {
                self.stale_ticks[r] += 1;
            }
            if let Some(age) = self.poses.age_s(id, now.monotonic_ns) {
                self.max_age_s[r] = self.max_age_s[r].max(age);
            }
            let mut obs = AgentObservation {
                id,
                ..Default::default()
            };
            if let Some(s) = self.poses.state(id) {
                obs.position_m = s.position_m;
                obs.velocity_mps = s.velocity_mps;
                obs.acceleration_mps2 = s.acceleration_mps2;
                obs.attitude_rad = s.attitude_rad;
            }
            if h == PoseHealth::Stale {
                obs.flags |= AgentObservation::FLAG_STALE;
            }
            if self.modes[r].mode() != Mode::Algorithm {
                obs.flags |= AgentObservation::FLAG_INACTIVE;
            }
            if matches!(h, PoseHealth::Fresh | PoseHealth::Stale) {
                self.agents.push(obs);
                self.agent_row.push(r);
            } else {
                obs.flags |= OBS_EXCLUDED;
            }
            self.row_obs[r] = obs;
            self.row_plugin[r] = None;
            self.row_plugin_cmd[r] = UpperCommand::default();
        }

        // 5. The plugin.
        let rng_draws = self.random.draws();
        let ran_generation = self.slot.generation();
        let n = self.agents.len();
        let plugin_ran = n > 0;
        let mut fault = false;
        if plugin_ran {
            let out = &mut self.plugin_out[..n];
            out.fill(UpperCommand::default());
            let env = self.env.view();
            let result = self.slot.instance().step(
                time_s,
                self.period_s,
                &self.agents,
                &env,
                None,
                RandomSource::lend(&mut self.random),
                out,
            );
            let mut reason = ErrorText::default();
            let mut fault_drone = None;
            match result {
                Ok(()) => {
                    for k in 0..n {
                        let r = self.agent_row[k];
                        let c = self.plugin_out[k];
                        self.row_plugin_cmd[r] = c;
                        match plugin_setpoint(&c) {
                            Ok(sp) => self.row_plugin[r] = Some(sp),
                            Err(CommandFault::NoCommand) => {
                                self.plugin_fallback(r);
                            }
                            Err(f) => {
                                if !fault {
                                    reason.set(f.message());
                                    fault_drone = Some(self.ids[r]);
                                }
                                fault = true;
                                self.plugin_fallback(r);
                            }
                        }
                    }
                }
                Err(e) => {
                    fault = true;
                    reason = error_text(format_args!("{e}"));
                    for r in 0..self.ids.len() {
                        self.plugin_fallback(r);
                    }
                }
            }
            if fault {
                events |= R::EVENT_FAULT;
                self.stats.faults += 1;
                if !self.fault_active {
                    self.slot.ack(LoopAck::Fault {
                        tick,
                        drone: fault_drone,
                        message: reason,
                    });
                }
                if self.slot.revert(tick, &reason) {
                    events |= R::EVENT_REVERT;
                    self.stats.reverts += 1;
                }
            }
        }
        self.fault_active = fault;

        // 6. Flight modes.
        for r in 0..self.ids.len() {
            let state = self.poses.state(self.ids[r]);
            self.setpoints[r] = self.modes[r].update(
                &self.settings,
                state,
                self.health[r],
                self.row_plugin[r].as_ref(),
            );
            self.views[r] = match state {
                Some(s) if matches!(self.health[r], PoseHealth::Fresh | PoseHealth::Stale) => {
                    DroneView {
                        position_m: s.position_m,
                        velocity_mps: s.velocity_mps,
                        known: true,
                    }
                }
                _ => DroneView::default(),
            };
        }

        // 7. Safety filter.
        self.safety.filter(
            self.period_s,
            &self.views,
            &mut self.setpoints,
            &mut self.safety_flags,
        );

        // 8. Send every drone of every fleet, then heartbeat.
        for r in 0..self.ids.len() {
            let sp = &self.setpoints[r];
            let mut values = [0.0; 16];
            values[..4].copy_from_slice(&sp.values);
            self.sent[r] = DroneCommand {
                drone: self.ids[r],
                kind: sp.kind,
                tick,
                stamp_ns: now.unix_ns,
                values,
            };
        }
        for f in self.fleets.iter_mut() {
            for (k, &r) in f.rows.iter().enumerate() {
                f.commands[k] = self.sent[r];
            }
            if f.link.send(&f.commands, now.unix_ns).is_err() {
                self.stats.link_errors += 1;
            }
            if f.link.heartbeat(now.unix_ns).is_err() {
                self.stats.link_errors += 1;
            }
        }
        let duration_ns = coflyers_wire::clock::monotonic_ns().saturating_sub(now.monotonic_ns);
        self.stats.tick_duration.record(duration_ns);
        self.stats.ticks += 1;

        // 9. The tick record.
        let recorded = {
            let ids = &self.ids;
            let row_obs = &self.row_obs;
            let row_plugin_cmd = &self.row_plugin_cmd;
            let sent = &self.sent;
            let modes = &self.modes;
            let flags = &self.safety_flags;
            let poses = &self.poses;
            let period_s = self.period_s;
            self.sink.record(&mut |rec: &mut TickRecord| {
                rec.tick = tick;
                rec.time_s = time_s;
                rec.dt_s = period_s;
                rec.stamp_ns = now.unix_ns;
                rec.lateness_ns = now.lateness_ns;
                rec.duration_ns = duration_ns;
                rec.plugin_generation = ran_generation;
                rec.events = events;
                rec.rng_draws = rng_draws;
                rec.n_drones = ids.len() as u32;
                rec.plugin_ran = plugin_ran as u32;
                for (r, row) in rec.drones.iter_mut().take(ids.len()).enumerate() {
                    row.observation = row_obs[r];
                    row.pose_age_s = poses.age_s(ids[r], now.monotonic_ns).unwrap_or(f64::NAN);
                    row.plugin_command = row_plugin_cmd[r];
                    row.sent = sent[r];
                    row.mode = modes[r].mode() as u32;
                    row.safety_flags = flags[r];
                    let state = poses.state(ids[r]);
                    row.bridge_flags = state.map_or(0, |s| s.flags);
                    row.battery_frac = state.map_or(f32::NAN, |s| s.battery_frac as f32);
                }
            })
        };
        if !recorded {
            self.stats.records_dropped += 1;
        }

        // 10. The status snapshot, without waiting.
        if tick.is_multiple_of(self.config.status_every_ticks as u64) {
            self.publish_status();
        }
        self.tick += 1;
        TickOutcome {
            tick,
            events,
            plugin_ran,
            stop: self.control.shutdown_requested(),
        }
    }

    fn publish_status(&mut self) {
        let Ok(mut s) = self.control.snapshot.try_lock() else {
            return;
        };
        self.fill_snapshot(&mut s);
    }

    fn fill_snapshot(&self, s: &mut MutexGuard<'_, Snapshot>) {
        let now = self.last_mono_ns;
        s.tick = self.stats.ticks;
        s.overruns = self.stats.overruns;
        s.lateness.clone_from(&self.stats.lateness);
        s.tick_duration.clone_from(&self.stats.tick_duration);
        s.generation = self.slot.generation();
        s.faults = self.stats.faults;
        s.reverts = self.stats.reverts;
        s.records_dropped = self.stats.records_dropped;
        for (r, d) in s.drones.iter_mut().enumerate() {
            let id = self.ids[r];
            let st = self.poses.state(id);
            *d = DroneSnap {
                id,
                mode: self.modes[r].mode(),
                pose_age_s: self.poses.age_s(id, now).unwrap_or(f64::NAN),
                lost: self.health[r] == PoseHealth::Lost,
                position_m: st.map_or([0.0; 3], |s| s.position_m),
                battery_frac: st.map_or(f64::NAN, |s| s.battery_frac),
                bridge_flags: st.map_or(0, |s| s.flags),
                stale_ticks: self.stale_ticks[r],
                max_age_s: self.max_age_s[r],
                rejected_states: self.poses.rejected(id),
            };
        }
        for (f, snap) in self.fleets.iter().zip(s.fleets.iter_mut()) {
            snap.stats = f.link.stats();
            snap.peer = f.peer;
        }
    }

    /// Sets up real-time scheduling on the calling thread (per `config.realtime`), then ticks
    /// at the configured rate until `stop` is set or the control plane asks to shut down. A
    /// helper thread (started before the RT setup, so it stays an ordinary thread) pumps the
    /// control side meanwhile.
    pub fn run(mut self, stop: Arc<AtomicBool>) -> Result<RunReport, CommanderError> {
        let done = Arc::new(AtomicBool::new(false));
        let pump = {
            let control = self.control.clone();
            let done = done.clone();
            std::thread::Builder::new()
                .name("commander-pump".into())
                .spawn(move || {
                    while !done.load(Ordering::Acquire) {
                        control.pump();
                        std::thread::sleep(Duration::from_millis(10));
                    }
                })
                .ok()
        };
        let realtime = match crate::rt::setup(&self.config.realtime) {
            Ok(r) => r,
            Err(e) => {
                done.store(true, Ordering::Release);
                if let Some(p) = pump {
                    let _ = p.join();
                }
                return Err(e.into());
            }
        };
        self.control
            .realtime
            .store(realtime.realtime(), Ordering::Relaxed);
        let mut timer = PeriodicTimer::new(
            self.config.period_ns(),
            self.config.realtime.spin_us as u64 * 1000,
        );
        while !stop.load(Ordering::Acquire) && !self.control.shutdown_requested() {
            let t = timer.wait();
            if self.tick(t).stop || stop.load(Ordering::Acquire) {
                break;
            }
        }
        if let Ok(mut s) = self.control.snapshot.lock() {
            self.fill_snapshot(&mut s);
        }
        done.store(true, Ordering::Release);
        if let Some(p) = pump {
            let _ = p.join();
        }
        self.control.pump();
        crate::rt::reset_scheduler();
        Ok(RunReport {
            ticks: self.stats.ticks,
            overruns: self.stats.overruns,
            missed_periods: self.stats.missed_periods,
            lateness: self.stats.lateness.summary(),
            tick_duration: self.stats.tick_duration.summary(),
            realtime,
            faults: self.stats.faults,
            reverts: self.stats.reverts,
            records_dropped: self.stats.records_dropped,
            link_errors: self.stats.link_errors,
        })
    }
}
