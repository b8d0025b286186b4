//! Where the loop's tick records go: the [`TickSink`] trait and a [`NullSink`] for tests.

use coflyers_wire::message::MAX_DRONES;

use crate::log::record::TickRecord;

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
        obstacles_digest: 0,
        shills_digest: 0,
        lidar_digest: 0,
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
