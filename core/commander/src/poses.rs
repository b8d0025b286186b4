//! The newest state of every drone, indexed by global drone id, with the time it arrived.

use coflyers_wire::message::{DroneState, MAX_DRONES};

/// How much a drone's pose can be trusted at a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseHealth {
    /// No state has arrived yet.
    NoPose,
    /// Younger than the staleness limit.
    Fresh,
    /// Older than `stale_after_s`: flagged, the drone falls back.
    Stale,
    /// Older than `lost_after_s`, reported lost (or its pose invalid) by its bridge, or its
    /// fleet link is lost.
    Lost,
}

/// One drone's row.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseEntry {
    pub state: DroneState,
    /// When it arrived, `CLOCK_MONOTONIC` ns (0 = never).
    pub received_ns: u64,
    /// True once a state has arrived.
    pub known: bool,
}

/// Largest |coordinate| of a position accepted, m. Far beyond any arena, small enough that
/// every plugin's arithmetic (cell grids, squared distances) stays well-behaved: a state
/// beyond it is a corrupt or hostile value, not a place a drone can be.
pub const MAX_ABS_POSITION_M: f64 = 1.0e5;
/// Largest |velocity component| accepted, m/s.
pub const MAX_ABS_VELOCITY_MPS: f64 = 300.0;
/// Largest |acceleration component| accepted, m/s².
pub const MAX_ABS_ACCELERATION_MPS2: f64 = 1000.0;
/// Largest |attitude angle| accepted, rad (unwrapped yaw may exceed π, not this).
pub const MAX_ABS_ATTITUDE_RAD: f64 = 1000.0;

/// Why [`PoseTable::update`] refused a state that names a drone of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseReject {
    /// A NaN or infinite field.
    NonFinite,
    /// Finite but beyond the physical bounds (`MAX_ABS_*`).
    OutOfBounds,
    /// A battery fraction outside 0..=1 (NaN, i.e. unknown, is accepted).
    Battery,
    /// Older than the state held.
    OutOfOrder,
}

/// The check of one state against the physical bounds, before any plugin sees it.
pub fn check_state(state: &DroneState) -> Result<(), PoseReject> {
    if !state.is_finite() {
        return Err(PoseReject::NonFinite);
    }
    let within = |v: &[f64; 3], limit: f64| v.iter().all(|x| x.abs() <= limit);
    if !(within(&state.position_m, MAX_ABS_POSITION_M)
        && within(&state.velocity_mps, MAX_ABS_VELOCITY_MPS)
        && within(&state.acceleration_mps2, MAX_ABS_ACCELERATION_MPS2)
        && within(&state.attitude_rad, MAX_ABS_ATTITUDE_RAD))
    {
        return Err(PoseReject::OutOfBounds);
    }
    let b = state.battery_frac;
    if !b.is_nan() && !(0.0..=1.0).contains(&b) {
        return Err(PoseReject::Battery);
    }
    Ok(())
}

/// Fixed table of `MAX_DRONES` rows; updates never allocate.
pub struct PoseTable {
    rows: Box<[PoseEntry]>,
    /// States refused per drone id (non-finite, out of bounds, bad battery, out of order);
    /// pre-allocated, one per row.
    rejected: Box<[u64]>,
    /// States dropped because they were older than the one held.
    pub out_of_order: u64,
    /// States naming a drone id outside the table.
    pub out_of_range: u64,
    /// States with a NaN or infinite field (links drop these already).
    pub non_finite: u64,
    /// Finite states beyond the physical bounds.
    pub out_of_bounds: u64,
    /// States with a battery fraction outside 0..=1.
    pub bad_battery: u64,
}

impl Default for PoseTable {
    fn default() -> Self {
        Self::new()
    }
}

impl PoseTable {
    /// An empty table.
    pub fn new() -> Self {
        Self {
            rows: vec![PoseEntry::default(); MAX_DRONES].into_boxed_slice(),
            rejected: vec![0; MAX_DRONES].into_boxed_slice(),
            out_of_order: 0,
            out_of_range: 0,
            non_finite: 0,
            out_of_bounds: 0,
            bad_battery: 0,
        }
    }

    /// Keeps `state` if it passes [`check_state`] and is at least as new (by its stamp) as
    /// the one held. Returns true if it was kept; a refusal is counted, per drone too.
    pub fn update(&mut self, state: &DroneState, now_ns: u64) -> bool {
        let Some(row) = self.rows.get_mut(state.drone as usize) else {
            self.out_of_range += 1;
            return false;
        };
        let order = if row.known && state.stamp_ns < row.state.stamp_ns {
            Err(PoseReject::OutOfOrder)
        } else {
            Ok(())
        };
        let verdict = check_state(state).and(order);
        if let Err(why) = verdict {
            self.count(state.drone as usize, why);
            return false;
        }
        row.state = *state;
        row.received_ns = now_ns;
        row.known = true;
        true
    }

    fn count(&mut self, row: usize, why: PoseReject) {
        match why {
            PoseReject::NonFinite => self.non_finite += 1,
            PoseReject::OutOfBounds => self.out_of_bounds += 1,
            PoseReject::Battery => self.bad_battery += 1,
            PoseReject::OutOfOrder => self.out_of_order += 1,
        }
        if let Some(n) = self.rejected.get_mut(row) {
            *n += 1;
        }
    }

    /// States of `drone` refused so far (0 for an id outside the table).
    pub fn rejected(&self, drone: u32) -> u64 {
        self.rejected.get(drone as usize).copied().unwrap_or(0)
    }

    /// The row of `drone`, if the id is in range.
    pub fn get(&self, drone: u32) -> Option<&PoseEntry> {
        self.rows.get(drone as usize)
    }

    /// The newest state of `drone`, if one has arrived.
    pub fn state(&self, drone: u32) -> Option<&DroneState> {
        self.get(drone).filter(|r| r.known).map(|r| &r.state)
    }

    /// Seconds since the newest state of `drone` arrived; `None` if none has.
    pub fn age_s(&self, drone: u32, now_ns: u64) -> Option<f64> {
        self.get(drone)
            .filter(|r| r.known)
            .map(|r| now_ns.saturating_sub(r.received_ns) as f64 * 1e-9)
    }

    /// Health of `drone` at `now_ns` given the limits and whether its fleet link is lost.
    pub fn health(
        &self,
        drone: u32,
        now_ns: u64,
        stale_after_s: f64,
        lost_after_s: f64,
        link_lost: bool,
    ) -> PoseHealth {
        let Some(row) = self.get(drone).filter(|r| r.known) else {
            return PoseHealth::NoPose;
        };
        let age = now_ns.saturating_sub(row.received_ns) as f64 * 1e-9;
        if link_lost
            || age > lost_after_s
            || row.state.flags & DroneState::FLAG_LOST != 0
            || row.state.flags & DroneState::FLAG_POSE_INVALID != 0
        {
            PoseHealth::Lost
        } else if age > stale_after_s {
            PoseHealth::Stale
        } else {
            PoseHealth::Fresh
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(drone: u32, stamp_ns: u64, flags: u32) -> DroneState {
        DroneState {
            drone,
            stamp_ns,
            flags,
            position_m: [drone as f64, 0.0, 1.0],
            ..Default::default()
        }
    }

    #[test]
    fn keeps_the_newest_and_ages_it() {
        let mut t = PoseTable::new();
        assert_eq!(t.health(3, 0, 0.1, 1.0, false), PoseHealth::NoPose);
        assert!(t.update(&state(3, 100, 0), 1_000_000_000));
        assert!(
            !t.update(&state(3, 99, 0), 1_100_000_000),
            "older stamp dropped"
        );
        assert_eq!(t.out_of_order, 1);
        assert!(!t.update(&state(MAX_DRONES as u32, 1, 0), 0));
        assert_eq!(t.out_of_range, 1);
        let mut nan = state(3, 200, 0);
        nan.velocity_mps[1] = f64::NAN;
        assert!(!t.update(&nan, 1_000_000_000));
        assert_eq!(t.non_finite, 1);
        let age = t.age_s(3, 1_050_000_000).unwrap();
        assert!((age - 0.05).abs() < 1e-12);
        assert_eq!(
            t.health(3, 1_050_000_000, 0.1, 1.0, false),
            PoseHealth::Fresh
        );
        assert_eq!(
            t.health(3, 1_200_000_000, 0.1, 1.0, false),
            PoseHealth::Stale
        );
        assert_eq!(
            t.health(3, 2_100_000_000, 0.1, 1.0, false),
            PoseHealth::Lost
        );
        assert_eq!(t.health(3, 1_050_000_000, 0.1, 1.0, true), PoseHealth::Lost);
        t.update(&state(3, 101, DroneState::FLAG_LOST), 1_060_000_000);
        assert_eq!(
            t.health(3, 1_060_000_000, 0.1, 1.0, false),
            PoseHealth::Lost
        );
    }
}
