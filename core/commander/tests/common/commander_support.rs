//! Test support for the commander's loop tests: an in-process, allocation-free link pair, a
//! few virtual drones that follow the commands, test plugins that fault on purpose, and a
//! plugin factory over the statically linked plugins.
#![allow(dead_code, clippy::needless_range_loop)]

use std::sync::{Arc, Mutex, MutexGuard};

use coflyers_abi::{
    Capacity, ControlMode, Input, ParamSpec, PluginVTable, RandomSource, StepError, SwarmAlgorithm,
    UpperCommand,
};
use coflyers_commander::commander::{
    Commander, Environment, FleetLink, NullSink, PluginFactory, TickSink,
};
use coflyers_commander::config::CommanderConfig;
use coflyers_commander::control::api::PluginRequest;
use coflyers_commander::rt::TickTime;
use coflyers_host::{Plugin, vtable_params};
use coflyers_wire::link::{CommanderLink, LinkError, LinkStats, PeerStatus};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState, MAX_DRONES};

/// What both ends of a test link share (fixed capacity: nothing allocates after creation).
pub struct Shared {
    states: heapless::Deque<DroneState, 1024>,
    commands: Vec<DroneCommand>,
    batches: u64,
    heartbeats: u64,
    peer: PeerStatus,
    stats: LinkStats,
}

/// The commander's end.
pub struct TestLink {
    shared: Arc<Mutex<Shared>>,
    name: String,
}

/// The bridge's end, driven by the test.
#[derive(Clone)]
pub struct TestBridge {
    shared: Arc<Mutex<Shared>>,
}

fn lock(s: &Arc<Mutex<Shared>>) -> MutexGuard<'_, Shared> {
    s.lock().unwrap_or_else(|e| e.into_inner())
}

/// A new link pair.
pub fn test_link(name: &str) -> (Box<dyn CommanderLink>, TestBridge) {
    let shared = Arc::new(Mutex::new(Shared {
        states: heapless::Deque::new(),
        commands: vec![DroneCommand::default(); MAX_DRONES],
        batches: 0,
        heartbeats: 0,
        peer: PeerStatus::Alive,
        stats: LinkStats::default(),
    }));
    (
        Box::new(TestLink {
            shared: shared.clone(),
            name: format!("test {name}"),
        }),
        TestBridge { shared },
    )
}

impl CommanderLink for TestLink {
    fn describe(&self) -> &str {
        &self.name
    }

    fn send(&mut self, commands: &[DroneCommand], _now_ns: u64) -> Result<(), LinkError> {
        let mut s = lock(&self.shared);
        for c in commands {
            s.commands[c.drone as usize] = *c;
        }
        s.batches += 1;
        s.stats.sent += commands.len() as u64;
        Ok(())
    }

    fn poll(
        &mut self,
        _now_ns: u64,
        on_state: &mut dyn FnMut(&DroneState),
    ) -> Result<(), LinkError> {
        let mut s = lock(&self.shared);
        while let Some(st) = s.states.pop_front() {
            s.stats.received += 1;
            s.stats.accepted += 1;
            on_state(&st);
        }
        Ok(())
    }

    fn heartbeat(&mut self, _now_ns: u64) -> Result<(), LinkError> {
        lock(&self.shared).heartbeats += 1;
        Ok(())
    }

    fn stats(&self) -> LinkStats {
        lock(&self.shared).stats
    }

    fn peer(&self, _now_ns: u64) -> PeerStatus {
        lock(&self.shared).peer
    }
}

impl TestBridge {
    /// Queues one state for the commander.
    pub fn push(&self, state: DroneState) {
        let _ = lock(&self.shared).states.push_back(state);
    }

    /// The newest command the commander sent to `drone`.
    pub fn command(&self, drone: u32) -> DroneCommand {
        lock(&self.shared).commands[drone as usize]
    }

    /// Command batches (one per tick) received.
    pub fn batches(&self) -> u64 {
        lock(&self.shared).batches
    }

    /// Heartbeats received.
    pub fn heartbeats(&self) -> u64 {
        lock(&self.shared).heartbeats
    }

    /// What the commander's `peer()` reports.
    pub fn set_peer(&self, p: PeerStatus) {
        lock(&self.shared).peer = p;
    }
}

/// Point-mass virtual drones that follow the commands they receive.
pub struct Fleet {
    pub states: Vec<DroneState>,
}

impl Fleet {
    /// `ids` on a line 2 m apart at height `z`, flying if `z > 0`.
    pub fn line(ids: &[u32], z: f64) -> Self {
        Self {
            states: ids
                .iter()
                .enumerate()
                .map(|(k, &id)| DroneState {
                    drone: id,
                    flags: if z > 0.0 { DroneState::FLAG_FLYING } else { 0 },
                    position_m: [2.0 * k as f64, 0.0, z],
                    velocity_mps: [0.1, 0.05 * k as f64, 0.0],
                    battery_frac: 0.9,
                    ..Default::default()
                })
                .collect(),
        }
    }

    /// Applies the newest commands for `dt_s` (no allocation).
    pub fn advance(&mut self, bridge: &TestBridge, dt_s: f64) {
        for s in &mut self.states {
            let c = bridge.command(s.drone);
            let v = &c.values;
            let toward =
                |x: f64, target: f64, rate: f64| x + (target - x).clamp(-rate * dt_s, rate * dt_s);
            match c.kind {
                CommandKind::TAKEOFF => {
                    s.flags |= DroneState::FLAG_FLYING;
                    s.velocity_mps = [0.0; 3];
                    s.position_m[2] = toward(s.position_m[2], v[0], 2.0);
                }
                CommandKind::HOVER => s.velocity_mps = [0.0; 3],
                CommandKind::LAND => {
                    s.velocity_mps = [0.0; 3];
                    s.position_m[2] = toward(s.position_m[2], v[0], 2.0);
                    if s.position_m[2] < 0.05 {
                        s.position_m[2] = 0.0;
                        s.flags &= !DroneState::FLAG_FLYING;
                    }
                }
                CommandKind::VELOCITY_HORIZONTAL => {
                    s.velocity_mps = [v[0], v[1], 0.0];
                    s.position_m[0] += v[0] * dt_s;
                    s.position_m[1] += v[1] * dt_s;
                    s.position_m[2] = toward(s.position_m[2], v[2], 1.0);
                }
                CommandKind::VELOCITY => {
                    s.velocity_mps = [v[0], v[1], v[2]];
                    for k in 0..3 {
                        s.position_m[k] += v[k] * dt_s;
                    }
                }
                CommandKind::POSITION => {
                    for k in 0..3 {
                        s.position_m[k] = toward(s.position_m[k], v[k], 1.0);
                    }
                }
                CommandKind::EMERGENCY => {
                    s.flags &= !DroneState::FLAG_FLYING;
                    s.velocity_mps = [0.0; 3];
                    s.position_m[2] = 0.0;
                }
                _ => {}
            }
        }
    }

    /// Stamps every state and queues it on `bridge`.
    pub fn publish(&mut self, bridge: &TestBridge, stamp_ns: u64) {
        for s in &mut self.states {
            s.stamp_ns = stamp_ns;
            bridge.push(*s);
        }
    }
}

/// A synthetic clock for `Commander::tick`: tick k is at `k · period`.
pub struct Clock {
    pub period_ns: u64,
    pub k: u64,
    start_mono: u64,
    start_unix: u64,
}

impl Clock {
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period_ns: (1e9 / rate_hz) as u64,
            k: 0,
            start_mono: 1_000_000_000,
            start_unix: 1_800_000_000_000_000_000,
        }
    }

    /// The time of the next tick (advances the clock).
    pub fn next(&mut self) -> TickTime {
        let t = TickTime {
            monotonic_ns: self.start_mono + self.k * self.period_ns,
            unix_ns: self.start_unix + self.k * self.period_ns,
            ..Default::default()
        };
        self.k += 1;
        t
    }

    /// Stamp of the next tick (for states published before it).
    pub fn unix_ns(&self) -> u64 {
        self.start_unix + self.k * self.period_ns
    }
}

/// A plugin that flies like the template until tick `fault_after`, then faults as `kind`
/// says: 0 never, 1 panic, 2 NaN for the first agent, 3 error, 4 unknown mode for the first
/// agent. Commands `VELOCITY_HORIZONTAL` with `vx = speed`.
pub struct Faulty {
    fault_after: u64,
    kind: u32,
    speed: f64,
    ticks: u64,
}

pub const FAULTY_PARAMS: [ParamSpec; 3] = [
    ParamSpec::new("fault_after", "1", 0.0, 0.0, 1e12, "ticks before the fault"),
    ParamSpec::new(
        "kind",
        "1",
        0.0,
        0.0,
        4.0,
        "0 none, 1 panic, 2 NaN, 3 error, 4 unknown mode",
    ),
    ParamSpec::new("speed", "m/s", 0.25, -10.0, 10.0, "vx"),
];

impl SwarmAlgorithm for Faulty {
    const NAME: &'static str = "faulty";
    const VERSION: &'static str = "0";
    const DESCRIPTION: &'static str = "faults on purpose";
    const PARAMS: &'static [ParamSpec] = &FAULTY_PARAMS;

    fn create(p: &[f64], _capacity: Capacity) -> Result<Self, StepError> {
        Ok(Self {
            fault_after: p[0] as u64,
            kind: p[1] as u32,
            speed: p[2],
            ticks: 0,
        })
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        _random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        self.ticks += 1;
        let faulting = self.kind != 0 && self.ticks > self.fault_after;
        if faulting && self.kind == 1 {
            panic!("faulty plugin panics on purpose");
        }
        if faulting && self.kind == 3 {
            return Err(StepError::msg("faulty plugin fails on purpose"));
        }
        for (a, c) in input.agents.iter().zip(out.iter_mut()) {
            *c = UpperCommand {
                mode: ControlMode::VELOCITY_HORIZONTAL,
                position_m: [a.position_m[0], a.position_m[1], a.position_m[2]],
                velocity_mps: [self.speed, 0.0, 0.0],
                ..Default::default()
            };
        }
        if faulting && let Some(c) = out.first_mut() {
            match self.kind {
                2 => c.velocity_mps[0] = f64::NAN,
                4 => c.mode = ControlMode(42),
                _ => {}
            }
        }
        Ok(())
    }

    fn save_state(&self, buf: &mut [u8]) -> Result<Option<usize>, StepError> {
        let bytes = self.ticks.to_le_bytes();
        let dst = buf
            .get_mut(..8)
            .ok_or(StepError::invalid_input("state buffer too small"))?;
        dst.copy_from_slice(&bytes);
        Ok(Some(8))
    }

    fn restore_state(&mut self, buf: &[u8]) -> Result<(), StepError> {
        let b: [u8; 8] = buf
            .try_into()
            .map_err(|_| StepError::invalid_input("state is not 8 bytes"))?;
        self.ticks = u64::from_le_bytes(b);
        Ok(())
    }

    fn set_params(&mut self, p: &[f64]) -> Result<(), StepError> {
        let ticks = self.ticks;
        *self = Self::create(p, Capacity::default())?;
        self.ticks = ticks;
        Ok(())
    }
}

/// The faulty plugin's function table (a static vtable, as `export_plugin!` makes one).
pub static FAULTY_VTABLE: PluginVTable = coflyers_abi::plugin::shims::vtable::<Faulty>();

/// The vtable of a built-in test plugin name.
pub fn vtable_of(name: &str) -> Option<&'static PluginVTable> {
    match name {
        "vasarhelyi" => Some(vasarhelyi::vtable()),
        "template" => Some(template::vtable()),
        "faulty" => Some(&FAULTY_VTABLE),
        _ => None,
    }
}

/// Default values of `vt` with `overrides` applied by name.
pub fn values(vt: &PluginVTable, overrides: &[(String, f64)]) -> Result<Vec<f64>, String> {
    let specs = vtable_params(vt);
    let mut v: Vec<f64> = specs.iter().map(|p| p.default).collect();
    for (name, x) in overrides {
        let i = specs
            .iter()
            .position(|p| unsafe { p.name.as_str() } == name)
            .ok_or_else(|| format!("no parameter {name}"))?;
        v[i] = *x;
    }
    Ok(v)
}

/// A factory over the built-in test plugins with `capacity`; counts instances created.
pub fn factory(capacity: Capacity) -> Arc<PluginFactory> {
    Arc::new(move |req: &PluginRequest| {
        let vt = vtable_of(&req.plugin).ok_or_else(|| format!("unknown plugin {}", req.plugin))?;
        let v = values(vt, &req.params)?;
        let p = Plugin::from_static(vt, &v, capacity).map_err(|e| e.to_string())?;
        let name = p.name().to_string();
        Ok((
            Box::new(p) as Box<dyn coflyers_abi::host::PluginHandle>,
            v,
            name,
        ))
    })
}

/// Where and on which thread plugin instances were dropped: (plugin name, thread).
pub type Drops = Arc<Mutex<Vec<(String, std::thread::ThreadId)>>>;

/// A plugin instance that notes the thread it is dropped on.
pub struct Tracked {
    inner: Plugin,
    name: String,
    drops: Drops,
}

impl coflyers_abi::host::PluginHandle for Tracked {
    fn instance(&mut self) -> &mut coflyers_abi::host::PluginInstance {
        self.inner.instance()
    }
}

impl Drop for Tracked {
    fn drop(&mut self) {
        let me = std::thread::current().id();
        self.drops
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((self.name.clone(), me));
    }
}

/// Like [`factory`], with every instance reporting its drop to `drops`.
pub fn tracked_factory(capacity: Capacity, drops: Drops) -> Arc<PluginFactory> {
    Arc::new(move |req: &PluginRequest| {
        let vt = vtable_of(&req.plugin).ok_or_else(|| format!("unknown plugin {}", req.plugin))?;
        let v = values(vt, &req.params)?;
        let inner = Plugin::from_static(vt, &v, capacity).map_err(|e| e.to_string())?;
        let name = inner.name().to_string();
        let h = Tracked {
            inner,
            name: name.clone(),
            drops: drops.clone(),
        };
        Ok((
            Box::new(h) as Box<dyn coflyers_abi::host::PluginHandle>,
            v,
            name,
        ))
    })
}

/// A commander over one test link per fleet, with `plugin` (built-in name) as generation 1.
pub fn build(
    config: CommanderConfig,
    fleets: &[(&str, Vec<u32>)],
    env: Environment,
    plugin: &str,
    overrides: &[(String, f64)],
    sink: Box<dyn TickSink>,
) -> (Commander, Vec<TestBridge>) {
    build_with(config, fleets, env, plugin, overrides, sink, None)
}

/// [`build`] with a given factory (`None`: [`factory`]).
pub fn build_with(
    config: CommanderConfig,
    fleets: &[(&str, Vec<u32>)],
    env: Environment,
    plugin: &str,
    overrides: &[(String, f64)],
    sink: Box<dyn TickSink>,
    make: Option<&dyn Fn(Capacity) -> Arc<PluginFactory>>,
) -> (Commander, Vec<TestBridge>) {
    let mut links = Vec::new();
    let mut bridges = Vec::new();
    for (name, ids) in fleets {
        let (link, bridge) = test_link(name);
        links.push(FleetLink {
            name: name.to_string(),
            drones: ids.clone(),
            link,
        });
        bridges.push(bridge);
    }
    let capacity = coflyers_commander::commander::plugin_capacity(&links, &env);
    let f = match make {
        Some(m) => m(capacity),
        None => factory(capacity),
    };
    let req = PluginRequest {
        plugin: plugin.to_string(),
        params: overrides.to_vec(),
        handover: false,
    };
    let (handle, v, name) = f(&req).expect("initial plugin");
    let c = Commander::builder(config)
        .fleets(links)
        .environment(env)
        .plugin(handle, name, v)
        .factory(f)
        .sink(sink)
        .build()
        .expect("commander");
    (c, bridges)
}

/// A default sink.
pub fn null_sink() -> Box<dyn TickSink> {
    Box::new(NullSink::new())
}

/// `name`'s parameter override list.
pub fn params(list: &[(&str, f64)]) -> Vec<(String, f64)> {
    list.iter().map(|(n, v)| (n.to_string(), *v)).collect()
}

/// One tick as a [`RecordingSink`] keeps it.
#[derive(Clone, Debug)]
pub struct Rec {
    pub tick: u64,
    pub generation: u32,
    pub events: u32,
    pub plugin_ran: bool,
    pub rows: Vec<coflyers_commander::log::record::DroneTick>,
}

/// Keeps a copy of every record (allocates: not for the allocation test).
#[derive(Clone, Default)]
pub struct RecordingSink {
    pub records: Arc<Mutex<Vec<Rec>>>,
    scratch: Arc<Mutex<Option<Box<coflyers_commander::log::record::TickRecord>>>>,
}

impl TickSink for RecordingSink {
    fn record(
        &mut self,
        fill: &mut dyn FnMut(&mut coflyers_commander::log::record::TickRecord),
    ) -> bool {
        let mut scratch = self.scratch.lock().unwrap();
        let rec =
            scratch.get_or_insert_with(|| Box::new(coflyers_commander::commander::blank_record()));
        fill(rec);
        self.records.lock().unwrap().push(Rec {
            tick: rec.tick,
            generation: rec.plugin_generation,
            events: rec.events,
            plugin_ran: rec.plugin_ran != 0,
            rows: rec.drones().to_vec(),
        });
        true
    }
}

/// Collects the control side's log events.
#[derive(Default)]
pub struct Events(pub Mutex<Vec<coflyers_commander::log::event::LogEvent>>);

impl coflyers_commander::commander::EventSink for Events {
    fn event(&self, e: coflyers_commander::log::event::LogEvent) {
        self.0.lock().unwrap().push(e);
    }
}

impl Events {
    pub fn all(&self) -> Vec<coflyers_commander::log::event::LogEvent> {
        self.0.lock().unwrap().clone()
    }
}
