//! The replay rule of the CoFlyers package links, per drone and port.
//!
//! The package is unauthenticated and carries an 8-bit sequence and a sender timestamp of no
//! common unit (s, ms or ns, or constantly 0: spec §1.3). Neither can carry a long replay
//! window alone. The rule:
//!
//! * **Anchor.** A package is accepted if its sequence is 1..=[`FORWARD_WINDOW`] ahead of the
//!   newest accepted one (mod 256) and its timestamp is not older than that package's. So an
//!   old package (a replay, whatever its sequence) is refused while the stream's timestamps
//!   increase, and a package far ahead (a forgery with sequence +100) is refused without
//!   moving the anchor: the real stream is not disturbed.
//! * **Resynchronisation on evidence.** Refused packages that form a consistent stream of
//!   their own — [`RESYNC_PACKAGES`] in a row, each 1..=[`FORWARD_WINDOW`] ahead of the one
//!   before, timestamps not decreasing, the first not older than the package accepted before
//!   the newest — take over as the anchor. This recovers the real sender after a single
//!   forged package inside the window was accepted (its timestamp far ahead would otherwise
//!   silence the real stream), and after a loss burst longer than the window; a replay of
//!   recorded packages cannot do it while timestamps increase (they are older).
//! * **Restart.** After the peer timeout without an accepted package, anything is accepted
//!   (a restarted peer starts its sequence and clock anew).
//!
//! Limits, honestly: the link has no authentication by design (it is the original protocol).
//! An attacker who can send from the peer's address can inject a package that fits the window
//! (one forged pose) and can take the stream over by sending a consistent stream of their own.
//! For streams whose timestamps do not increase (PX4's battery package is stamped 0) the
//! protection against replays is the sequence window alone: a package recorded 256 − k
//! packages ago (k ≤ [`FORWARD_WINDOW`]) fits it. Use the authenticated framing where this
//! matters.

/// How far ahead of the newest accepted sequence a package may be (covers loss bursts and
/// the Tello bridge's step of 2).
pub const FORWARD_WINDOW: u8 = 32;

/// Refused packages in a consistent row that move the anchor.
pub const RESYNC_PACKAGES: u32 = 4;

/// One accepted or candidate package: sequence and timestamp.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Mark {
    seq: u8,
    timestamp: f64,
}

impl Mark {
    /// True if `next` may follow this package: 1..=FORWARD_WINDOW ahead, not older.
    fn followed_by(&self, next: Mark) -> bool {
        let ahead = next.seq.wrapping_sub(self.seq);
        // A NaN timestamp compares as "not older": the sequence alone decides.
        let older = next.timestamp.partial_cmp(&self.timestamp) == Some(std::cmp::Ordering::Less);
        (1..=FORWARD_WINDOW).contains(&ahead) && !older
    }
}

/// What [`SeqWindow::check`] decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Fresh: accept it (then call [`SeqWindow::accept`]).
    Fresh,
    /// A replay, a duplicate or out of the window: refuse it.
    Refused,
}

/// The replay window of one drone's stream on one port (see the module doc).
#[derive(Clone, Copy, Debug, Default)]
pub struct SeqWindow {
    /// Newest accepted package and when (receive time, ns).
    newest: Option<(Mark, u64)>,
    /// The accepted package before the newest.
    before: Option<Mark>,
    /// Refused packages forming a consistent stream: the latest of them and how many.
    candidate: Option<(Mark, u32)>,
}

impl SeqWindow {
    /// Judges a package `(seq, timestamp)` received at `now_ns`; `timeout_ns` is the peer
    /// timeout. A refused package may advance the resynchronisation candidate, so this takes
    /// `&mut self`; an accepted one changes nothing until [`SeqWindow::accept`].
    pub fn check(&mut self, seq: u8, timestamp: f64, now_ns: u64, timeout_ns: u64) -> Verdict {
        let mark = Mark { seq, timestamp };
        let Some((newest, at_ns)) = self.newest else {
            return Verdict::Fresh;
        };
        if now_ns.saturating_sub(at_ns) > timeout_ns || newest.followed_by(mark) {
            return Verdict::Fresh;
        }
        if self.resync_evidence(mark) {
            return Verdict::Fresh;
        }
        Verdict::Refused
    }

    /// Counts a refused package towards resynchronisation; true once the evidence suffices.
    fn resync_evidence(&mut self, mark: Mark) -> bool {
        let count = match self.candidate {
            Some((last, n)) if last.followed_by(mark) => n + 1,
            _ => {
                // A new candidate stream may not start older than the package accepted
                // before the newest (a replay of recorded packages is older still).
                let floor = self.before.or(self.newest.map(|(m, _)| m));
                if floor.is_some_and(|f| mark.timestamp < f.timestamp) {
                    self.candidate = None;
                    return false;
                }
                1
            }
        };
        self.candidate = Some((mark, count));
        count >= RESYNC_PACKAGES
    }

    /// Records an accepted package (after [`SeqWindow::check`] said [`Verdict::Fresh`] and
    /// the package passed every other check).
    pub fn accept(&mut self, seq: u8, timestamp: f64, now_ns: u64) {
        self.before = self.newest.map(|(m, _)| m);
        self.newest = Some((Mark { seq, timestamp }, now_ns));
        self.candidate = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: u64 = 1_000_000_000;

    fn run(w: &mut SeqWindow, seq: u8, ts: f64, now: u64) -> bool {
        let fresh = w.check(seq, ts, now, T) == Verdict::Fresh;
        if fresh {
            w.accept(seq, ts, now);
        }
        fresh
    }

    #[test]
    fn forward_in_window_and_not_older_is_fresh() {
        let mut w = SeqWindow::default();
        assert!(run(&mut w, 200, 10.0, 0));
        assert!(!run(&mut w, 200, 10.0, 1), "duplicate");
        assert!(!run(&mut w, 199, 9.9, 1), "older");
        assert!(!run(
            &mut w,
            200u8.wrapping_add(FORWARD_WINDOW + 1),
            11.0,
            1
        ));
        assert!(run(&mut w, 201, 10.1, 1));
        assert!(run(&mut w, 201u8.wrapping_add(FORWARD_WINDOW), 10.2, 2));
        // Wraps.
        let mut w = SeqWindow::default();
        assert!(run(&mut w, 255, 1.0, 0));
        assert!(run(&mut w, 0, 1.1, 1));
        assert!(run(&mut w, 2, 1.2, 2));
        // In the sequence window but stamped older: a replay.
        assert!(!run(&mut w, 3, 1.15, 3));
        // A restarted peer after silence.
        assert!(run(&mut w, 250, 0.0, 3 + T + 1));
    }

    #[test]
    fn a_package_from_180_earlier_is_refused_and_the_stream_goes_on() {
        let mut w = SeqWindow::default();
        let mut recorded = Vec::new();
        for k in 0..400u32 {
            let (seq, ts) = (k as u8, f64::from(k) * 0.01);
            recorded.push((seq, ts));
            assert!(run(&mut w, seq, ts, u64::from(k)));
            if k >= 180 && k % 7 == 0 {
                let (s, t) = recorded[(k - 180) as usize];
                assert!(!run(&mut w, s, t, u64::from(k)), "replay of {s} at {k}");
            }
        }
    }

    #[test]
    fn one_forged_package_far_ahead_does_not_silence_the_real_stream() {
        let mut w = SeqWindow::default();
        for k in 0..50u32 {
            assert!(run(&mut w, k as u8, f64::from(k), 0));
        }
        assert!(!run(&mut w, 49 + 100, 49.5, 0), "seq +100 refused");
        for k in 50..100u32 {
            assert!(run(&mut w, k as u8, f64::from(k), 0), "real package {k}");
        }
    }

    #[test]
    fn a_forged_package_inside_the_window_costs_at_most_the_resync_count() {
        let mut w = SeqWindow::default();
        for k in 0..50u32 {
            assert!(run(&mut w, k as u8, f64::from(k), 0));
        }
        // Forged: the next sequence, a timestamp far in the future.
        assert!(
            run(&mut w, 50, 1e30, 0),
            "fits the window: accepted (one pose)"
        );
        let mut dropped = 0;
        for k in 50..120u32 {
            if !run(&mut w, k as u8, f64::from(k), 0) {
                dropped += 1;
            }
        }
        assert_eq!(dropped, RESYNC_PACKAGES - 1);
    }

    #[test]
    fn a_replayed_recorded_stream_cannot_resynchronise() {
        let mut w = SeqWindow::default();
        for k in 0..300u32 {
            assert!(run(&mut w, k as u8, f64::from(k), 0));
        }
        // Ten recorded packages from 180 earlier, in a row.
        for k in 120..130u32 {
            assert!(!run(&mut w, k as u8, f64::from(k), 0));
        }
        assert!(run(&mut w, 44, 300.0, 0), "the real stream goes on");
    }
}
