//! What the loop counts and publishes: tick outcome, run report, loop counters, snapshot.

use coflyers_wire::link::{LinkStats, PeerStatus};

use crate::modes::Mode;
use crate::rt::RtReport;
use crate::rt::hist::{Histogram, Summary};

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
