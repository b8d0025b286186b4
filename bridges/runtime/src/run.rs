//! The loop every bridge runs: absolute deadlines, `mio::Poll` on the device's sockets between
//! them, the commander link, the silence watchdog, the counters line and the stop policy.

use std::time::Duration;

use anyhow::{Context, Result};
use coflyers_wire::clock::monotonic_ns;
use coflyers_wire::link::{BridgeLink, PeerStatus};
use coflyers_wire::message::{DroneState, MAX_FLEET_DRONES};
use coflyers_wire::timer::{PeriodicTimer, TickTime, sleep_until};
use tracing::{info, warn};

use crate::counters::{COUNTERS_PERIOD_NS, Counters};
use crate::device::{Device, Now, Sources};
use crate::settings::Settings;
use crate::signals::StopSignal;
use crate::watchdog::{Action, Watchdog};

/// The last stretch before a deadline is slept with `clock_nanosleep` (epoll's timeout has
/// millisecond resolution and rounds up), ns.
const POLL_TAIL_NS: u64 = 2_000_000;
/// Readiness events handled per wake-up.
const EVENTS: usize = 64;

/// How a loop ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StopReport {
    /// Drones that were flying when the stop began (all confirmed landed).
    pub landed: Vec<u32>,
    /// The final counters.
    pub counters: Counters,
}

/// A device with everything the loop needs around it.
pub struct Runtime<D: Device> {
    /// The fleet's devices.
    pub device: D,
    name: String,
    settings: Settings,
    link: Option<Box<dyn BridgeLink>>,
    poll: mio::Poll,
    watchdog: Watchdog,
    counters: Counters,
    states: [DroneState; MAX_FLEET_DRONES],
    n_states: usize,
    peer: PeerStatus,
}

/// The stop in progress: who must confirm a landing, until when.
struct Stopping {
    deadline_ns: u64,
    to_confirm: [u32; MAX_FLEET_DRONES],
    n: usize,
}

impl<D: Device> Runtime<D> {
    /// Wraps `device` of fleet `name`, registering its sockets with a new `mio::Poll`.
    pub fn new(
        mut device: D,
        name: &str,
        settings: Settings,
        link: Option<Box<dyn BridgeLink>>,
    ) -> Result<Self> {
        let poll = mio::Poll::new().context("creating the loop's mio::Poll")?;
        device
            .register(&mut Sources::new(poll.registry(), 0))
            .with_context(|| format!("fleet `{name}`"))?;
        let ids = device.drone_ids();
        anyhow::ensure!(
            ids.len() <= MAX_FLEET_DRONES,
            "fleet `{name}`: {} drones, more than {MAX_FLEET_DRONES} in one fleet",
            ids.len()
        );
        let watchdog = Watchdog::new(ids, settings.silence_hover_s, settings.silence_land_s);
        Ok(Self {
            device,
            name: name.to_string(),
            settings,
            link,
            poll,
            watchdog,
            counters: Counters::default(),
            states: [DroneState::default(); MAX_FLEET_DRONES],
            n_states: 0,
            peer: PeerStatus::Waiting,
        })
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Runs until `stop` is requested, then lands what flies: returns once every landing is
    /// confirmed, or an error naming the drones that did not confirm within the stop timeout.
    pub fn run(&mut self, stop: &StopSignal) -> Result<StopReport> {
        let start = Now::read();
        self.device.start(start)?;
        let period_ns = (1e9 / self.settings.rate_hz).round() as u64;
        let mut timer = PeriodicTimer::starting_at(start.monotonic_ns, period_ns, 0);
        let mut events = mio::Events::with_capacity(EVENTS);
        let mut next_line_ns = start.monotonic_ns + COUNTERS_PERIOD_NS;
        let mut stopping: Option<Stopping> = None;
        loop {
            self.wait(&mut timer, &mut events)?;
            let Some(t) = timer.due(monotonic_ns()) else {
                continue;
            };
            if stopping.is_none() && stop.requested() {
                stopping = Some(self.begin_stop(&t));
            }
            self.tick(&t, stopping.is_some())?;
            if t.monotonic_ns >= next_line_ns {
                next_line_ns += COUNTERS_PERIOD_NS;
                info!("fleet `{}`: {}", self.name, self.line(start));
            }
            if let Some(s) = &stopping
                && let Some(done) = self.stop_done(s, t.monotonic_ns)
            {
                self.device.stop(Now::read());
                info!("fleet `{}`: stopped; {}", self.name, self.line(start));
                return done.map(|landed| StopReport {
                    landed,
                    counters: self.counters,
                });
            }
        }
    }

    /// Waits for the next deadline, serving socket readiness until shortly before it.
    fn wait(&mut self, timer: &mut PeriodicTimer, events: &mut mio::Events) -> Result<()> {
        let deadline = timer.next_deadline_ns();
        let now = monotonic_ns();
        if deadline <= now + POLL_TAIL_NS {
            sleep_until(deadline);
            return Ok(());
        }
        let timeout = Duration::from_nanos(deadline - now - POLL_TAIL_NS);
        match self.poll.poll(events, Some(timeout)) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => return Ok(()),
            Err(e) => return Err(e).context("waiting on the device sockets"),
        }
        for e in events.iter() {
            self.counters.ready_wakes += 1;
            self.device
                .on_ready(e.token(), Now::read())
                .with_context(|| format!("fleet `{}`", self.name))?;
        }
        Ok(())
    }

    /// One tick: inputs, commands, watchdog, control, states out.
    fn tick(&mut self, t: &TickTime, stopping: bool) -> Result<()> {
        self.counters.tick(t);
        let now = Now {
            monotonic_ns: t.monotonic_ns,
            unix_ns: t.unix_ns,
        };
        self.device
            .poll_inputs(now)
            .with_context(|| format!("fleet `{}`", self.name))?;
        self.receive(now, stopping)?;
        self.device
            .update(now)
            .with_context(|| format!("fleet `{}`", self.name))?;
        let n = self
            .device
            .publish(now, &mut self.states)
            .min(MAX_FLEET_DRONES);
        self.n_states = n;
        if !stopping {
            self.run_watchdog(now);
        }
        for s in &mut self.states[..n] {
            if self.watchdog.in_failsafe(s.drone) {
                s.flags |= DroneState::FLAG_FAILSAFE;
            }
        }
        self.counters.states += n as u64;
        self.counters.silence_holds = self.watchdog.holds;
        self.counters.silence_lands = self.watchdog.lands;
        self.send(now)
    }

    /// Drains the link: commands go to the device (after a stop began they are counted only).
    fn receive(&mut self, now: Now, stopping: bool) -> Result<()> {
        let Some(link) = self.link.as_mut() else {
            return Ok(());
        };
        let (device, watchdog, counters) =
            (&mut self.device, &mut self.watchdog, &mut self.counters);
        link.poll(now.unix_ns, &mut |c| {
            if stopping {
                counters.commands_after_stop += 1;
            } else {
                counters.commands += 1;
                watchdog.heard(c.drone, now.monotonic_ns);
                device.apply(c, now);
            }
        })
        .with_context(|| format!("fleet `{}`: receiving commands", self.name))?;
        let peer = link.peer(now.unix_ns);
        if peer != self.peer {
            match peer {
                PeerStatus::Lost => warn!(
                    "fleet `{}`: commander silent on {} (the silence watchdog holds, then lands, flying drones)",
                    self.name,
                    link.describe()
                ),
                PeerStatus::Alive => info!(
                    "fleet `{}`: commander connected on {}",
                    self.name,
                    link.describe()
                ),
                PeerStatus::Waiting => {}
            }
            self.peer = peer;
        }
        Ok(())
    }

    /// The silence watchdog over the newest states; logs each hold and land once.
    fn run_watchdog(&mut self, now: Now) {
        for k in 0..self.n_states {
            let s = self.states[k];
            let flying = s.flags & DroneState::FLAG_FLYING != 0;
            match self.watchdog.check(s.drone, flying, now.monotonic_ns) {
                Some(Action::Hold) => {
                    warn!(
                        "fleet `{}`: drone {}: no command for {} s: holding position",
                        self.name, s.drone, self.settings.silence_hover_s
                    );
                    self.device.hold(s.drone, now);
                }
                Some(Action::Land) => {
                    warn!(
                        "fleet `{}`: drone {}: no command for {} s: landing",
                        self.name, s.drone, self.settings.silence_land_s
                    );
                    self.device.land(s.drone, now);
                }
                None => {}
            }
        }
    }

    fn send(&mut self, now: Now) -> Result<()> {
        let Some(link) = self.link.as_mut() else {
            return Ok(());
        };
        let name = &self.name;
        link.send(&self.states[..self.n_states], now.unix_ns)
            .with_context(|| format!("fleet `{name}`: publishing states"))?;
        link.heartbeat(now.unix_ns)
            .with_context(|| format!("fleet `{name}`: heartbeat"))
    }

    fn flying(&self) -> impl Iterator<Item = u32> + '_ {
        self.states[..self.n_states]
            .iter()
            .filter(|s| s.flags & DroneState::FLAG_FLYING != 0)
            .map(|s| s.drone)
    }

    /// The stop policy begins: land every drone that flies (per its newest state).
    fn begin_stop(&mut self, t: &TickTime) -> Stopping {
        let now = Now {
            monotonic_ns: t.monotonic_ns,
            unix_ns: t.unix_ns,
        };
        let mut s = Stopping {
            deadline_ns: t.monotonic_ns + (self.settings.stop_timeout_s * 1e9) as u64,
            to_confirm: [0; MAX_FLEET_DRONES],
            n: 0,
        };
        for d in self.flying().collect::<Vec<_>>() {
            s.to_confirm[s.n] = d;
            s.n += 1;
            self.device.land(d, now);
        }
        if s.n == 0 {
            info!("fleet `{}`: stop requested; nothing flies", self.name);
        } else {
            info!(
                "fleet `{}`: stop requested: landing drones {:?} (up to {} s; a second signal exits at once)",
                self.name,
                &s.to_confirm[..s.n],
                self.settings.stop_timeout_s
            );
        }
        s
    }

    /// `Some(Ok(landed))` once no drone of the stop flies, `Some(Err)` naming those that still
    /// do at the deadline, `None` while waiting.
    fn stop_done(&self, s: &Stopping, now_ns: u64) -> Option<Result<Vec<u32>>> {
        let of_stop = |d: &u32| s.to_confirm[..s.n].contains(d);
        if !self.flying().any(|d| of_stop(&d)) {
            return Some(Ok(s.to_confirm[..s.n].to_vec()));
        }
        if now_ns < s.deadline_ns {
            return None;
        }
        let pending: Vec<u32> = self.flying().filter(of_stop).collect();
        Some(Err(anyhow::anyhow!(
            "fleet `{}`: stop: drones {pending:?} did not confirm their landing within {} s (stop_timeout_s)",
            self.name,
            self.settings.stop_timeout_s
        )))
    }

    fn line(&self, start: Now) -> String {
        let now = monotonic_ns();
        let flying = self.flying().count();
        let link = self
            .link
            .as_ref()
            .map(|l| (l.stats(), l.peer(coflyers_wire::clock::unix_ns())));
        let mut line = self.counters.line(
            now.saturating_sub(start.monotonic_ns) as f64 * 1e-9,
            flying,
            self.watchdog.failsafe_count(),
            link,
        );
        self.device.write_counters(&mut line);
        line
    }
}
