//! The loop's counters and the one counters line (every 5 s and at stop).

use std::fmt::Write;

use coflyers_wire::link::{LinkStats, PeerStatus};
use coflyers_wire::timer::TickTime;

/// How often the counters line is written while the loop runs, ns.
pub const COUNTERS_PERIOD_NS: u64 = 5_000_000_000;

/// Counters of the loop since start. Plain numbers; updated without allocating.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks whose deadline had passed by a period or more (the previous tick ran long).
    pub overruns: u64,
    /// Deadlines skipped because they had passed.
    pub missed: u64,
    /// Largest wake-up lateness after a deadline, ns.
    pub lateness_max_ns: u64,
    /// Sum of the lateness of every tick, ns (mean = sum / ticks).
    pub lateness_sum_ns: u64,
    /// Wake-ups on socket readiness between ticks.
    pub ready_wakes: u64,
    /// Commands received for the fleet's drones.
    pub commands: u64,
    /// Commands received during the stop (not applied: the stop policy lands).
    pub commands_after_stop: u64,
    /// States published.
    pub states: u64,
    /// Silence holds started.
    pub silence_holds: u64,
    /// Silence landings started.
    pub silence_lands: u64,
}

impl Counters {
    /// Accounts one tick's timing.
    pub fn tick(&mut self, t: &TickTime) {
        self.ticks += 1;
        self.overruns += u64::from(t.overrun);
        self.missed += t.missed;
        let late = t.lateness_ns.max(0) as u64;
        self.lateness_max_ns = self.lateness_max_ns.max(late);
        self.lateness_sum_ns += late;
    }

    /// Mean lateness, µs.
    pub fn lateness_mean_us(&self) -> f64 {
        if self.ticks == 0 {
            0.0
        } else {
            self.lateness_sum_ns as f64 / self.ticks as f64 * 1e-3
        }
    }

    /// The counters line (without the device's part): loop timing, commands, watchdog, link.
    pub fn line(
        &self,
        t_s: f64,
        flying: usize,
        failsafe: usize,
        link: Option<(LinkStats, PeerStatus)>,
    ) -> String {
        let mut s = format!(
            "t={t_s:.0}s flying {flying} failsafe {failsafe} | ticks {} overruns {} missed {} late max {:.0} µs mean {:.0} µs | cmds {} (after stop {}) states {} | silence holds {} lands {}",
            self.ticks,
            self.overruns,
            self.missed,
            self.lateness_max_ns as f64 * 1e-3,
            self.lateness_mean_us(),
            self.commands,
            self.commands_after_stop,
            self.states,
            self.silence_holds,
            self.silence_lands,
        );
        match link {
            Some((l, peer)) => {
                let peer = match peer {
                    PeerStatus::Waiting => "waiting",
                    PeerStatus::Alive => "alive",
                    PeerStatus::Lost => "lost",
                };
                let _ = write!(
                    s,
                    " | link sent {} accepted {} rejected {} peer {peer}",
                    l.sent,
                    l.accepted,
                    l.rejected()
                );
            }
            None => s.push_str(" | no link"),
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_is_accounted_per_tick() {
        let mut c = Counters::default();
        c.tick(&TickTime {
            lateness_ns: 3_000,
            ..TickTime::default()
        });
        c.tick(&TickTime {
            lateness_ns: 1_000,
            overrun: true,
            missed: 2,
            ..TickTime::default()
        });
        assert_eq!((c.ticks, c.overruns, c.missed), (2, 1, 2));
        assert_eq!(c.lateness_max_ns, 3_000);
        assert_eq!(c.lateness_mean_us(), 2.0);
        let line = c.line(5.0, 1, 0, None);
        assert!(
            line.contains("ticks 2 overruns 1 missed 2 late max 3 µs mean 2 µs"),
            "{line}"
        );
    }
}
