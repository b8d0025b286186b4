//! Deterministic replay: re-runs the plugin on a flight log's recorded inputs and compares its
//! commands bit for bit (`f64::to_bits`) with the logged ones.
//!
//! For every tick record with `plugin_ran == 1` the replayer seeks the [`PluginRandom`] stream
//! to the record's `rng_draws`, passes the observations of the rows carrying neither
//! [`DRONE_NOT_IN_PLUGIN`] in `safety_flags` nor [`OBSERVATION_NOT_IN_PLUGIN`] in
//! `observation.flags` (in row order) with the logged `time_s` and `dt_s`, and compares each
//! returned command with the row's `plugin_command`. A failed step on a record that logged
//! [`TickRecord::EVENT_FAULT`] is expected and counted, not a mismatch.
//!
//! Plugin changes follow the log: when a record's `plugin_generation` differs from the running
//! one, a [`LogEvent::PluginSwap`] of that generation creates a new instance through the
//! factory (handing over saved state if `handover`), a [`LogEvent::PluginRevert`] goes back to
//! the instance of its `to_generation`, and without either event a record carrying
//! [`TickRecord::EVENT_REVERT`] goes back to the previous instance. [`LogEvent::Params`] are
//! applied with `set_params` before the first plugin step at or after their tick.
//! Events are matched by generation and tick, not by file position (the control side logs
//! them a little after the loop acted on them).

use std::collections::HashMap;
use std::path::Path;

use coflyers_abi::host::PluginHandle;
use coflyers_abi::{AgentObservation, Capacity, EnvironmentView, RandomSource, UpperCommand};

use crate::log::event::LogEvent;
use crate::log::record::TickRecord;
#[cfg(doc)]
use crate::log::{DRONE_NOT_IN_PLUGIN, OBSERVATION_NOT_IN_PLUGIN};
use crate::log::{FlightLogReader, Frame, LogError, LogHeader, PluginIdentity, row_in_plugin};
use crate::random::PluginRandom;
use coflyers_wire::message::MAX_DRONES;

/// Which plugin the log says to create: the request as recorded (a built-in name or the
/// library path flown, which replay must never load on the log's word) and the identity
/// recorded at flight time (absent for swaps logged without one).
#[derive(Clone, Copy, Debug)]
pub struct PluginSource<'a> {
    pub plugin: &'a str,
    pub identity: Option<&'a PluginIdentity>,
}

/// Creates a plugin instance: (what the log recorded, all parameter values, capacity). The
/// replayer then checks the instance's name and version against the recorded identity.
pub type PluginFactory<'a> =
    dyn FnMut(&PluginSource<'_>, &[f64], Capacity) -> Result<Box<dyn PluginHandle>, String> + 'a;

/// Creates through `factory` and checks the result against the recorded identity.
fn create_checked(
    factory: &mut PluginFactory<'_>,
    source: &PluginSource<'_>,
    params: &[f64],
    capacity: Capacity,
) -> Result<Box<dyn PluginHandle>, String> {
    let mut handle = factory(source, params, capacity)?;
    if let Some(identity) = source.identity {
        identity.check(handle.instance())?;
    }
    Ok(handle)
}

/// Most shill agents a replayed log may ask the plugin to hold.
pub const MAX_REPLAY_SHILLS: usize = 1 << 16;

/// Most mismatches kept in a report (all are counted).
pub const MAX_MISMATCHES: usize = 1000;

/// Bytes of saved plugin state a handover can carry.
pub const HANDOVER_BYTES: usize = 1 << 20;

/// One value the replayed plugin computed differently from the log.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    pub tick: u64,
    /// Global drone id (the row's observation id).
    pub drone: u32,
    /// `mode`, a command row name such as `velocity_mps[0]`, or `step_error`.
    pub field: &'static str,
    pub logged: f64,
    pub replayed: f64,
}

/// Outcome of a replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayReport {
    /// Tick records read.
    pub ticks: u64,
    /// Records on which the plugin was stepped.
    pub plugin_ticks: u64,
    /// The first [`MAX_MISMATCHES`] mismatches.
    pub mismatches: Vec<Mismatch>,
    /// All mismatches, including those not kept.
    pub mismatch_count: u64,
    pub first_mismatch: Option<Mismatch>,
    /// Plugin steps that failed where the log recorded a fault too (expected).
    pub expected_faults: u64,
    /// The log ended in a torn frame.
    pub torn_tail: bool,
}

/// Why a replay could not run (mismatches are not errors: they are in the report).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error("tick {tick}: creating plugin `{plugin}` (generation {generation}) failed: {message}")]
    Create {
        tick: u64,
        generation: u32,
        plugin: String,
        message: String,
    },
    #[error("tick {tick}: plugin generation {generation} has no swap or revert event in the log")]
    UnknownGeneration { tick: u64, generation: u32 },
    #[error("tick {tick}: {what} for generation {generation} failed: {message}")]
    Plugin {
        tick: u64,
        generation: u32,
        what: &'static str,
        message: String,
    },
    #[error(
        "the log header asks for a plugin capacity of {max_agents} agents and {max_shills} \
         shills; replay allows at most {MAX_DRONES} and {MAX_REPLAY_SHILLS}"
    )]
    HeaderCapacity {
        max_agents: usize,
        max_shills: usize,
    },
    #[error("tick {tick}: {n} drones exceed the plugin capacity of {capacity}")]
    Capacity {
        tick: u64,
        n: usize,
        capacity: usize,
    },
}

/// Names of the compared command fields: the control mode, then the 12 rows.
const ROW_FIELDS: [&str; 12] = [
    "position_m[0]",
    "position_m[1]",
    "position_m[2]",
    "yaw_rad",
    "velocity_mps[0]",
    "velocity_mps[1]",
    "velocity_mps[2]",
    "yaw_rate_radps",
    "acceleration_mps2[0]",
    "acceleration_mps2[1]",
    "acceleration_mps2[2]",
    "yaw_acceleration_radps2",
];

struct Swap {
    plugin: String,
    identity: Option<PluginIdentity>,
    params: Vec<f64>,
    handover: bool,
}

/// Replays tick records one at a time (see the module doc). [`replay`] drives it from a file.
pub struct Replayer<'a> {
    env: &'a EnvironmentView,
    factory: &'a mut PluginFactory<'a>,
    capacity: Capacity,
    rng: PluginRandom,
    generation: u32,
    current: Box<dyn PluginHandle>,
    /// Instances swapped out, oldest first, with their generations.
    previous: Vec<(u32, Box<dyn PluginHandle>)>,
    swaps: HashMap<u32, Swap>,
    reverts: HashMap<u32, u32>,
    /// (tick, generation, values, applied), sorted by tick.
    params: Vec<(u64, u32, Vec<f64>, bool)>,
    /// Entries before this index are applied or moot.
    next_params: usize,
    /// No record seen yet.
    first: bool,
    observations: Vec<AgentObservation>,
    rows: Vec<usize>,
    commands: Vec<UpperCommand>,
    state: Vec<u8>,
    report: ReplayReport,
}

impl<'a> Replayer<'a> {
    /// Creates the initial plugin from the header (`plugin`, `plugin_params`, capacity
    /// `max_agents` / `max_shills`, or the drone count if `max_agents` is 0) and indexes the
    /// events. `seed` seeds the plugin's random stream (normally `header.rng_seed`).
    pub fn new(
        header: &LogHeader,
        events: &[LogEvent],
        env: &'a EnvironmentView,
        factory: &'a mut PluginFactory<'a>,
        seed: u64,
    ) -> Result<Self, ReplayError> {
        let capacity = Capacity {
            max_agents: if header.max_agents == 0 {
                header.drone_ids.len().max(1)
            } else {
                header.max_agents
            },
            max_shills: header.max_shills,
        };
        if capacity.max_agents > MAX_DRONES || capacity.max_shills > MAX_REPLAY_SHILLS {
            return Err(ReplayError::HeaderCapacity {
                max_agents: capacity.max_agents,
                max_shills: capacity.max_shills,
            });
        }
        let source = PluginSource {
            plugin: &header.plugin,
            identity: Some(&header.plugin_identity),
        };
        let current = create_checked(factory, &source, &header.plugin_params, capacity).map_err(
            |message| ReplayError::Create {
                tick: 0,
                generation: header.plugin_generation,
                plugin: header.plugin.clone(),
                message,
            },
        )?;
        let mut swaps = HashMap::new();
        let mut reverts = HashMap::new();
        let mut params = Vec::new();
        for e in events {
            match e {
                LogEvent::PluginSwap {
                    generation,
                    plugin,
                    params,
                    handover,
                    identity,
                    ..
                } => {
                    swaps.insert(
                        *generation,
                        Swap {
                            plugin: plugin.clone(),
                            identity: identity.clone(),
                            params: params.clone(),
                            handover: *handover,
                        },
                    );
                }
                LogEvent::PluginRevert {
                    generation,
                    to_generation,
                    ..
                } => {
                    reverts.insert(*generation, *to_generation);
                }
                LogEvent::Params {
                    generation,
                    tick,
                    values,
                } => params.push((*tick, *generation, values.clone(), false)),
                _ => {}
            }
        }
        params.sort_by_key(|p| p.0);
        let n = capacity.max_agents;
        Ok(Self {
            env,
            factory,
            capacity,
            rng: PluginRandom::new(seed),
            generation: header.plugin_generation,
            current,
            previous: Vec::new(),
            swaps,
            reverts,
            params,
            next_params: 0,
            first: true,
            observations: Vec::with_capacity(n),
            rows: Vec::with_capacity(n),
            commands: Vec::with_capacity(n),
            state: vec![0; HANDOVER_BYTES],
            report: ReplayReport::default(),
        })
    }

    fn switch_to(&mut self, rec: &TickRecord) -> Result<(), ReplayError> {
        let g = rec.plugin_generation;
        let tick = rec.tick;
        if let Some(swap) = self.swaps.remove(&g) {
            let source = PluginSource {
                plugin: &swap.plugin,
                identity: swap.identity.as_ref(),
            };
            let mut new = create_checked(self.factory, &source, &swap.params, self.capacity)
                .map_err(|message| ReplayError::Create {
                    tick,
                    generation: g,
                    plugin: swap.plugin.clone(),
                    message,
                })?;
            if swap.handover {
                let plugin_err = |what, e: coflyers_abi::host::HostError| ReplayError::Plugin {
                    tick,
                    generation: g,
                    what,
                    message: e.to_string(),
                };
                let saved = self
                    .current
                    .instance()
                    .save_state(&mut self.state)
                    .map_err(|e| plugin_err("save_state", e))?;
                if let Some(len) = saved {
                    new.instance()
                        .restore_state(&self.state[..len])
                        .map_err(|e| plugin_err("restore_state", e))?;
                }
            }
            let old = std::mem::replace(&mut self.current, new);
            self.previous.push((self.generation, old));
        } else {
            let back = match self.reverts.remove(&g) {
                Some(to) => self.previous.iter().rposition(|(pg, _)| *pg == to),
                None if rec.events & TickRecord::EVENT_REVERT != 0 => {
                    self.previous.len().checked_sub(1)
                }
                None => None,
            };
            let Some(i) = back else {
                return Err(ReplayError::UnknownGeneration {
                    tick,
                    generation: g,
                });
            };
            let (_, inst) = self.previous.remove(i);
            let old = std::mem::replace(&mut self.current, inst);
            self.previous.push((self.generation, old));
        }
        self.generation = g;
        Ok(())
    }

    fn mismatch(&mut self, m: Mismatch) {
        self.report.mismatch_count += 1;
        if self.report.first_mismatch.is_none() {
            self.report.first_mismatch = Some(m.clone());
        }
        if self.report.mismatches.len() < MAX_MISMATCHES {
            self.report.mismatches.push(m);
        }
    }

    /// Applies the parameter events up to `tick` that belong to the running generation.
    fn apply_params(&mut self, tick: u64) -> Result<(), ReplayError> {
        let mut i = self.next_params;
        while i < self.params.len() && self.params[i].0 <= tick {
            let (_, g, values, applied) = &mut self.params[i];
            if !*applied && *g == self.generation {
                *applied = true;
                self.current
                    .instance()
                    .set_params(values)
                    .map_err(|e| ReplayError::Plugin {
                        tick,
                        generation: *g,
                        what: "set_params",
                        message: e.to_string(),
                    })?;
            }
            i += 1;
        }
        Ok(())
    }

    /// Replays one tick record.
    pub fn step_record(&mut self, rec: &TickRecord) -> Result<(), ReplayError> {
        self.report.ticks += 1;
        let g = rec.plugin_generation;
        if std::mem::take(&mut self.first)
            && g != self.generation
            && !self.swaps.contains_key(&g)
            && !self.reverts.contains_key(&g)
        {
            // The header's initial generation number disagrees with the loop's numbering:
            // the first record names the initial instance.
            self.generation = g;
        }
        // Parameters set at a tick boundary apply to the instance running then: the old one
        // before a swap at this tick, the new one after.
        self.apply_params(rec.tick)?;
        if g != self.generation {
            self.switch_to(rec)?;
            self.apply_params(rec.tick)?;
        }
        // Everything up to this tick is now applied or belongs to a generation that is gone
        // (generation numbers are never reused).
        while self.next_params < self.params.len() && self.params[self.next_params].0 <= rec.tick {
            self.next_params += 1;
        }
        if rec.plugin_ran != 1 {
            return Ok(());
        }
        self.observations.clear();
        self.rows.clear();
        for (i, row) in rec.drones().iter().enumerate() {
            if row_in_plugin(row) {
                self.observations.push(row.observation);
                self.rows.push(i);
            }
        }
        let n = self.observations.len();
        if n > self.capacity.max_agents {
            return Err(ReplayError::Capacity {
                tick: rec.tick,
                n,
                capacity: self.capacity.max_agents,
            });
        }
        self.commands.clear();
        self.commands.resize(n, UpperCommand::default());
        self.rng.seek(rec.rng_draws);
        self.report.plugin_ticks += 1;
        let result = self.current.instance().step(
            rec.time_s,
            rec.dt_s,
            &self.observations,
            self.env,
            None,
            RandomSource::lend(&mut self.rng),
            &mut self.commands,
        );
        if result.is_err() {
            if rec.events & TickRecord::EVENT_FAULT != 0 {
                self.report.expected_faults += 1;
            } else {
                let drone = self.observations.first().map_or(u32::MAX, |o| o.id);
                self.mismatch(Mismatch {
                    tick: rec.tick,
                    drone,
                    field: "step_error",
                    logged: 0.0,
                    replayed: f64::NAN,
                });
            }
            return Ok(());
        }
        for k in 0..n {
            let row = &rec.drones[self.rows[k]];
            let (logged, replayed) = (row.plugin_command, self.commands[k]);
            let drone = row.observation.id;
            if logged.mode != replayed.mode {
                self.mismatch(Mismatch {
                    tick: rec.tick,
                    drone,
                    field: "mode",
                    logged: f64::from(logged.mode.0),
                    replayed: f64::from(replayed.mode.0),
                });
            }
            let (lr, rr) = (logged.rows(), replayed.rows());
            for f in 0..12 {
                if lr[f].to_bits() != rr[f].to_bits() {
                    self.mismatch(Mismatch {
                        tick: rec.tick,
                        drone,
                        field: ROW_FIELDS[f],
                        logged: lr[f],
                        replayed: rr[f],
                    });
                }
            }
        }
        Ok(())
    }

    /// The report so far.
    pub fn report(&self) -> &ReplayReport {
        &self.report
    }

    /// Ends the replay.
    pub fn finish(self) -> ReplayReport {
        self.report
    }
}

/// Replays the log at `path` (two passes: events first, then ticks). `seed` overrides the
/// header's `rng_seed` when given.
pub fn replay<'a>(
    path: &Path,
    env: &'a EnvironmentView,
    factory: &'a mut PluginFactory<'a>,
    seed: Option<u64>,
) -> Result<ReplayReport, ReplayError> {
    let (header, events) = FlightLogReader::read_events(path)?;
    let seed = seed.unwrap_or(header.rng_seed);
    let mut replayer = Replayer::new(&header, &events, env, factory, seed)?;
    let (_, mut reader) = FlightLogReader::open(path)?;
    while let Some(frame) = reader.next_frame()? {
        if let Frame::Tick(rec) = frame {
            replayer.step_record(rec)?;
        }
    }
    let mut report = replayer.finish();
    report.torn_tail = reader.torn_tail();
    Ok(report)
}
