//! Building a [`Commander`]: the fleets, the map, the initial plugin, the swap factory and the
//! log sink, checked and sized once.

use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use coflyers_abi::host::PluginHandle;
use coflyers_wire::link::{CommanderLink, PeerStatus};
use coflyers_wire::message::{DroneCommand, MAX_DRONES, MAX_FLEET_DRONES};

use super::{
    Commander, CommanderControl, CommanderError, DroneRow, DroneSnap, Environment, FleetRt,
    FleetSnap, LoopStats, NullSink, PluginBuffers, SafetyBuffers, Snapshot, TickSink, arena_box,
    plugin_capacity,
};
use crate::config::{CommanderConfig, InitialMode};
use crate::control::api::PluginRequest;
use crate::modes::{DroneMode, Mode, ModeSettings};
use crate::poses::{PoseHealth, PoseTable};
use crate::random::PluginRandom;
use crate::rt::hist::Histogram;
use crate::safety::{SafetyFilter, SafetyLimits};
use crate::slot::{PluginFactory, slot_pair};

/// One fleet: a name, its drones' global ids, and the link to its bridge.
pub struct FleetLink {
    pub name: String,
    pub drones: Vec<u32>,
    pub link: Box<dyn CommanderLink>,
}

/// The plugin instance a commander starts with (generation 1).
pub struct InitialPlugin {
    pub handle: Box<dyn PluginHandle>,
    /// Name shown in status and logs.
    pub name: String,
    /// Its parameter values, in declaration order.
    pub values: Vec<f64>,
}

/// Collects what a [`Commander`] needs; [`CommanderBuilder::build`] checks and sizes it.
///
/// Required: the config (given to [`Commander::builder`]), at least one fleet with drones, and
/// the initial plugin. Defaults: no map ([`Environment::empty`]), a factory that refuses every
/// swap, and a [`NullSink`].
pub struct CommanderBuilder {
    config: CommanderConfig,
    fleets: Vec<FleetLink>,
    env: Environment,
    plugin: Option<InitialPlugin>,
    factory: Option<Arc<PluginFactory>>,
    sink: Option<Box<dyn TickSink>>,
}

impl CommanderBuilder {
    pub(super) fn new(config: CommanderConfig) -> Self {
        Self {
            config,
            fleets: Vec::new(),
            env: Environment::empty(),
            plugin: None,
            factory: None,
            sink: None,
        }
    }

    /// Adds one fleet.
    pub fn fleet(mut self, fleet: FleetLink) -> Self {
        self.fleets.push(fleet);
        self
    }

    /// Adds fleets.
    pub fn fleets(mut self, fleets: impl IntoIterator<Item = FleetLink>) -> Self {
        self.fleets.extend(fleets);
        self
    }

    /// The map the plugin sees (and the default geofence).
    pub fn environment(mut self, env: Environment) -> Self {
        self.env = env;
        self
    }

    /// The initial plugin instance.
    pub fn plugin(mut self, handle: Box<dyn PluginHandle>, name: String, values: Vec<f64>) -> Self {
        self.plugin = Some(InitialPlugin {
            handle,
            name,
            values,
        });
        self
    }

    /// Creates the instances of later swaps.
    pub fn factory(mut self, factory: Arc<PluginFactory>) -> Self {
        self.factory = Some(factory);
        self
    }

    /// Where the tick records go.
    pub fn sink(mut self, sink: Box<dyn TickSink>) -> Self {
        self.sink = Some(sink);
        self
    }

    /// Checks the config and the fleets (ids below `MAX_DRONES`, each in one fleet, at most
    /// `MAX_FLEET_DRONES` per fleet), the plugin's capacity and parameters, and sizes every
    /// buffer of the loop.
    pub fn build(self) -> Result<Commander, CommanderError> {
        let CommanderBuilder {
            config,
            fleets,
            env,
            plugin,
            factory,
            sink,
        } = self;
        config.validate()?;
        let owner = fleet_owners(&fleets)?;
        let ids: Vec<u32> = (0..MAX_DRONES as u32)
            .filter(|&d| owner[d as usize].is_some())
            .collect();
        let n = ids.len();
        if n == 0 {
            return Err(CommanderError::NoDrones);
        }
        if env.lidar().is_some() && env.lidar_agents() < n {
            return Err(CommanderError::Environment(format!(
                "the lidar has buffers for {} agents; the fleets fly {n}",
                env.lidar_agents()
            )));
        }
        let mut plugin = plugin.ok_or(CommanderError::NoPlugin)?;
        check_plugin(&mut plugin, &fleets, &env)?;
        let factory = factory.unwrap_or_else(|| {
            Arc::new(|_: &PluginRequest| {
                Err("this commander was built without a plugin factory: no swaps".to_string())
            })
        });
        let mut row_of = vec![usize::MAX; MAX_DRONES].into_boxed_slice();
        for (r, &d) in ids.iter().enumerate() {
            row_of[d as usize] = r;
        }
        let initial = match config.initial_mode {
            InitialMode::Idle => Mode::Idle,
            InitialMode::Algorithm => Mode::Algorithm,
        };
        let rows: Vec<DroneRow> = ids
            .iter()
            .map(|&id| DroneRow::new(id, owner[id as usize].unwrap_or(0), initial))
            .collect();
        let (control, slot) = control_handle(&config, &fleets, &rows, initial, plugin, factory, n);
        let control = Arc::new(control);
        let fleets = fleet_runtimes(fleets, &row_of);
        let limits = SafetyLimits::from_config(&config.safety, arena_box(&env));
        Ok(Commander {
            period_s: config.period_s(),
            settings: ModeSettings {
                takeoff_height_m: config.takeoff_height_m,
                fallback: config.fallback,
            },
            fleets,
            row_of,
            rows,
            poses: PoseTable::new(),
            env,
            random: PluginRandom::new(config.seed),
            slot,
            plugin_io: PluginBuffers::new(n),
            safety_io: SafetyBuffers::new(n),
            safety: SafetyFilter::new(limits, n),
            sink: sink.unwrap_or_else(|| Box::new(NullSink::new())),
            tick: 0,
            last_mono_ns: 0,
            fault_active: false,
            stats: LoopStats::default(),
            control,
            config,
        })
    }
}

/// The fleet index owning each drone id, after checking the fleets.
fn fleet_owners(fleets: &[FleetLink]) -> Result<Vec<Option<usize>>, CommanderError> {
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
    Ok(owner)
}

/// The initial instance holds every drone and shill and takes the given values.
fn check_plugin(
    plugin: &mut InitialPlugin,
    fleets: &[FleetLink],
    env: &Environment,
) -> Result<(), CommanderError> {
    let capacity = plugin_capacity(fleets, env);
    let inst = plugin.handle.instance();
    let have = inst.capacity();
    if have.max_agents < capacity.max_agents || have.max_shills < capacity.max_shills {
        return Err(CommanderError::PluginCapacity {
            name: plugin.name.clone(),
            capacity: have.max_agents,
            shills: have.max_shills,
            agents: capacity.max_agents,
            needed_shills: capacity.max_shills,
        });
    }
    if inst.params().len() != plugin.values.len() {
        return Err(CommanderError::PluginParams {
            name: plugin.name.clone(),
            given: plugin.values.len(),
            declared: inst.params().len(),
        });
    }
    Ok(())
}

/// The control handle (with its first snapshot) and the loop's end of the plugin slot.
fn control_handle(
    config: &CommanderConfig,
    fleets: &[FleetLink],
    rows: &[DroneRow],
    initial: Mode,
    plugin: InitialPlugin,
    factory: Arc<PluginFactory>,
    n: usize,
) -> (CommanderControl, crate::slot::PluginSlot) {
    let (slot, swap) = slot_pair(
        plugin.handle,
        plugin.name,
        plugin.values,
        factory,
        n,
        config.handover_buffer_bytes,
        Duration::from_secs_f64(config.control_timeout_s),
    );
    let snapshot = Snapshot {
        tick: 0,
        overruns: 0,
        lateness: Histogram::new(),
        tick_duration: Histogram::new(),
        generation: 1,
        faults: 0,
        reverts: 0,
        records_dropped: 0,
        drones: rows
            .iter()
            .map(|r| DroneSnap {
                id: r.id,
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
    let control = CommanderControl {
        swap,
        snapshot: Mutex::new(snapshot),
        shutdown: AtomicBool::new(false),
        realtime: AtomicBool::new(false),
        rate_hz: config.rate_hz,
        drone_ids: rows.iter().map(|r| r.id).collect(),
        row_fleet: rows.iter().map(|r| r.fleet).collect(),
        fleet_names: fleets.iter().map(|f| f.name.clone()).collect(),
        link_names: fleets
            .iter()
            .map(|f| f.link.describe().to_string())
            .collect(),
        takeoff_height_bits: AtomicU64::new(config.takeoff_height_m.to_bits()),
    };
    (control, slot)
}

/// Each fleet's link with its rows and its pre-sized command buffer.
fn fleet_runtimes(fleets: Vec<FleetLink>, row_of: &[usize]) -> Vec<FleetRt> {
    fleets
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
        .collect()
}

impl DroneRow {
    fn new(id: u32, fleet: usize, mode: Mode) -> Self {
        Self {
            id,
            fleet,
            mode: DroneMode::new(mode),
            health: PoseHealth::NoPose,
            observation: Default::default(),
            plugin_command: Default::default(),
            plugin_setpoint: None,
            sent: DroneCommand {
                drone: id,
                ..Default::default()
            },
            stale_ticks: 0,
            max_age_s: 0.0,
        }
    }
}
