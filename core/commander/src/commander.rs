//! The commander's loop: poll the fleet links, run the plugin, apply the flight modes and the
//! safety filter, send the commands, log the tick. [`Commander::tick`] is the whole
//! allocation-free body (callable from a test thread), a sequence of named steps;
//! [`Commander::run`] sets up real-time scheduling and calls it at the configured rate.
//! [`CommanderControl`] is the handle the control plane uses (it implements
//! [`crate::control::api::ControlApi`]). [`Commander::builder`] makes one.

mod builder;
mod control;
mod environment;
mod error;
mod sink;
mod stats;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, MutexGuard};
use std::time::Duration;

use coflyers_abi::{AgentObservation, ErrorText, RandomSource, UpperCommand};
use coflyers_wire::link::{CommanderLink, PeerStatus};
use coflyers_wire::message::{DroneCommand, DroneState};

use crate::config::CommanderConfig;
use crate::log::record::TickRecord;
use crate::modes::{DroneMode, Mode, ModeSettings, Setpoint, plugin_setpoint};
use crate::poses::{PoseHealth, PoseTable};
use crate::random::PluginRandom;
use crate::rt::{PeriodicTimer, TickTime};
use crate::safety::{DroneView, SafetyFilter};
use crate::slot::{LoopAck, PluginSlot, error_text};

pub use builder::{CommanderBuilder, FleetLink, InitialPlugin};
pub use control::CommanderControl;
pub use environment::{Environment, ViewDigest, arena_box, plugin_capacity};
pub use error::CommanderError;
pub use sink::{NullSink, TickSink, blank_record};
pub use stats::{DroneSnap, FleetSnap, LoopStats, RunReport, Snapshot, TickOutcome};

pub use crate::slot::{EventSink, PluginFactory};

/// Set in a [`TickRecord`] row's `observation.flags` when the drone was left out of the plugin
/// input that tick (no pose yet, or lost); replay skips such rows.
pub const OBS_EXCLUDED: u32 = 1 << 31;

struct FleetRt {
    link: Box<dyn CommanderLink>,
    rows: Vec<usize>,
    commands: Vec<DroneCommand>,
    peer: PeerStatus,
}

/// One drone: what the loop keeps about it and what it decided for it this tick.
#[derive(Clone, Copy, Debug)]
struct DroneRow {
    id: u32,
    /// Index of its fleet.
    fleet: usize,
    mode: DroneMode,
    health: PoseHealth,
    /// Its row of the plugin input (also logged; `OBS_EXCLUDED` if left out).
    observation: AgentObservation,
    /// The plugin's command this tick (default if the plugin did not run for it).
    plugin_command: UpperCommand,
    /// That command, checked and mapped onto the wire catalogue.
    plugin_setpoint: Option<Setpoint>,
    /// What was sent this tick.
    sent: DroneCommand,
    /// Ticks at which the pose was stale or lost.
    stale_ticks: u64,
    /// Largest pose age seen while a pose was known, s.
    max_age_s: f64,
}

/// The plugin's input and output, compact (only the drones it flies this tick, in id order).
struct PluginBuffers {
    agents: Vec<AgentObservation>,
    /// Row of each agent.
    agent_row: Vec<usize>,
    out: Vec<UpperCommand>,
}

impl PluginBuffers {
    fn new(n: usize) -> Self {
        Self {
            agents: Vec::with_capacity(n),
            agent_row: Vec::with_capacity(n),
            out: vec![UpperCommand::default(); n],
        }
    }
}

/// The safety filter's slices, one entry per row.
struct SafetyBuffers {
    views: Vec<DroneView>,
    setpoints: Vec<Setpoint>,
    flags: Vec<u32>,
}

impl SafetyBuffers {
    fn new(n: usize) -> Self {
        Self {
            views: vec![DroneView::default(); n],
            setpoints: vec![Setpoint::default(); n],
            flags: vec![0; n],
        }
    }
}

/// What the plugin step left for the record.
#[derive(Clone, Copy)]
struct PluginRun {
    ran: bool,
    generation: u32,
    rng_draws: u64,
    /// Digests of the environment and lidar it was handed (zero if it did not run).
    digest: ViewDigest,
}

/// The commander: fleets, poses, plugin slot, modes, safety filter, statistics.
pub struct Commander {
    config: CommanderConfig,
    period_s: f64,
    settings: ModeSettings,
    fleets: Vec<FleetRt>,
    /// One per drone, in id order.
    rows: Vec<DroneRow>,
    /// Row of each drone id (`usize::MAX` = not flown).
    row_of: Box<[usize]>,
    poses: PoseTable,
    env: Environment,
    random: PluginRandom,
    slot: PluginSlot,
    plugin_io: PluginBuffers,
    safety_io: SafetyBuffers,
    safety: SafetyFilter,
    sink: Box<dyn TickSink>,
    tick: u64,
    /// Monotonic time of the last tick, ns.
    last_mono_ns: u64,
    fault_active: bool,
    stats: LoopStats,
    control: Arc<CommanderControl>,
}

impl Commander {
    /// Starts building a commander with `config`.
    pub fn builder(config: CommanderConfig) -> CommanderBuilder {
        CommanderBuilder::new(config)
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
        self.control.drone_ids()
    }

    /// The mode of `drone`, if it is flown.
    pub fn mode_of(&self, drone: u32) -> Option<Mode> {
        self.row(drone).map(|r| self.rows[r].mode.mode())
    }

    /// The command last sent to `drone`.
    pub fn last_sent(&self, drone: u32) -> Option<&DroneCommand> {
        self.row(drone).map(|r| &self.rows[r].sent)
    }

    /// The safety flags of `drone`'s last command.
    pub fn last_safety_flags(&self, drone: u32) -> Option<u32> {
        self.row(drone).map(|r| self.safety_io.flags[r])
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

    fn row(&self, drone: u32) -> Option<usize> {
        self.row_of
            .get(drone as usize)
            .copied()
            .filter(|&r| r != usize::MAX)
    }

    /// A plugin fault affects only the drones it flies.
    fn plugin_fallback(&mut self, r: usize) {
        let row = &mut self.rows[r];
        if row.mode.mode() == Mode::Algorithm {
            row.mode.fall_back(self.poses.state(row.id));
        }
    }

    /// One tick at `now`: poll, control requests, plugin, modes, safety, send, log, status.
    /// Allocation-free.
    pub fn tick(&mut self, now: TickTime) -> TickOutcome {
        let tick = self.tick;
        let time_s = tick as f64 * self.period_s;
        self.last_mono_ns = now.monotonic_ns;
        let mut events = self.count_timing(now);
        if tick > 0 {
            // The dynamic obstacles move on the loop's clock, one step per period, as the
            // simulator moves them one step per motion step.
            self.env.advance(time_s, self.period_s);
        }
        events |= self.poll_links(now);
        events |= self.service_control(tick);
        events |= self.gather_plugin_input(now);
        let (run, plugin_events) = self.run_plugin(tick, time_s);
        events |= plugin_events;
        self.update_modes();
        self.safety.filter(
            self.period_s,
            &self.safety_io.views,
            &mut self.safety_io.setpoints,
            &mut self.safety_io.flags,
        );
        self.send_commands(tick, now);
        let duration_ns = coflyers_wire::clock::monotonic_ns().saturating_sub(now.monotonic_ns);
        self.stats.tick_duration.record(duration_ns);
        self.stats.ticks += 1;
        self.record_tick(tick, time_s, now, duration_ns, events, run);
        if tick.is_multiple_of(self.config.status_every_ticks as u64) {
            self.publish_status();
        }
        self.tick += 1;
        TickOutcome {
            tick,
            events,
            plugin_ran: run.ran,
            stop: self.control.shutdown_requested(),
        }
    }

    /// Overrun and lateness counters of this tick's wake-up.
    fn count_timing(&mut self, now: TickTime) -> u32 {
        self.stats.lateness.record_signed(now.lateness_ns);
        if now.overrun {
            self.stats.overruns += 1;
            self.stats.missed_periods += now.missed;
            TickRecord::EVENT_OVERRUN
        } else {
            0
        }
    }

    /// Polls every fleet link and keeps the newest state per drone; counts states naming a
    /// drone of another fleet. `EVENT_LINK` if a peer's status changed.
    fn poll_links(&mut self, now: TickTime) -> u32 {
        let mut events = 0;
        for (fi, f) in self.fleets.iter_mut().enumerate() {
            let poses = &mut self.poses;
            let (row_of, rows) = (&self.row_of, &self.rows);
            let mut foreign = 0;
            let polled = f.link.poll(now.unix_ns, &mut |s: &DroneState| match row_of
                .get(s.drone as usize)
                .copied()
            {
                Some(r) if r != usize::MAX && rows[r].fleet == fi => {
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
                events |= TickRecord::EVENT_LINK;
            }
        }
        events
    }

    /// Control requests (swap, parameters, flight commands). A drone that starts a takeoff
    /// keeps the takeoff height set at that moment.
    fn service_control(&mut self, tick: u64) -> u32 {
        self.settings.takeoff_height_m = self.control.takeoff_height_m();
        let rows = &mut self.rows;
        let poses = &self.poses;
        let height_m = self.settings.takeoff_height_m;
        self.slot.service(tick, &mut |cmd, mask| {
            for row in rows.iter_mut() {
                if mask.contains(row.id) && row.mode.apply(cmd, poses.state(row.id)) {
                    row.mode.latch_takeoff_height(height_m);
                }
            }
        })
    }

    /// Pose health of every drone, and the plugin input in drone-id order (drones with a fresh
    /// or stale pose). `EVENT_LINK` if a drone became lost or found again.
    fn gather_plugin_input(&mut self, now: TickTime) -> u32 {
        let mut events = 0;
        self.plugin_io.agents.clear();
        self.plugin_io.agent_row.clear();
        for (r, row) in self.rows.iter_mut().enumerate() {
            let link_lost = self.fleets[row.fleet].peer == PeerStatus::Lost;
            let h = self.poses.health(
                row.id,
                now.monotonic_ns,
                self.config.stale_after_s,
                self.config.lost_after_s,
                link_lost,
            );
            let was_lost = row.health == PoseHealth::Lost;
            if (h == PoseHealth::Lost) != was_lost && row.health != PoseHealth::NoPose {
                events |= TickRecord::EVENT_LINK;
            }
            row.health = h;
            if matches!(h, PoseHealth::Stale | PoseHealth::Lost) {
                row.stale_ticks += 1;
            }
            if let Some(age) = self.poses.age_s(row.id, now.monotonic_ns) {
                row.max_age_s = row.max_age_s.max(age);
            }
            let mut obs = observation(row.id, self.poses.state(row.id));
            if h == PoseHealth::Stale {
                obs.flags |= AgentObservation::FLAG_STALE;
            }
            if row.mode.mode() != Mode::Algorithm {
                obs.flags |= AgentObservation::FLAG_INACTIVE;
            }
            if matches!(h, PoseHealth::Fresh | PoseHealth::Stale) {
                self.plugin_io.agents.push(obs);
                self.plugin_io.agent_row.push(r);
            } else {
                obs.flags |= OBS_EXCLUDED;
            }
            row.observation = obs;
            row.plugin_setpoint = None;
            row.plugin_command = UpperCommand::default();
        }
        events
    }

    /// Steps the plugin on the gathered input (if any drone has a pose) and checks its
    /// commands; a fault sends the affected drones to their fallback and may revert the slot.
    fn run_plugin(&mut self, tick: u64, time_s: f64) -> (PluginRun, u32) {
        let mut run = PluginRun {
            ran: !self.plugin_io.agents.is_empty(),
            generation: self.slot.generation(),
            rng_draws: self.random.draws(),
            digest: ViewDigest::default(),
        };
        if !run.ran {
            self.fault_active = false;
            return (run, 0);
        }
        let n = self.plugin_io.agents.len();
        let out = &mut self.plugin_io.out[..n];
        out.fill(UpperCommand::default());
        self.env.scan(&self.plugin_io.agents);
        let (env, lidar) = self.env.views();
        // SAFETY: the views point into `self.env`, which outlives this call; the lidar holds
        // ranges for at least `n` agents (checked when the commander was built).
        run.digest = unsafe { ViewDigest::of(&env, lidar.as_ref(), n) };
        let result = self.slot.instance().step(
            time_s,
            self.period_s,
            &self.plugin_io.agents,
            &env,
            lidar.as_ref(),
            RandomSource::lend(&mut self.random),
            out,
        );
        let fault = match result {
            Ok(()) => self.take_plugin_commands(n),
            Err(e) => {
                for r in 0..self.rows.len() {
                    self.plugin_fallback(r);
                }
                Some((error_text(format_args!("{e}")), None))
            }
        };
        let mut events = 0;
        if let Some((reason, drone)) = fault {
            events |= TickRecord::EVENT_FAULT;
            self.stats.faults += 1;
            if !self.fault_active {
                self.slot.ack(LoopAck::Fault {
                    tick,
                    drone,
                    message: reason,
                });
            }
            if self.slot.revert(tick, &reason) {
                events |= TickRecord::EVENT_REVERT;
                self.stats.reverts += 1;
            }
        }
        self.fault_active = fault.is_some();
        (run, events)
    }

    /// Takes the plugin's `n` commands into their rows; returns the first fault (reason and
    /// drone), if a command could not be sent.
    fn take_plugin_commands(&mut self, n: usize) -> Option<(ErrorText, Option<u32>)> {
        let mut fault = None;
        for k in 0..n {
            let r = self.plugin_io.agent_row[k];
            let c = self.plugin_io.out[k];
            self.rows[r].plugin_command = c;
            match plugin_setpoint(&c) {
                Ok(Some(sp)) => self.rows[r].plugin_setpoint = Some(sp),
                Ok(None) => self.plugin_fallback(r),
                Err(f) => {
                    if fault.is_none() {
                        let mut reason = ErrorText::default();
                        reason.set(f.message());
                        fault = Some((reason, Some(self.rows[r].id)));
                    }
                    self.plugin_fallback(r);
                }
            }
        }
        fault
    }

    /// Advances every drone's mode and fills the safety filter's inputs.
    fn update_modes(&mut self) {
        let io = &mut self.safety_io;
        for (r, row) in self.rows.iter_mut().enumerate() {
            let state = self.poses.state(row.id);
            io.setpoints[r] = row.mode.update(
                &self.settings,
                state,
                row.health,
                row.plugin_setpoint.as_ref(),
            );
            io.views[r] = match state {
                Some(s) if matches!(row.health, PoseHealth::Fresh | PoseHealth::Stale) => {
                    DroneView {
                        position_m: s.position_m,
                        velocity_mps: s.velocity_mps,
                        known: true,
                    }
                }
                _ => DroneView::default(),
            };
        }
    }

    /// Sends every drone of every fleet its filtered setpoint, then a heartbeat.
    fn send_commands(&mut self, tick: u64, now: TickTime) {
        for (row, sp) in self.rows.iter_mut().zip(&self.safety_io.setpoints) {
            let mut values = [0.0; 16];
            values[..4].copy_from_slice(&sp.values);
            row.sent = DroneCommand {
                drone: row.id,
                kind: sp.kind,
                tick,
                stamp_ns: now.unix_ns,
                values,
            };
        }
        for f in self.fleets.iter_mut() {
            for (k, &r) in f.rows.iter().enumerate() {
                f.commands[k] = self.rows[r].sent;
            }
            if f.link.send(&f.commands, now.unix_ns).is_err() {
                self.stats.link_errors += 1;
            }
            if f.link.heartbeat(now.unix_ns).is_err() {
                self.stats.link_errors += 1;
            }
        }
    }

    /// Hands the tick's record to the sink (counted as dropped if it has no room).
    fn record_tick(
        &mut self,
        tick: u64,
        time_s: f64,
        now: TickTime,
        duration_ns: u64,
        events: u32,
        run: PluginRun,
    ) {
        let rows = &self.rows;
        let flags = &self.safety_io.flags;
        let poses = &self.poses;
        let period_s = self.period_s;
        let recorded = self.sink.record(&mut |rec: &mut TickRecord| {
            rec.tick = tick;
            rec.time_s = time_s;
            rec.dt_s = period_s;
            rec.stamp_ns = now.unix_ns;
            rec.lateness_ns = now.lateness_ns;
            rec.duration_ns = duration_ns;
            rec.plugin_generation = run.generation;
            rec.events = events;
            rec.rng_draws = run.rng_draws;
            rec.n_drones = rows.len() as u32;
            rec.plugin_ran = run.ran as u32;
            rec.obstacles_digest = run.digest.obstacles;
            rec.shills_digest = run.digest.shills;
            rec.lidar_digest = run.digest.lidar;
            for ((out, row), &flags) in rec.drones.iter_mut().zip(rows).zip(flags) {
                out.observation = row.observation;
                out.pose_age_s = poses.age_s(row.id, now.monotonic_ns).unwrap_or(f64::NAN);
                out.plugin_command = row.plugin_command;
                out.sent = row.sent;
                out.mode = row.mode.mode() as u32;
                out.safety_flags = flags;
                let state = poses.state(row.id);
                out.bridge_flags = state.map_or(0, |s| s.flags);
                out.battery_frac = state.map_or(f32::NAN, |s| s.battery_frac as f32);
            }
        });
        if !recorded {
            self.stats.records_dropped += 1;
        }
    }

    /// The status snapshot for the control plane, without waiting.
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
        for (row, d) in self.rows.iter().zip(s.drones.iter_mut()) {
            let st = self.poses.state(row.id);
            *d = DroneSnap {
                id: row.id,
                mode: row.mode.mode(),
                pose_age_s: self.poses.age_s(row.id, now).unwrap_or(f64::NAN),
                lost: row.health == PoseHealth::Lost,
                position_m: st.map_or([0.0; 3], |s| s.position_m),
                battery_frac: st.map_or(f64::NAN, |s| s.battery_frac),
                bridge_flags: st.map_or(0, |s| s.flags),
                stale_ticks: row.stale_ticks,
                max_age_s: row.max_age_s,
                rejected_states: self.poses.rejected(row.id),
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

/// A drone's plugin input row from its newest state (zero pose before any).
fn observation(id: u32, state: Option<&DroneState>) -> AgentObservation {
    let mut obs = AgentObservation {
        id,
        ..Default::default()
    };
    if let Some(s) = state {
        obs.position_m = s.position_m;
        obs.velocity_mps = s.velocity_mps;
        obs.acceleration_mps2 = s.acceleration_mps2;
        obs.attitude_rad = s.attitude_rad;
    }
    obs
}
