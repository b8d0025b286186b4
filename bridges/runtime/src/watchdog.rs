//! The one commander-silence watchdog of every bridge.
//!
//! Per drone, armed by the first command the drone receives (of any kind, NONE included):
//! * silent for `silence_hover_s` while flying → [`Action::Hold`] (the device holds it);
//! * silent for `silence_land_s` while flying → [`Action::Land`];
//! * while a silence failsafe is in force the drone's state carries `FLAG_FAILSAFE`.
//!
//! When FLAG_FAILSAFE clears: at the next command for the drone (the commander is back), or
//! when the drone is no longer flying (the landing it caused is confirmed, or the drone came
//! down otherwise). In the second case the watchdog is also disarmed until the next command,
//! so a landed drone carries no stale failsafe into the next commander's flight, and a bridge
//! left running between two commanders does not poison the second one's takeoff.

/// What the watchdog asks of the device for one drone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Hold the position (commander silent for `silence_hover_s`).
    Hold,
    /// Land (commander silent for `silence_land_s`).
    Land,
}

/// Where one drone's silence failsafe stands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Phase {
    #[default]
    Normal,
    Holding,
    Landing,
}

#[derive(Clone, Copy, Debug, Default)]
struct Row {
    heard_ns: Option<u64>,
    phase: Phase,
}

/// Silence failsafes of one fleet's drones (fixed capacity: allocates only in `new`).
#[derive(Clone, Debug)]
pub struct Watchdog {
    ids: Vec<u32>,
    rows: Vec<Row>,
    hover_ns: u64,
    land_ns: u64,
    /// Silence holds started.
    pub holds: u64,
    /// Silence landings started.
    pub lands: u64,
}

impl Watchdog {
    /// For `ids` (any order), with the two silence times (0 < hover < land, validated by
    /// [`crate::Settings`]).
    pub fn new(ids: &[u32], silence_hover_s: f64, silence_land_s: f64) -> Self {
        let mut ids = ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        Self {
            rows: vec![Row::default(); ids.len()],
            ids,
            hover_ns: (silence_hover_s * 1e9) as u64,
            land_ns: (silence_land_s * 1e9) as u64,
            holds: 0,
            lands: 0,
        }
    }

    fn row(&mut self, drone: u32) -> Option<&mut Row> {
        let i = self.ids.binary_search(&drone).ok()?;
        Some(&mut self.rows[i])
    }

    /// A command for `drone` arrived at `now_ns` (monotonic): the commander is alive.
    pub fn heard(&mut self, drone: u32, now_ns: u64) {
        if let Some(r) = self.row(drone) {
            r.heard_ns = Some(now_ns);
            r.phase = Phase::Normal;
        }
    }

    /// The watchdog's step for `drone`, which is `flying` (per its newest state) at `now_ns`:
    /// the action to take now, at most once per failsafe stage.
    pub fn check(&mut self, drone: u32, flying: bool, now_ns: u64) -> Option<Action> {
        let (hover_ns, land_ns) = (self.hover_ns, self.land_ns);
        let r = self.row(drone)?;
        if !flying {
            if r.phase != Phase::Normal {
                // Down (the landing is confirmed, or it came down otherwise): resolved.
                r.phase = Phase::Normal;
                r.heard_ns = None;
            }
            return None;
        }
        let heard = r.heard_ns?;
        let silent = now_ns.saturating_sub(heard);
        let action = if silent >= land_ns && r.phase != Phase::Landing {
            r.phase = Phase::Landing;
            Action::Land
        } else if silent >= hover_ns && r.phase == Phase::Normal {
            r.phase = Phase::Holding;
            Action::Hold
        } else {
            return None;
        };
        match action {
            Action::Hold => self.holds += 1,
            Action::Land => self.lands += 1,
        }
        Some(action)
    }

    /// True while a silence failsafe is in force for `drone` (its state carries FLAG_FAILSAFE).
    pub fn in_failsafe(&self, drone: u32) -> bool {
        self.ids
            .binary_search(&drone)
            .is_ok_and(|i| self.rows[i].phase != Phase::Normal)
    }

    /// Drones a silence failsafe is in control of.
    pub fn failsafe_count(&self) -> usize {
        self.rows
            .iter()
            .filter(|r| r.phase != Phase::Normal)
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn silence_holds_then_lands_once_each_and_a_command_ends_it() {
        let mut w = Watchdog::new(&[3, 1], 0.5, 3.0);
        // Not armed before the first command.
        assert_eq!(w.check(1, true, 10 * S), None);
        w.heard(1, 10 * S);
        assert_eq!(w.check(1, true, 10 * S + S / 4), None);
        assert_eq!(w.check(1, true, 10 * S + S / 2), Some(Action::Hold));
        assert_eq!(w.check(1, true, 11 * S), None);
        assert!(w.in_failsafe(1) && !w.in_failsafe(3));
        assert_eq!(w.check(1, true, 13 * S), Some(Action::Land));
        assert_eq!(w.check(1, true, 14 * S), None);
        assert_eq!((w.holds, w.lands), (1, 1));
        // The commander is back: failsafe over.
        w.heard(1, 14 * S);
        assert!(!w.in_failsafe(1));
        // Silent long enough to skip the hold: straight to land.
        assert_eq!(w.check(1, true, 20 * S), Some(Action::Land));
    }

    #[test]
    fn a_confirmed_landing_clears_the_failsafe_and_disarms_until_the_next_command() {
        let mut w = Watchdog::new(&[0], 0.5, 3.0);
        w.heard(0, 0);
        assert_eq!(w.check(0, true, 4 * S), Some(Action::Land));
        assert!(w.in_failsafe(0));
        assert_eq!(w.check(0, false, 9 * S), None);
        assert!(!w.in_failsafe(0), "landed: the failsafe is resolved");
        // A new commander's takeoff: the drone flies again and is not poisoned; the watchdog
        // re-arms only with its commands.
        assert_eq!(w.check(0, true, 60 * S), None);
        w.heard(0, 60 * S);
        assert_eq!(w.check(0, true, 60 * S + S / 2), Some(Action::Hold));
    }

    #[test]
    fn unknown_drones_are_ignored() {
        let mut w = Watchdog::new(&[0], 0.5, 3.0);
        w.heard(7, 0);
        assert_eq!(w.check(7, true, 10 * S), None);
        assert!(!w.in_failsafe(7));
    }
}
