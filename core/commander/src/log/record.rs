//! The fixed-size record of one commander tick: everything the plugin was given and everything
//! the commander sent, so that `coflyers replay` can re-run the plugin and compare bit for bit.

use coflyers_abi::{AgentObservation, UpperCommand};
use coflyers_wire::message::{DroneCommand, MAX_DRONES};

/// One drone's row of a tick.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DroneTick {
    /// What the plugin was given for this drone (flags say stale / inactive).
    pub observation: AgentObservation,
    /// Age of the newest pose at the tick, s; NaN if none has arrived yet.
    pub pose_age_s: f64,
    /// What the plugin returned (default if the plugin did not run this tick).
    pub plugin_command: UpperCommand,
    /// What was sent after the flight mode and the safety filter.
    pub sent: DroneCommand,
    /// The drone's flight mode (`modes::Mode as u32`).
    pub mode: u32,
    /// Safety filter interventions, `safety::FLAG_*` bits.
    pub safety_flags: u32,
    /// The bridge's `DroneState::FLAG_*` bits of the newest state at the tick (flying,
    /// pose_invalid, lost, failsafe, battery_low); 0 if no state has arrived.
    pub bridge_flags: u32,
    /// The bridge's battery charge, fraction 0..1 (NaN when unknown or no state yet).
    pub battery_frac: f32,
}

/// One tick. Only the first `n_drones` rows are meaningful (and written to disk).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct TickRecord {
    pub tick: u64,
    /// The plugin's `time_s` input: seconds since the loop started.
    pub time_s: f64,
    /// The plugin's `dt_s` input (the loop period).
    pub dt_s: f64,
    /// Tick start, UNIX-epoch nanoseconds.
    pub stamp_ns: u64,
    /// Wake-up time minus the absolute deadline, ns.
    pub lateness_ns: i64,
    /// Time from wake-up to the commands being sent, ns.
    pub duration_ns: u64,
    /// Which plugin instance ran (increments at every swap and every revert).
    pub plugin_generation: u32,
    /// `EVENT_*` bits.
    pub events: u32,
    /// Words drawn from the plugin's random stream before this tick (replay seeks there).
    pub rng_draws: u64,
    pub n_drones: u32,
    /// 1 if the plugin ran this tick.
    pub plugin_ran: u32,
    /// Digest of the obstacles the plugin was handed (`coflyers_sim::surroundings::ViewDigest`;
    /// 0 if it did not run).
    pub obstacles_digest: u64,
    /// Digest of the shill agents it was handed.
    pub shills_digest: u64,
    /// Digest of the lidar scan it was handed (0 without a lidar).
    pub lidar_digest: u64,
    pub drones: [DroneTick; MAX_DRONES],
}

impl TickRecord {
    /// A new plugin instance took over at this tick.
    pub const EVENT_SWAP: u32 = 1;
    /// The plugin failed (error, panic, NaN); affected drones fell back, previous plugin restored.
    pub const EVENT_FAULT: u32 = 2;
    /// Reverted to the previous plugin at this tick.
    pub const EVENT_REVERT: u32 = 4;
    /// Plugin parameters changed at this tick.
    pub const EVENT_PARAMS: u32 = 8;
    /// The tick started after its deadline had already passed (overrun).
    pub const EVENT_OVERRUN: u32 = 16;
    /// A flight command from the control plane took effect.
    pub const EVENT_CONTROL: u32 = 32;
    /// A drone or a fleet was lost or came back.
    pub const EVENT_LINK: u32 = 64;

    /// The meaningful rows.
    pub fn drones(&self) -> &[DroneTick] {
        &self.drones[..self.n_drones as usize]
    }
}
