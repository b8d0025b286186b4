//! Running a mission: a thread beside the loop that issues each step through the commander's
//! control API (the same calls the control socket makes), waits on the loop's status snapshot
//! and logs each step as a flight-log event. Never touches the loop itself.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::file::{Action, Mission, Step};
use crate::commander::{CommanderControl, EventSink, Snapshot};
use crate::control::api::{ControlApi, Drones, FlightCommand, PluginRequest};
use crate::log::event::LogEvent;
use crate::modes::Mode;
use coflyers_wire::message::DroneState;

/// How often the runner looks at the status snapshot.
const POLL: Duration = Duration::from_millis(10);

/// How a mission ended.
#[derive(Clone, Debug, PartialEq)]
pub struct MissionReport {
    /// Steps completed.
    pub steps_done: usize,
    /// Drones on the ground at the end (mode idle), ids.
    pub landed: Vec<u32>,
    /// Drones that are not, with their mode.
    pub not_landed: Vec<(u32, Mode)>,
    /// The step that failed, if one did (the runner then landed every drone).
    pub failure: Option<String>,
}

impl MissionReport {
    /// Every step done and every drone landed.
    pub fn success(&self) -> bool {
        self.failure.is_none() && self.not_landed.is_empty()
    }

    /// One line for the operator.
    pub fn summary(&self) -> String {
        let mut s = if let Some(f) = &self.failure {
            format!("mission failed: {f}")
        } else {
            format!("mission done ({} steps)", self.steps_done)
        };
        if self.not_landed.is_empty() {
            s.push_str(&format!("; all {} drones landed", self.landed.len()));
        } else {
            let names: Vec<String> = self
                .not_landed
                .iter()
                .map(|(id, m)| format!("{id} ({})", m.name()))
                .collect();
            s.push_str(&format!("; not landed: {}", names.join(", ")));
        }
        s
    }
}

/// Runs missions against one commander.
pub struct MissionRunner<'a> {
    control: &'a CommanderControl,
    events: Option<&'a dyn EventSink>,
    stop: &'a AtomicBool,
}

/// Why a step could not complete.
type StepFailure = String;

impl<'a> MissionRunner<'a> {
    /// A runner on `control`; `events` receives one [`LogEvent::Mission`] per step; `stop`
    /// (e.g. Ctrl-C) aborts between polls.
    pub fn new(
        control: &'a CommanderControl,
        events: Option<&'a dyn EventSink>,
        stop: &'a AtomicBool,
    ) -> Self {
        Self {
            control,
            events,
            stop,
        }
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Acquire) || self.control.shutdown_requested()
    }

    /// Runs every step in order. A failing step (or a stop) lands every drone; the report
    /// then names the step and the drones that did not land within the mission's timeout.
    pub fn run(&self, mission: &Mission) -> MissionReport {
        let mut failure = None;
        let mut done = 0;
        for (i, step) in mission.steps.iter().enumerate() {
            if self.stopped() {
                failure = Some("stopped before the mission ended".to_string());
                break;
            }
            self.log(i, step, "start");
            match self.step(mission, step) {
                Ok(()) => {
                    self.log(i, step, "done");
                    done += 1;
                }
                Err(e) => {
                    self.log(i, step, &format!("failed: {e}"));
                    let place = if step.line > 0 {
                        format!("{}:{}", mission.source, step.line)
                    } else {
                        mission.source.clone()
                    };
                    failure = Some(format!(
                        "{place}: step {} (`{}`): {e}",
                        i + 1,
                        step.action.name()
                    ));
                    break;
                }
            }
        }
        if failure.is_some() && !self.control.shutdown_requested() {
            // Bring everyone down; what does not land is named below.
            let _ = self.control.flight(FlightCommand::Land, &Drones::All);
            let _ = self.wait_for(mission.timeout_s, |s| landed(s, &Drones::All));
        }
        let snap = self.control.snapshot();
        let (mut landed, mut not_landed) = (Vec::new(), Vec::new());
        for d in &snap.drones {
            if d.mode == Mode::Idle {
                landed.push(d.id);
            } else {
                not_landed.push((d.id, d.mode));
            }
        }
        MissionReport {
            steps_done: done,
            landed,
            not_landed,
            failure,
        }
    }

    fn log(&self, index: usize, step: &Step, what: &str) {
        if let Some(sink) = self.events {
            sink.event(LogEvent::Mission {
                tick: self.control.snapshot().tick,
                step: index as u32 + 1,
                line: step.line as u32,
                action: step.action.name().to_string(),
                drones: step.drones.clone(),
                status: what.to_string(),
            });
        }
    }

    fn step(&self, mission: &Mission, step: &Step) -> Result<(), StepFailure> {
        let drones = &step.drones;
        match &step.action {
            Action::Takeoff { height_m } => {
                // Bridges and their devices may come up after the commander: no takeoff
                // before every drone of the set has a valid pose.
                self.wait_for(mission.timeout_s, |s| posed(s, drones))
                    .map_err(|_| "not every drone has a valid pose".to_string())?;
                if let Some(h) = height_m {
                    self.control.set_takeoff_height(*h)?;
                }
                self.control.flight(FlightCommand::Takeoff, drones)?;
                self.wait_for(mission.timeout_s, |s| {
                    let rows = selected(s, drones);
                    !rows.clone().any(|m| m == Mode::TakingOff) && rows.into_iter().count() > 0
                })
                .map_err(|s| not_yet(&s, drones, Mode::TakingOff, "at height"))?;
                let s = self.control.snapshot();
                if !selected(&s, drones).any(|m| m == Mode::Hover) {
                    return Err("no drone reached the takeoff height".into());
                }
                Ok(())
            }
            Action::Wait { s } => self.hold(*s),
            Action::Fly { s } => {
                self.control.flight(FlightCommand::Algorithm, drones)?;
                self.hold(*s)?;
                self.control.flight(FlightCommand::Hover, drones)
            }
            Action::Hover { s } => {
                self.control.flight(FlightCommand::Hover, drones)?;
                self.hold(*s)
            }
            Action::Swap {
                plugin,
                params,
                handover,
            } => self
                .control
                .swap(&PluginRequest {
                    plugin: plugin.clone(),
                    params: params.clone(),
                    handover: *handover,
                })
                .map(|_| ()),
            Action::SetParams { params } => self.control.set_params(params),
            Action::Land => {
                self.control.flight(FlightCommand::Land, drones)?;
                self.wait_for(mission.timeout_s, |s| landed(s, drones))
                    .map_err(|s| not_yet(&s, drones, Mode::Idle, "landed"))
                    .map(|_| ())
            }
        }
    }

    /// Waits `s` seconds of loop time (ticks of the snapshot).
    fn hold(&self, s: f64) -> Result<(), StepFailure> {
        let rate = self.control.rate_hz();
        let start = self.control.snapshot().tick;
        let ticks = (s * rate).round() as u64;
        // Bounded in wall time too, in case the loop stalls: twice the loop time plus a margin.
        let limit = 2.0 * s + 5.0;
        self.wait_for(limit, |snap| snap.tick >= start + ticks)
            .map(|_| ())
            .map_err(|snap| {
                format!(
                    "the loop advanced {} of {ticks} ticks in {limit:.0} s",
                    snap.tick.saturating_sub(start)
                )
            })
    }

    /// Polls the snapshot until `done` holds (`Ok`) or `timeout_s` passes (`Err` with the last
    /// snapshot); a stop ends the wait as a timeout.
    fn wait_for(
        &self,
        timeout_s: f64,
        done: impl Fn(&Snapshot) -> bool,
    ) -> Result<(), Box<Snapshot>> {
        let start = Instant::now();
        loop {
            let s = self.control.snapshot();
            if done(&s) {
                return Ok(());
            }
            if self.stopped() || start.elapsed().as_secs_f64() > timeout_s {
                return Err(Box::new(s));
            }
            std::thread::sleep(POLL);
        }
    }
}

/// The modes of the drones `drones` selects.
fn selected<'s>(s: &'s Snapshot, drones: &'s Drones) -> impl Iterator<Item = Mode> + Clone + 's {
    s.drones
        .iter()
        .filter(move |d| match drones {
            Drones::All => true,
            Drones::Ids(ids) => ids.contains(&d.id),
        })
        .map(|d| d.mode)
}

/// Every selected drone has a pose the bridge calls valid.
fn posed(s: &Snapshot, drones: &Drones) -> bool {
    let bad = DroneState::FLAG_LOST | DroneState::FLAG_POSE_INVALID;
    s.drones
        .iter()
        .filter(|d| match drones {
            Drones::All => true,
            Drones::Ids(ids) => ids.contains(&d.id),
        })
        .all(|d| d.pose_age_s.is_finite() && !d.lost && d.bridge_flags & bad == 0)
}

/// Every selected drone is down (idle) or out of the mission's hands (emergency).
fn landed(s: &Snapshot, drones: &Drones) -> bool {
    selected(s, drones).all(|m| matches!(m, Mode::Idle | Mode::Emergency))
}

/// "drones 1 (taking_off), 4 (fallback) not at height within the timeout".
fn not_yet(s: &Snapshot, drones: &Drones, _pending: Mode, what: &str) -> String {
    let names: Vec<String> = s
        .drones
        .iter()
        .filter(|d| match drones {
            Drones::All => true,
            Drones::Ids(ids) => ids.contains(&d.id),
        })
        .filter(|d| match what {
            "landed" => d.mode != Mode::Idle,
            _ => d.mode == Mode::TakingOff,
        })
        .map(|d| format!("{} ({})", d.id, d.mode.name()))
        .collect();
    format!("drones {} not {what} within the timeout", names.join(", "))
}
