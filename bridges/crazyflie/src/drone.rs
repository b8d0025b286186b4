//! One Crazyflie as the bridge flies it: the commander's modes → CRTP setpoints, mocap poses →
//! extpos, the drone's own failsafes (mocap loss, low battery, link loss), and its published
//! [`DroneState`]. Non-blocking; nothing allocates after [`Drone::new`] on the UDP path.
//!
//! Mode mapping:
//!
//! | command | Crazyflie |
//! |---|---|
//! | TAKEOFF h | high-level takeoff to h (duration h / `takeoff_speed_mps`, ≥ 1 s) |
//! | LAND h | high-level land to h, then the high-level stop once the path has ended |
//! | HOVER | position setpoints at the pose where the hover began |
//! | POSITION x y z yaw | position setpoints (yaw in degrees on the wire) |
//! | VELOCITY vx vy vz ψ̇ | world-velocity setpoints |
//! | VELOCITY_HORIZONTAL vx vy z ψ̇ | hover setpoints (vx, vy turned into the body frame by the estimated yaw, absolute z) |
//! | FULL_STATE | full-state setpoints |
//! | ACCELERATION, ATTITUDE | not supported by the Crazyflie's setpoints: counted, the drone hovers |
//! | EMERGENCY | the emergency-stop packet, sent inside `apply` (the same loop iteration) |
//! | ARM | the arming request |
//!
//! A low-level mode is re-sent every [`Drone::update`] (the firmware's commander watchdog
//! levels the drone out after 0.5 s without one and cuts the motors after 2 s). Before a
//! high-level command following low-level setpoints the bridge sends notify-setpoint-stop, which
//! hands control back to the high-level commander.

use std::time::{Duration, Instant};

use coflyers_mocap::BodySample;
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};

use crate::commands;
use crate::crtp::Packet;
use crate::session::{Phase, Session, SessionConfig};
use crate::state::{charge_from_voltage, supervisor_bit};
use crate::transport::Transport;

/// Per-drone settings.
#[derive(Debug, Clone)]
pub struct DroneConfig {
    /// Global drone id.
    pub drone: u32,
    /// Connection settings.
    pub session: SessionConfig,
    /// Takeoff climb speed, m/s.
    pub takeoff_speed_mps: f64,
    /// Landing descent speed, m/s.
    pub land_speed_mps: f64,
    /// Mocap silence (no valid sample) after which a flying drone lands, s; `None`: no mocap
    /// (the Crazyflie positions itself, e.g. Lighthouse or Flow deck).
    pub mocap_land_s: Option<f64>,
    /// Send the orientation too (extpose) rather than the position only.
    pub extpose: bool,
    /// Link silence after which the drone is reported lost, s.
    pub link_lost_s: f64,
    /// Reconnect a failed or lost session after this long, s.
    pub reconnect_s: f64,
    /// Battery voltage below which (for `battery_samples` status updates in a row) the drone
    /// is low: FLAG_BATTERY_LOW, and it lands.
    pub battery_land_v: f64,
    /// Consecutive low readings needed (the voltage sags under thrust).
    pub battery_samples: u32,
}

impl DroneConfig {
    /// Defaults for drone `drone`.
    pub fn new(drone: u32) -> Self {
        DroneConfig {
            drone,
            session: SessionConfig::default(),
            takeoff_speed_mps: 0.5,
            land_speed_mps: 0.4,
            mocap_land_s: Some(0.5),
            extpose: false,
            link_lost_s: 0.5,
            reconnect_s: 2.0,
            battery_land_v: 3.3,
            battery_samples: 10,
        }
    }
}

/// What the bridge currently asks of the drone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// On the ground, nothing sent.
    Idle,
    /// Following a high-level takeoff or go-to (the firmware holds the end point).
    HighLevel,
    /// Landing (high-level); `stop_at`: when the high-level stop goes out.
    Landing {
        /// When the motors are stopped.
        stop_at: Instant,
    },
    /// Streaming a low-level setpoint every update.
    Stream(Setpoint),
    /// Motors stopped by an emergency (the Crazyflie is locked until restarted).
    Stopped,
}

/// A low-level setpoint, re-sent every update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Position (m) and yaw (rad).
    Position([f32; 3], f32),
    /// World velocity (m/s) and yaw rate (rad/s).
    Velocity([f32; 3], f32),
    /// World horizontal velocity (m/s), height (m), yaw rate (rad/s).
    Horizontal([f32; 2], f32, f32),
    /// Position, velocity, acceleration, quaternion x,y,z,w, body rates.
    FullState([f32; 3], [f32; 3], [f32; 3], [f32; 4], [f32; 3]),
}

/// Why the bridge's own failsafe took the drone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failsafe {
    /// No valid mocap pose.
    MocapLost,
    /// Battery low.
    BatteryLow,
}

/// Counters of one drone (besides its session's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DroneCounters {
    /// Commands applied.
    pub commands: u64,
    /// Commands with an unknown kind or a non-finite payload (ignored).
    pub invalid: u64,
    /// ACCELERATION / ATTITUDE commands (the drone hovers).
    pub unsupported: u64,
    /// Commands ignored (not flying, failsafe in control, emergency).
    pub ignored: u64,
    /// Setpoints sent.
    pub setpoints: u64,
    /// extpos / extpose packets sent.
    pub extpos: u64,
    /// Mocap samples with tracking lost.
    pub untracked: u64,
    /// Send errors.
    pub send_errors: u64,
    /// Session reconnects.
    pub reconnects: u64,
}

/// One Crazyflie.
pub struct Drone<T: Transport> {
    cfg: DroneConfig,
    session: Session<T>,
    mode: Mode,
    failsafe: Option<Failsafe>,
    battery_low_count: u32,
    battery_low: bool,
    last_status_updates: u64,
    mocap_at: Option<Instant>,
    started: Instant,
    lost: bool,
    ever_ready: bool,
    counters: DroneCounters,
}

fn f(v: f64) -> f32 {
    v as f32
}

impl<T: Transport> Drone<T> {
    /// Starts connecting over `link`.
    pub fn new(cfg: DroneConfig, link: T, now: Instant) -> Self {
        let session = Session::new(link, cfg.session.clone(), now);
        Drone {
            cfg,
            session,
            mode: Mode::Idle,
            failsafe: None,
            battery_low_count: 0,
            battery_low: false,
            last_status_updates: 0,
            mocap_at: None,
            started: now,
            lost: false,
            ever_ready: false,
            counters: DroneCounters::default(),
        }
    }

    /// Its global id.
    pub fn id(&self) -> u32 {
        self.cfg.drone
    }

    /// The session (phase, state, counters).
    pub fn session(&self) -> &Session<T> {
        &self.session
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The failsafe in control, if any.
    pub fn failsafe(&self) -> Option<Failsafe> {
        self.failsafe
    }

    /// The drone's counters.
    pub fn counters(&self) -> &DroneCounters {
        &self.counters
    }

    /// Reported lost (link silent, or never connected).
    pub fn is_lost(&self) -> bool {
        self.lost || self.session.phase() != Phase::Ready
    }

    fn send(&mut self, pk: &Packet) {
        if self.session.phase() != Phase::Ready || self.session.send(pk).is_err() {
            self.counters.send_errors += u64::from(self.session.phase() == Phase::Ready);
        }
    }

    /// In the air, by the supervisor's flying bit when the firmware has one, else by height.
    pub fn is_flying(&self) -> bool {
        let st = self.session.state();
        let has_supervisor = self
            .session
            .tocs()
            .0
            .is_some_and(|t| t.find("supervisor.info").is_some());
        if has_supervisor {
            st.supervisor & supervisor_bit::FLYING != 0
        } else {
            st.pos_m[2] > 0.05 && !matches!(self.mode, Mode::Idle | Mode::Stopped)
        }
    }

    /// Receives what waits on the link and advances the connection.
    pub fn poll_inputs(&mut self, now: Instant) {
        let before = self.session.phase();
        let phase = self.session.poll(now);
        if phase == Phase::Failed
            && now.duration_since(self.started).as_secs_f64() >= self.cfg.reconnect_s
        {
            self.session.restart(now);
            self.started = now;
            self.counters.reconnects += 1;
        }
        if before != Phase::Ready && phase == Phase::Ready {
            self.lost = false;
            self.ever_ready = true;
        }
    }

    /// A mocap sample for this drone: forwarded as extpos (or extpose) at once.
    pub fn on_mocap(&mut self, s: &BodySample, now: Instant) {
        if !s.tracking_valid {
            self.counters.untracked += 1;
            return;
        }
        self.mocap_at = Some(now);
        let p = s.position_m.map(f);
        let pk = if self.cfg.extpose {
            let [w, x, y, z] = s.orientation_wxyz.map(f);
            commands::extpose(p, [x, y, z, w])
        } else {
            commands::extpos(p)
        };
        self.counters.extpos += 1;
        self.send(&pk);
    }

    /// One command of the commander (or the runtime's hold / land).
    pub fn apply(&mut self, c: &DroneCommand, now: Instant) {
        if !c.is_valid() {
            self.counters.invalid += 1;
            return;
        }
        self.counters.commands += 1;
        if c.kind == CommandKind::EMERGENCY {
            self.emergency();
            return;
        }
        if c.kind == CommandKind::NONE {
            return;
        }
        if self.failsafe.is_some() || self.mode == Mode::Stopped {
            self.counters.ignored += 1;
            return;
        }
        let v = &c.values;
        match c.kind {
            CommandKind::TAKEOFF => self.takeoff(v[0], now),
            CommandKind::LAND => self.land(v[0], now),
            CommandKind::ARM => {
                let pk = commands::arm(self.session.protocol(), true);
                self.send(&pk);
            }
            CommandKind::HOVER => self.hover(),
            CommandKind::POSITION => {
                self.stream(Setpoint::Position([f(v[0]), f(v[1]), f(v[2])], f(v[3])))
            }
            CommandKind::VELOCITY => {
                self.stream(Setpoint::Velocity([f(v[0]), f(v[1]), f(v[2])], f(v[3])))
            }
            CommandKind::VELOCITY_HORIZONTAL => {
                self.stream(Setpoint::Horizontal([f(v[0]), f(v[1])], f(v[2]), f(v[3])))
            }
            CommandKind::FULL_STATE => {
                let q = [f(v[10]), f(v[11]), f(v[12]), f(v[9])];
                let sp = Setpoint::FullState(
                    [f(v[0]), f(v[1]), f(v[2])],
                    [f(v[3]), f(v[4]), f(v[5])],
                    [f(v[6]), f(v[7]), f(v[8])],
                    q,
                    [f(v[13]), f(v[14]), f(v[15])],
                );
                self.stream(sp)
            }
            _ => {
                self.counters.unsupported += 1;
                self.hover();
            }
        }
    }

    /// The emergency stop, sent now.
    pub fn emergency(&mut self) {
        let pk = commands::emergency_stop(self.session.protocol());
        self.send(&pk);
        let stop = commands::stop();
        self.send(&stop);
        self.mode = Mode::Stopped;
    }

    fn leave_stream(&mut self) {
        if matches!(self.mode, Mode::Stream(_)) {
            let pk = commands::notify_setpoint_stop(0);
            self.send(&pk);
        }
    }

    fn takeoff(&mut self, height_m: f64, now: Instant) {
        if self.is_flying() || matches!(self.mode, Mode::HighLevel | Mode::Stream(_)) {
            self.counters.ignored += 1;
            return;
        }
        let _ = now;
        let dz = (height_m - self.session.state().pos_m[2] as f64).abs();
        let pk = commands::takeoff(f(height_m), f((dz / self.cfg.takeoff_speed_mps).max(1.0)));
        self.send(&pk);
        self.mode = Mode::HighLevel;
    }

    fn land(&mut self, height_m: f64, now: Instant) {
        if matches!(self.mode, Mode::Landing { .. }) {
            return;
        }
        if !self.is_flying() && !matches!(self.mode, Mode::HighLevel | Mode::Stream(_)) {
            self.counters.ignored += 1;
            return;
        }
        self.leave_stream();
        let dz = (self.session.state().pos_m[2] as f64 - height_m).max(0.0);
        let dur = (dz / self.cfg.land_speed_mps).max(1.0);
        let pk = commands::land(f(height_m), f(dur));
        self.send(&pk);
        self.mode = Mode::Landing {
            stop_at: now + Duration::from_secs_f64(dur + 0.5),
        };
    }

    fn hover(&mut self) {
        if let Mode::Stream(Setpoint::Position(..)) = self.mode {
            return;
        }
        let st = self.session.state();
        self.stream(Setpoint::Position(st.pos_m, st.rpy_rad[2]));
    }

    fn stream(&mut self, sp: Setpoint) {
        if matches!(self.mode, Mode::Idle | Mode::Landing { .. }) && !self.is_flying() {
            self.counters.ignored += 1;
            return;
        }
        self.mode = Mode::Stream(sp);
    }

    fn setpoint_packet(&self, sp: Setpoint) -> Packet {
        match sp {
            Setpoint::Position(p, yaw) => commands::position(p, yaw.to_degrees()),
            Setpoint::Velocity(v, yr) => commands::velocity_world(v, yr.to_degrees()),
            Setpoint::Horizontal([vx, vy], z, yr) => {
                let (s, c) = self.session.state().rpy_rad[2].sin_cos();
                commands::hover([vx * c + vy * s, -vx * s + vy * c], yr.to_degrees(), z)
            }
            Setpoint::FullState(p, v, a, q, w) => commands::full_state(p, v, a, q, w),
        }
    }

    /// The drone's own failsafes and the setpoint due this tick.
    pub fn update(&mut self, now: Instant) {
        self.check_link(now);
        self.check_battery(now);
        self.check_mocap(now);
        match self.mode {
            Mode::Stream(sp) => {
                let pk = self.setpoint_packet(sp);
                self.counters.setpoints += 1;
                self.send(&pk);
            }
            Mode::Landing { stop_at } if now >= stop_at => {
                let pk = commands::hl_stop();
                self.send(&pk);
                self.mode = Mode::Idle;
            }
            _ => {}
        }
    }

    fn check_link(&mut self, now: Instant) {
        if self.session.phase() != Phase::Ready {
            return;
        }
        let silent = self
            .session
            .last_rx()
            .is_none_or(|t| now.duration_since(t).as_secs_f64() > self.cfg.link_lost_s);
        self.lost = silent;
    }

    fn check_battery(&mut self, now: Instant) {
        let st = *self.session.state();
        if st.status_updates == self.last_status_updates {
            return;
        }
        self.last_status_updates = st.status_updates;
        if (st.vbat_v as f64) < self.cfg.battery_land_v {
            self.battery_low_count = self.battery_low_count.saturating_add(1);
        } else {
            self.battery_low_count = 0;
        }
        if self.battery_low_count >= self.cfg.battery_samples && !self.battery_low {
            self.battery_low = true;
            self.take(Failsafe::BatteryLow, now);
        }
    }

    fn check_mocap(&mut self, now: Instant) {
        let Some(limit) = self.cfg.mocap_land_s else {
            return;
        };
        let stale = self
            .mocap_at
            .is_none_or(|t| now.duration_since(t).as_secs_f64() > limit);
        if stale && self.is_flying() && self.failsafe.is_none() {
            self.take(Failsafe::MocapLost, now);
        }
    }

    fn take(&mut self, why: Failsafe, now: Instant) {
        if self.failsafe.is_some() || self.mode == Mode::Stopped {
            return;
        }
        if self.is_flying() || matches!(self.mode, Mode::HighLevel | Mode::Stream(_)) {
            self.failsafe = Some(why);
            self.land(0.0, now);
        }
    }

    /// The state the commander gets.
    pub fn publish(&self, now: Instant, unix_ns: u64) -> DroneState {
        let st = self.session.state();
        let mut flags = 0;
        if self.is_flying() {
            flags |= DroneState::FLAG_FLYING;
        }
        let mocap_stale = self.cfg.mocap_land_s.is_some_and(|limit| {
            self.mocap_at
                .is_none_or(|t| now.duration_since(t).as_secs_f64() > limit)
        });
        if self.is_lost() {
            flags |= DroneState::FLAG_LOST | DroneState::FLAG_POSE_INVALID;
        }
        if mocap_stale || st.pose_updates == 0 {
            flags |= DroneState::FLAG_POSE_INVALID;
        }
        // A drone that never connected cannot fly: the failsafe flag lets the commander fly
        // the others without it.
        let never = !self.ever_ready
            && (self.session.phase() == Phase::Failed || self.counters.reconnects > 0);
        if self.failsafe.is_some() || never {
            flags |= DroneState::FLAG_FAILSAFE;
        }
        if self.battery_low {
            flags |= DroneState::FLAG_BATTERY_LOW;
        }
        let [roll, pitch, yaw] = st.rpy_rad;
        DroneState {
            drone: self.cfg.drone,
            flags,
            stamp_ns: unix_ns,
            position_m: st.pos_m.map(f64::from),
            velocity_mps: st.vel_mps.map(f64::from),
            acceleration_mps2: [0.0; 3],
            attitude_rad: [yaw as f64, roll as f64, pitch as f64],
            battery_frac: if st.status_updates > 0 {
                charge_from_voltage(st.vbat_v) as f64
            } else {
                f64::NAN
            },
        }
    }
}
