//! The absolute-deadline periodic timer shared by the commander's loop and the bridge runtime:
//! deadlines on `CLOCK_MONOTONIC` (`clock_nanosleep` with `TIMER_ABSTIME` through
//! [`crate::clock::sleep_until_monotonic_ns`]), an optional spin of the last microseconds, and
//! missed periods skipped instead of burst.

use crate::clock::{monotonic_ns, sleep_until_monotonic_ns, unix_ns};

/// The times of one tick, as the timer (or a test) hands them to a loop.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickTime {
    /// Wake-up time, `CLOCK_MONOTONIC` ns.
    pub monotonic_ns: u64,
    /// Wake-up time, UNIX-epoch ns (for the wire).
    pub unix_ns: u64,
    /// Wake-up minus the absolute deadline, ns.
    pub lateness_ns: i64,
    /// The deadline had already passed before sleeping.
    pub overrun: bool,
    /// Deadlines skipped because they had passed.
    pub missed: u64,
}

impl TickTime {
    /// The clocks now, on time.
    pub fn now() -> Self {
        Self {
            monotonic_ns: monotonic_ns(),
            unix_ns: unix_ns(),
            ..Self::default()
        }
    }
}

/// Sleeps to `deadline_ns`, resuming after signals (a loop's stop comes through its flag).
pub fn sleep_until(deadline_ns: u64) {
    while sleep_until_monotonic_ns(deadline_ns) {}
}

/// A fixed-rate timer on absolute `CLOCK_MONOTONIC` deadlines.
#[derive(Clone, Debug)]
pub struct PeriodicTimer {
    period_ns: u64,
    spin_ns: u64,
    next_ns: u64,
}

impl PeriodicTimer {
    /// First deadline one period from now.
    pub fn new(period_ns: u64, spin_ns: u64) -> Self {
        Self::starting_at(monotonic_ns() + period_ns, period_ns, spin_ns)
    }

    /// First deadline at `first_deadline_ns` (`CLOCK_MONOTONIC`).
    pub fn starting_at(first_deadline_ns: u64, period_ns: u64, spin_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            spin_ns: spin_ns.min(period_ns),
            next_ns: first_deadline_ns,
        }
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The next deadline, ns.
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// Sleeps until the next deadline (spinning the last `spin_ns`) and returns the wake-up.
    /// If it has already passed, returns at once with `overrun` set, skipping every passed
    /// deadline but the newest (lateness is measured against that one).
    pub fn wait(&mut self) -> TickTime {
        let now = monotonic_ns();
        if now >= self.next_ns {
            return self.passed(now);
        }
        let deadline = self.next_ns;
        if self.spin_ns > 0 {
            sleep_until(deadline - self.spin_ns);
            while monotonic_ns() < deadline {
                std::hint::spin_loop();
            }
        } else {
            sleep_until(deadline);
        }
        self.woke(monotonic_ns())
    }

    /// For a loop that waits by other means (e.g. `epoll` until the deadline): the tick if the
    /// next deadline has come at `now_ns`, the timer then moved on. `overrun` is set when the
    /// deadline had passed by a whole period or more (the previous tick ran long); later
    /// deadlines that passed are skipped and counted in `missed`.
    pub fn due(&mut self, now_ns: u64) -> Option<TickTime> {
        if now_ns < self.next_ns {
            return None;
        }
        if now_ns - self.next_ns >= self.period_ns {
            return Some(self.passed(now_ns));
        }
        Some(self.woke(now_ns))
    }

    /// The deadline had passed before waiting: skip to the newest passed one.
    fn passed(&mut self, now: u64) -> TickTime {
        let behind = (now - self.next_ns) / self.period_ns;
        let deadline = self.next_ns + behind * self.period_ns;
        self.next_ns = deadline + self.period_ns;
        TickTime {
            monotonic_ns: now,
            unix_ns: unix_ns(),
            lateness_ns: (now - deadline) as i64,
            overrun: true,
            missed: behind,
        }
    }

    /// Woke at `woke` for the next deadline.
    fn woke(&mut self, woke: u64) -> TickTime {
        let deadline = self.next_ns;
        self.next_ns = deadline + self.period_ns;
        TickTime {
            monotonic_ns: woke,
            unix_ns: unix_ns(),
            lateness_ns: woke as i64 - deadline as i64,
            overrun: false,
            missed: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timer_never_wakes_before_its_deadline_and_skips_missed_periods() {
        let period = 2_000_000;
        let mut t = PeriodicTimer::new(period, 0);
        for _ in 0..5 {
            let d = t.next_deadline_ns();
            let w = t.wait();
            assert!(w.monotonic_ns >= d && w.lateness_ns >= 0);
        }
        // Fall 3.5 periods behind: one immediate tick, 3 missed, no burst.
        let d = t.next_deadline_ns();
        while monotonic_ns() < d + 3 * period + period / 2 {
            std::hint::spin_loop();
        }
        let w = t.wait();
        assert!(w.overrun);
        assert!(w.missed >= 3, "{w:?}");
        assert!(t.next_deadline_ns() > w.monotonic_ns);
        let w2 = t.wait();
        assert!(!w2.overrun || w2.missed == 0 || w2.monotonic_ns > w.monotonic_ns);
    }

    #[test]
    fn spin_tail_still_wakes_at_or_after_the_deadline() {
        let mut t = PeriodicTimer::new(1_000_000, 200_000);
        for _ in 0..5 {
            let d = t.next_deadline_ns();
            let w = t.wait();
            assert!(w.monotonic_ns >= d);
        }
    }

    #[test]
    fn due_ticks_only_at_a_deadline_and_skips_what_passed() {
        let mut t = PeriodicTimer::starting_at(1_000, 100, 0);
        assert_eq!(t.due(999), None);
        let w = t.due(1_010).unwrap();
        assert_eq!((w.lateness_ns, w.overrun, w.missed), (10, false, 0));
        assert_eq!(t.next_deadline_ns(), 1_100);
        // 3.5 periods late: one tick, 3 missed, the next deadline after now.
        let w = t.due(1_450).unwrap();
        assert_eq!((w.lateness_ns, w.overrun, w.missed), (50, true, 3));
        assert_eq!(t.next_deadline_ns(), 1_500);
        assert_eq!(t.due(1_499), None);
    }
}
