//! The control plane's handle on a running commander.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use coflyers_wire::link::PeerStatus;
use coflyers_wire::message::DroneState;

use super::{EventSink, Snapshot};
use crate::control::api::{
    ControlApi, DroneStatus, Drones, FleetStatus, FlightCommand, PluginRequest, Status,
};
use crate::slot::{DroneMask, SwapHandle};

/// The control plane's handle on a commander (Send + Sync; implements [`ControlApi`]).
pub struct CommanderControl {
    pub(super) swap: SwapHandle,
    pub(super) snapshot: Mutex<Snapshot>,
    pub(super) shutdown: AtomicBool,
    pub(super) realtime: AtomicBool,
    pub(super) rate_hz: f64,
    pub(super) drone_ids: Vec<u32>,
    pub(super) row_fleet: Vec<usize>,
    pub(super) fleet_names: Vec<String>,
    pub(super) link_names: Vec<String>,
    /// Height of the next takeoff, m (`f64` bits; read by the loop at every tick).
    pub(super) takeoff_height_bits: AtomicU64,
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

    /// Waits until the loop publishes its next snapshot (bounded by the control timeout).
    fn wait_for_snapshot(&self) {
        let seen = self.snapshot().tick;
        let end = std::time::Instant::now() + self.swap.timeout();
        while self.snapshot().tick == seen && std::time::Instant::now() < end {
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
    }

    /// The loop rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Sets the height later takeoffs climb to, m (a drone keeps the height it took off to).
    pub fn set_takeoff_height(&self, height_m: f64) -> Result<(), String> {
        if !(height_m.is_finite() && height_m > 0.0) {
            return Err(format!("takeoff height {height_m} m: must be > 0"));
        }
        self.takeoff_height_bits
            .store(height_m.to_bits(), Ordering::Release);
        Ok(())
    }

    /// The height of the next takeoff, m.
    pub fn takeoff_height_m(&self) -> f64 {
        f64::from_bits(self.takeoff_height_bits.load(Ordering::Acquire))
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
            protocol_version: crate::control::PROTOCOL_VERSION,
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

    /// Returns once the loop applied the command and published a status snapshot after it,
    /// so that a `status` that follows shows the new modes.
    fn flight(&self, command: FlightCommand, drones: &Drones) -> Result<(), String> {
        let id = self.request_flight(command, drones)?;
        self.swap.wait(id)?;
        self.wait_for_snapshot();
        Ok(())
    }

    fn shutdown(&self) -> Result<(), String> {
        self.shutdown.store(true, Ordering::Release);
        Ok(())
    }
}
