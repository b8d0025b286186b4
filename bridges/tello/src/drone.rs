//! One Tello session (like bridges/px4's vehicle): the flight state machine, the commander's
//! commands, the mocap track, the controller, the SDK request queue, and the bridge's
//! failsafes.
//!
//! Phases: `Init` → (at once, and again after a failed attempt: `command`) `SdkMode` → (`ok`) `Ready` → (TAKEOFF: `takeoff`)
//! `TakingOff` → (`ok`) `Flying` → (LAND or a failsafe: `land`) `Landing` → (`ok`) `Landed`;
//! EMERGENCY from anywhere → `Emergency` (`emergency` sent in the same call, repeated, the
//! queue emptied; a new TAKEOFF edge may fly again). A TAKEOFF or LAND is queued behind the outstanding request, never dropped; repeats of the same command while it is in
//! progress are not queued again. After a land (commanded or failsafe), only a TAKEOFF that
//! follows another command kind takes off again, so a commander that keeps streaming TAKEOFF
//! does not undo a failsafe landing.
//!
//! Commander silence is the bridge runtime's watchdog: it calls [`Drone::silence_hold`]
//! (neutral sticks, `rc 0 0 0 0`: the Tello holds on its optical flow, until the next command)
//! and [`Drone::silence_land`] (land; like any failsafe land, only a new TAKEOFF edge flies
//! again).
//!
//! The drone's own failsafes, checked on every [`Drone::poll`] while taking off or flying:
//! * mocap lost (no tracked sample) for `mocap_hover_s` → neutral sticks, for `mocap_land_s`
//!   → land;
//! * battery below `battery_land_pct` → land (and takeoffs refused), flag BATTERY_LOW;
//! * the Tello silent (no state string or reply) for `tello_lost_s` → flag LOST.
//!
//! Command mapping: ACCELERATION is refused (counted, named event) and the drone holds its
//! position; FULL_STATE flies to its position with the yaw of its quaternion. LAND ignores its
//! height (the Tello's own autoland). TAKEOFF's `values[0]` > 0 is the hold height after the
//! Tello's own climb, else `takeoff_height_m`.
//!
//! No call allocates. Every `now_ns` is [`coflyers_wire::clock::monotonic_ns`] time.

use std::net::{SocketAddr, UdpSocket};

use coflyers_mocap::{BodySample, BodyTracker, TrackerConfig};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};

use crate::controller::{Controller, Measured, Setpoint};
use crate::gains::Gains;
use crate::sdk::{
    Outcome, QueueTiming, Request, RequestQueue, SdkStats, TelloState, decode_reply,
    looks_like_state, parse_state,
};

/// How to reach and fly one Tello.
#[derive(Clone, Debug, PartialEq)]
pub struct DroneConfig {
    /// Global drone id.
    pub drone: u32,
    /// The Tello's SDK address (its IP, port 8889).
    pub tello_addr: SocketAddr,
    /// Request timeouts, retries, rc rate.
    pub timing: QueueTiming,
    /// Controller gains.
    pub gains: Gains,
    /// Hold height after takeoff when TAKEOFF gives none, m.
    pub takeoff_height_m: f64,
    /// Mocap loss → neutral sticks, s.
    pub mocap_hover_s: f64,
    /// Mocap loss → land, s.
    pub mocap_land_s: f64,
    /// Tello silence → reported lost, s.
    pub tello_lost_s: f64,
    /// Battery below this → land, percent.
    pub battery_land_pct: f64,
}

impl DroneConfig {
    /// Defaults for drone `drone` at `tello_addr`.
    pub fn new(drone: u32, tello_addr: SocketAddr) -> Self {
        Self {
            drone,
            tello_addr,
            timing: QueueTiming::default(),
            gains: Gains::default(),
            takeoff_height_m: 0.7,
            mocap_hover_s: 0.2,
            mocap_land_s: 1.0,
            tello_lost_s: 1.0,
            battery_land_pct: 10.0,
        }
    }
}

/// Where one Tello's flight stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Not yet in SDK mode.
    Init,
    /// `command` sent, waiting for `ok`.
    SdkMode,
    /// In SDK mode, on the ground.
    Ready,
    /// `takeoff` queued or sent.
    TakingOff,
    /// Airborne under our control.
    Flying,
    /// `land` queued or sent.
    Landing,
    /// Down after a land.
    Landed,
    /// `emergency` sent: motors off.
    Emergency,
}

/// Which failsafe is in control.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failsafe {
    /// Mocap lost: neutral sticks.
    MocapHover,
    /// Mocap lost too long: landing.
    MocapLand,
    /// Battery low: landing.
    BatteryLand,
}

impl Failsafe {
    /// Short name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Self::MocapHover => "mocap lost: hovering",
            Self::MocapLand => "mocap lost: landing",
            Self::BatteryLand => "battery low: landing",
        }
    }
}

/// Something the bridge should report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// A request ended.
    Request(Outcome),
    /// A failsafe took over.
    Failsafe(Failsafe),
    /// A command this bridge does not fly was refused.
    Refused(CommandKind),
    /// The Tello stopped answering.
    Lost,
    /// The Tello answers again.
    Found,
    /// `emergency` sent.
    Emergency,
}

/// Counters of one drone.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DroneStats {
    /// Commands handled.
    pub commands: u64,
    /// Commands refused (ACCELERATION, non-finite, takeoff on low battery).
    pub refused: u64,
    /// Mocap samples used.
    pub mocap_samples: u64,
    /// Events dropped because the event ring was full.
    pub events_dropped: u64,
    /// Failsafe activations.
    pub failsafes: u64,
}

const EVENTS: usize = 16;

/// One Tello's session.
pub struct Drone {
    cfg: DroneConfig,
    queue: RequestQueue,
    controller: Controller,
    tracker: BodyTracker,
    phase: Phase,
    setpoint: Setpoint,
    last_kind: CommandKind,
    /// The runtime's silence watchdog holds the drone: neutral sticks until the next command.
    silenced: bool,
    flying_since_ns: u64,
    last_heard_ns: Option<u64>,
    lost: bool,
    tello: Option<TelloState>,
    battery_pct: f64,
    last_control_ns: Option<u64>,
    was_neutral: bool,
    failsafe: Option<Failsafe>,
    land_errors: u32,
    events: [Option<Event>; EVENTS],
    ev_head: usize,
    ev_len: usize,
    stats: DroneStats,
}

impl Drone {
    /// A session in phase `Init` (nothing sent yet).
    pub fn new(cfg: DroneConfig) -> Self {
        Self {
            queue: RequestQueue::new(cfg.timing),
            controller: Controller::new(cfg.gains),
            tracker: BodyTracker::new(TrackerConfig::default()),
            phase: Phase::Init,
            setpoint: Setpoint::Neutral,
            last_kind: CommandKind::NONE,
            silenced: false,
            flying_since_ns: 0,
            last_heard_ns: None,
            lost: true,
            tello: None,
            battery_pct: f64::NAN,
            last_control_ns: None,
            was_neutral: true,
            failsafe: None,
            land_errors: 0,
            events: [None; EVENTS],
            ev_head: 0,
            ev_len: 0,
            stats: DroneStats::default(),
            cfg,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &DroneConfig {
        &self.cfg
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The failsafe in control, if any.
    pub fn failsafe(&self) -> Option<Failsafe> {
        self.failsafe
    }

    /// The last parsed state string.
    pub fn tello_state(&self) -> Option<&TelloState> {
        self.tello.as_ref()
    }

    /// SDK counters.
    pub fn sdk_stats(&self) -> SdkStats {
        self.queue.stats()
    }

    /// Drone counters.
    pub fn stats(&self) -> DroneStats {
        self.stats
    }

    /// The setpoint being flown.
    pub fn setpoint(&self) -> Setpoint {
        self.setpoint
    }

    /// The oldest unreported event.
    pub fn take_event(&mut self) -> Option<Event> {
        if self.ev_len == 0 {
            return None;
        }
        let e = self.events[self.ev_head].take();
        self.ev_head = (self.ev_head + 1) % EVENTS;
        self.ev_len -= 1;
        e
    }

    fn event(&mut self, e: Event) {
        if self.ev_len == EVENTS {
            self.stats.events_dropped += 1;
            return;
        }
        self.events[(self.ev_head + self.ev_len) % EVENTS] = Some(e);
        self.ev_len += 1;
    }

    fn airborne(&self) -> bool {
        matches!(self.phase, Phase::TakingOff | Phase::Flying)
    }

    fn measured(&self, now_ns: u64) -> Option<Measured> {
        let p = self.tracker.estimate(now_ns)?;
        Some(Measured {
            position_m: p.position_m,
            velocity_mps: p.velocity_mps,
            yaw_rad: p.yaw_rad,
        })
    }

    fn hold_here(&self, now_ns: u64, z_m: Option<f64>) -> Setpoint {
        match self.measured(now_ns) {
            Some(m) => Setpoint::Position {
                position_m: [
                    m.position_m[0],
                    m.position_m[1],
                    z_m.unwrap_or(m.position_m[2]),
                ],
                yaw_rad: m.yaw_rad,
            },
            None => Setpoint::Neutral,
        }
    }

    fn begin_land(&mut self) {
        if matches!(
            self.phase,
            Phase::TakingOff | Phase::Flying | Phase::Landing
        ) && !self.queue.contains(Request::Land)
        {
            self.queue.push(Request::Land);
        }
        if matches!(self.phase, Phase::TakingOff | Phase::Flying) {
            self.phase = Phase::Landing;
            self.controller.reset();
        }
        self.queue.set_rc(None);
    }

    /// Asks flying drones to land (on bridge stop).
    pub fn land(&mut self) {
        self.begin_land();
    }

    /// Commander silence: neutral sticks until the next command.
    pub fn silence_hold(&mut self) {
        self.silenced = true;
    }

    /// Commander silence too long: land (the command history is kept, so a commander still
    /// streaming TAKEOFF does not undo it: only a new TAKEOFF edge does).
    pub fn silence_land(&mut self) {
        self.silenced = true;
        self.begin_land();
    }

    /// True when nothing is queued or awaiting a reply.
    pub fn idle(&self) -> bool {
        self.queue.is_idle()
    }

    /// Applies one command from the commander. EMERGENCY is sent from here, at once.
    pub fn apply(&mut self, c: &DroneCommand, now_ns: u64, socket: &UdpSocket) {
        self.silenced = false;
        self.stats.commands += 1;
        if !c.is_valid() {
            self.stats.refused += 1;
            return;
        }
        let edge = c.kind != self.last_kind;
        self.last_kind = c.kind;
        let v = &c.values;
        match c.kind {
            CommandKind::NONE => {}
            CommandKind::EMERGENCY => {
                if self.phase != Phase::Emergency || edge {
                    self.queue.emergency();
                    self.phase = Phase::Emergency;
                    self.setpoint = Setpoint::Neutral;
                    self.event(Event::Emergency);
                    // Sent now, in the loop iteration that polled the command.
                    if let Some(o) = self.queue.pump(socket, self.cfg.tello_addr, now_ns) {
                        self.event(Event::Request(o));
                    }
                }
            }
            CommandKind::ARM => {
                if self.phase == Phase::Init {
                    self.queue.push(Request::Command);
                    self.queue.push(Request::Battery);
                    self.phase = Phase::SdkMode;
                }
            }
            CommandKind::TAKEOFF => match self.phase {
                Phase::Init
                | Phase::SdkMode
                | Phase::Ready
                | Phase::Landed
                | Phase::Landing
                | Phase::Emergency => {
                    if self.battery_pct < self.cfg.battery_land_pct {
                        if edge {
                            self.stats.refused += 1;
                            self.event(Event::Refused(c.kind));
                        }
                        return;
                    }
                    // After a land (commanded or failsafe) only a new TAKEOFF edge flies
                    // again: a commander still streaming TAKEOFF does not undo a failsafe.
                    let after_land = matches!(
                        self.phase,
                        Phase::Landed | Phase::Landing | Phase::Emergency
                    );
                    if !after_land || edge {
                        if self.phase == Phase::Init {
                            self.queue.push(Request::Command);
                        }
                        self.queue.push(Request::Takeoff);
                        self.phase = Phase::TakingOff;
                        self.controller.reset();
                        let h = if v[0] > 0.0 {
                            v[0]
                        } else {
                            self.cfg.takeoff_height_m
                        };
                        self.setpoint = self.hold_here(now_ns, Some(h));
                        self.land_errors = 0;
                    }
                }
                Phase::TakingOff | Phase::Flying => {}
            },
            CommandKind::LAND => {
                if self.airborne() || (self.phase == Phase::Landing && edge) {
                    self.begin_land();
                }
            }
            _ if self.phase != Phase::Flying => {}
            CommandKind::HOVER => {
                if edge || matches!(self.setpoint, Setpoint::Neutral) {
                    self.setpoint = self.hold_here(now_ns, None);
                }
            }
            CommandKind::POSITION => {
                self.setpoint = Setpoint::Position {
                    position_m: [v[0], v[1], v[2]],
                    yaw_rad: v[3],
                };
            }
            CommandKind::VELOCITY => {
                self.setpoint = Setpoint::Velocity {
                    velocity_mps: [v[0], v[1], v[2]],
                    yaw_rate_radps: v[3],
                };
            }
            CommandKind::VELOCITY_HORIZONTAL => {
                self.setpoint = Setpoint::VelocityHorizontal {
                    velocity_mps: [v[0], v[1]],
                    z_m: v[2],
                    yaw_rate_radps: v[3],
                };
            }
            CommandKind::ATTITUDE => {
                self.setpoint = Setpoint::Attitude {
                    yaw_rate_radps: v[0],
                    roll_rad: v[1],
                    pitch_rad: v[2],
                    thrust: v[3],
                };
            }
            CommandKind::FULL_STATE => {
                let (w, x, y, z) = (v[9], v[10], v[11], v[12]);
                let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
                self.setpoint = Setpoint::Position {
                    position_m: [v[0], v[1], v[2]],
                    yaw_rad: if yaw.is_finite() { yaw } else { 0.0 },
                };
            }
            _ => {
                // ACCELERATION and anything else: refused, hold position.
                self.stats.refused += 1;
                if edge {
                    self.event(Event::Refused(c.kind));
                    self.setpoint = self.hold_here(now_ns, None);
                }
            }
        }
    }

    /// Feeds one mocap sample for this drone.
    pub fn on_mocap(&mut self, s: &BodySample) {
        if s.tracking_valid {
            self.tracker.update(s);
            self.stats.mocap_samples += 1;
        }
    }

    /// Hands one datagram that came from this Tello's IP (a state string, from any port, or a
    /// reply, accepted only from its command port).
    pub fn on_datagram(&mut self, bytes: &[u8], from: SocketAddr, now_ns: u64) {
        if looks_like_state(bytes) {
            match parse_state(bytes) {
                Some(s) => {
                    self.last_heard_ns = Some(now_ns);
                    self.queue.count_state(true);
                    self.battery_pct = s.battery_pct;
                    self.tello = Some(s);
                }
                None => self.queue.count_state(false),
            }
            return;
        }
        match decode_reply(bytes) {
            Some(_) if from != self.cfg.tello_addr => self.queue.count_state(false),
            Some(r) => {
                self.last_heard_ns = Some(now_ns);
                if let Some(o) = self.queue.on_reply(r) {
                    self.on_outcome(o);
                }
            }
            None => self.queue.count_state(false),
        }
    }

    fn on_outcome(&mut self, o: Outcome) {
        self.event(Event::Request(o));
        match o {
            Outcome::Ok(Request::Command, _)
                if matches!(self.phase, Phase::SdkMode | Phase::Init) =>
            {
                self.phase = Phase::Ready;
            }
            Outcome::Ok(Request::Battery, Some(x)) => self.battery_pct = x,
            Outcome::Ok(Request::Takeoff, _) if self.phase == Phase::TakingOff => {
                self.phase = Phase::Flying;
                self.controller.reset();
                self.was_neutral = true;
            }
            Outcome::Ok(Request::Land, _) if self.phase == Phase::Landing => {
                self.phase = Phase::Landed;
                self.setpoint = Setpoint::Neutral;
            }
            Outcome::Error(Request::Command) | Outcome::TimedOut(Request::Command)
                if self.phase == Phase::SdkMode =>
            {
                self.phase = Phase::Init;
            }
            Outcome::Error(Request::Takeoff) | Outcome::TimedOut(Request::Takeoff)
                if self.phase == Phase::TakingOff =>
            {
                let up = self.tello.is_some_and(|t| t.h_cm > 20.0);
                self.phase = if up { Phase::Flying } else { Phase::Ready };
            }
            Outcome::Error(Request::Land) | Outcome::TimedOut(Request::Land) => {
                let down = self.tello.is_some_and(|t| t.h_cm <= 10.0);
                if self.phase == Phase::Landing {
                    if down || self.land_errors >= 5 {
                        self.phase = Phase::Landed;
                    } else {
                        self.land_errors += 1;
                        self.queue.push(Request::Land);
                    }
                }
            }
            _ => {}
        }
    }

    /// Failsafes, controller, and the SDK traffic due now.
    pub fn poll(&mut self, now_ns: u64, socket: &UdpSocket) {
        // A Tello sends its state string only in SDK mode: enter it on our own (and again after
        // a failed attempt), without waiting for the commander's ARM, which a mission never sends.
        if self.phase == Phase::Init {
            self.queue.push(Request::Command);
            self.phase = Phase::SdkMode;
        }
        // Tello liveness.
        let lost = self
            .last_heard_ns
            .is_none_or(|t| secs(now_ns, t) > self.cfg.tello_lost_s);
        if lost != self.lost {
            self.lost = lost;
            self.event(if lost { Event::Lost } else { Event::Found });
        }
        let mut neutral = false;
        let mut failsafe = None;
        if self.phase == Phase::Flying {
            let mocap_age_s = match self.tracker.estimate(now_ns) {
                Some(p) => p.age_s,
                None => secs(now_ns, self.flying_since_ns),
            };
            if self.battery_pct < self.cfg.battery_land_pct {
                failsafe = Some(Failsafe::BatteryLand);
            } else if mocap_age_s > self.cfg.mocap_land_s {
                failsafe = Some(Failsafe::MocapLand);
            } else if mocap_age_s > self.cfg.mocap_hover_s {
                failsafe = Some(Failsafe::MocapHover);
                neutral = true;
            }
        } else if self.phase == Phase::Landing {
            failsafe = self
                .failsafe
                .filter(|f| matches!(f, Failsafe::MocapLand | Failsafe::BatteryLand));
        }
        if failsafe != self.failsafe {
            if let Some(f) = failsafe {
                self.stats.failsafes += 1;
                self.event(Event::Failsafe(f));
            }
            self.failsafe = failsafe;
        }
        if matches!(failsafe, Some(Failsafe::MocapLand | Failsafe::BatteryLand))
            && self.phase == Phase::Flying
        {
            self.begin_land();
        }
        // Control.
        let dt_s = self
            .last_control_ns
            .map_or(0.01, |t| secs(now_ns, t).clamp(1e-4, 0.1));
        self.last_control_ns = Some(now_ns);
        if self.phase == Phase::Flying {
            let m = if neutral || self.silenced {
                None
            } else {
                self.measured(now_ns)
            };
            let rc = match m {
                Some(m) if !matches!(self.setpoint, Setpoint::Neutral) => {
                    if self.was_neutral {
                        self.controller.reset();
                        self.was_neutral = false;
                    }
                    self.controller.update(&self.setpoint, &m, dt_s)
                }
                _ => {
                    self.was_neutral = true;
                    [0.0; 4]
                }
            };
            self.queue.set_rc(Some(rc));
        } else {
            self.flying_since_ns = now_ns;
            self.queue.set_rc(None);
        }
        if let Some(o) = self.queue.pump(socket, self.cfg.tello_addr, now_ns) {
            self.on_outcome(o);
        }
    }

    /// The state to publish. `stamp_ns` is UNIX time.
    pub fn state(&self, now_ns: u64, stamp_ns: u64) -> DroneState {
        let mut s = DroneState {
            drone: self.cfg.drone,
            stamp_ns,
            battery_frac: self.battery_pct / 100.0,
            ..DroneState::default()
        };
        match self.tracker.estimate(now_ns) {
            Some(p) => {
                s.position_m = p.position_m;
                s.velocity_mps = p.velocity_mps;
                s.acceleration_mps2 = p.acceleration_mps2;
                s.attitude_rad = [p.yaw_rad, p.roll_rad, p.pitch_rad];
                if p.age_s > self.cfg.mocap_hover_s {
                    s.flags |= DroneState::FLAG_POSE_INVALID;
                }
            }
            None => s.flags |= DroneState::FLAG_POSE_INVALID,
        }
        if !s.is_finite() {
            s.position_m = [0.0; 3];
            s.velocity_mps = [0.0; 3];
            s.acceleration_mps2 = [0.0; 3];
            s.attitude_rad = [0.0; 3];
            s.flags |= DroneState::FLAG_POSE_INVALID;
        }
        if matches!(
            self.phase,
            Phase::TakingOff | Phase::Flying | Phase::Landing
        ) {
            s.flags |= DroneState::FLAG_FLYING;
        }
        if self.lost {
            s.flags |= DroneState::FLAG_LOST;
        }
        if self.failsafe.is_some() {
            s.flags |= DroneState::FLAG_FAILSAFE;
        }
        if self.battery_pct < self.cfg.battery_land_pct {
            s.flags |= DroneState::FLAG_BATTERY_LOW;
        }
        s
    }
}

fn secs(now_ns: u64, then_ns: u64) -> f64 {
    now_ns.saturating_sub(then_ns) as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-driven Tello: a socket the drone sends to, replies sent back from it.
    struct Fake {
        tello: UdpSocket,
        bridge: UdpSocket,
    }

    impl Fake {
        fn new() -> Self {
            let tello = UdpSocket::bind("127.0.0.1:0").unwrap();
            tello
                .set_read_timeout(Some(std::time::Duration::from_secs(5)))
                .unwrap();
            let bridge = UdpSocket::bind("127.0.0.1:0").unwrap();
            Self { tello, bridge }
        }
        fn expect(&self, text: &str) {
            let mut b = [0u8; 64];
            loop {
                let (n, _) = self.tello.recv_from(&mut b).unwrap();
                let got = std::str::from_utf8(&b[..n]).unwrap();
                if got == text {
                    return;
                }
                assert!(got.starts_with("rc "), "expected `{text}`, got `{got}`");
            }
        }
    }

    fn cmd(kind: CommandKind, v0: f64) -> DroneCommand {
        let mut c = DroneCommand {
            kind,
            ..Default::default()
        };
        c.values[0] = v0;
        c
    }

    const STATE_13: &[u8] = b"pitch:0;roll:0;yaw:0;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:90;h:80;bat:50;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;";

    #[test]
    fn acceleration_is_refused_and_streamed_takeoff_does_not_undo_a_failsafe_land() {
        let f = Fake::new();
        let to = f.tello.local_addr().unwrap();
        let mut d = Drone::new(DroneConfig::new(0, to));
        let ms = 1_000_000u64;
        d.apply(&cmd(CommandKind::TAKEOFF, 0.0), ms, &f.bridge);
        d.poll(ms, &f.bridge);
        f.expect("command");
        d.on_datagram(b"ok", to, 2 * ms);
        d.on_datagram(STATE_13, to, 2 * ms);
        d.poll(3 * ms, &f.bridge);
        f.expect("takeoff");
        d.on_datagram(b"ok", to, 4 * ms);
        assert_eq!(d.phase(), Phase::Flying);
        d.apply(&cmd(CommandKind::ACCELERATION, 1.0), 5 * ms, &f.bridge);
        assert_eq!(d.stats().refused, 1);
        let mut refused = false;
        while let Some(e) = d.take_event() {
            refused |= e == Event::Refused(CommandKind::ACCELERATION);
        }
        assert!(refused);
        // The runtime's watchdog: silent past silence_land_s, land.
        d.silence_land();
        d.poll(300 * ms, &f.bridge);
        assert_eq!(d.phase(), Phase::Landing);
        d.poll(301 * ms, &f.bridge);
        f.expect("land");
        d.on_datagram(b"ok", to, 302 * ms);
        assert_eq!(d.phase(), Phase::Landed);
        // The same TAKEOFF stream as before does not take off again; a new edge does.
        d.apply(&cmd(CommandKind::ACCELERATION, 1.0), 303 * ms, &f.bridge);
        d.apply(&cmd(CommandKind::TAKEOFF, 0.0), 304 * ms, &f.bridge);
        assert_eq!(d.phase(), Phase::TakingOff);
        let mut d2 = Drone::new(DroneConfig::new(1, to));
        d2.apply(&cmd(CommandKind::TAKEOFF, 0.0), ms, &f.bridge);
        d2.phase = Phase::Landed;
        d2.apply(&cmd(CommandKind::TAKEOFF, 0.0), 2 * ms, &f.bridge);
        assert_eq!(d2.phase(), Phase::Landed);
    }

    #[test]
    fn a_reply_from_another_port_of_the_tello_host_is_not_taken() {
        let f = Fake::new();
        let to = f.tello.local_addr().unwrap();
        let mut d = Drone::new(DroneConfig::new(0, to));
        d.apply(&cmd(CommandKind::ARM, 0.0), 1, &f.bridge);
        d.poll(1, &f.bridge);
        f.expect("command");
        let other = SocketAddr::new(to.ip(), to.port().wrapping_add(1));
        d.on_datagram(b"ok", other, 2);
        assert_eq!(d.phase(), Phase::SdkMode);
        assert_eq!(d.sdk_stats().garbled, 1);
        d.on_datagram(b"ok", to, 3);
        assert_eq!(d.phase(), Phase::Ready);
    }

    #[test]
    fn emergency_is_sent_inside_apply() {
        let f = Fake::new();
        let to = f.tello.local_addr().unwrap();
        let mut d = Drone::new(DroneConfig::new(0, to));
        d.apply(&cmd(CommandKind::EMERGENCY, 0.0), 1, &f.bridge);
        f.expect("emergency");
        assert_eq!(d.phase(), Phase::Emergency);
        assert!(d.state(1, 0).flags & DroneState::FLAG_FLYING == 0);
    }
}
