//! One PX4 vehicle's MAVLink session: our heartbeat at 1 Hz, the vehicle's heartbeat watch,
//! the setpoint stream, OFFBOARD and arming with acks and retries, telemetry → [`DroneState`],
//! and the bridge's failsafes (commander silence → hold, then land).
//!
//! Acceleration: LOCAL_POSITION_NED carries none, and HIGHRES_IMU is body-frame specific force
//! (gravity included, not streamed on every link), so `acceleration_mps2` is the difference of
//! consecutive LOCAL_POSITION_NED velocities over the vehicle's own `time_boot_ms`, through a
//! first-order low-pass filter of time constant [`VehicleConfig::accel_filter_tau_s`]; a gap of
//! more than 0.5 s (or a clock going back, i.e. a reboot) restarts it from zero.
//!
//! Failure behaviour (what the commander sees in [`DroneState::flags`]):
//! * no vehicle heartbeat for `heartbeat_timeout_s` → `FLAG_LOST | FLAG_POSE_INVALID`;
//! * the engage sequence (OFFBOARD, arming) fails → the error names the vehicle and PX4's reason
//!   ([`Vehicle::take_outcome`]) and the vehicle is reported `FLAG_LOST | FLAG_FAILSAFE` (not
//!   available to the swarm) until an engage succeeds;
//! * the vehicle leaves OFFBOARD by itself after we engaged it (PX4's offboard-loss failsafe
//!   after COM_OF_LOSS_T, an RC override, another GCS) → [`VehicleError::LeftOffboard`] and
//!   `FLAG_FAILSAFE`; the bridge does **not** ask for OFFBOARD again by itself (a TAKEOFF that
//!   merely goes on does not re-engage): only a new ARM or TAKEOFF command (a change of command
//!   kind, i.e. an operator decision) does. LAND and EMERGENCY still work. The flag clears when
//!   an engage succeeds or the vehicle is disarmed on the ground;
//! * commander silence is the bridge runtime's watchdog: it calls [`Vehicle::hold`] (a position
//!   hold streamed where the vehicle is) and [`Vehicle::land`] (AUTO.LAND), and flags the state.
//!
//! [`Vehicle::poll`] never blocks and does not allocate; the `*_blocking` helpers loop over it.
//! Every `now_ns` argument is [`coflyers_wire::clock::monotonic_ns`] time.

use std::io;
use std::net::{ToSocketAddrs, UdpSocket};
use std::time::Duration;

use coflyers_wire::clock::unix_ns;
use coflyers_wire::message::{DroneCommand, DroneState};
use mavlink::dialects::common as mav;
use mavlink::error::MessageReadError;
use mavlink::{Connectable, MavConnection, MavHeader, UdpConfig, UdpMode};

use crate::frames::{SpawnOffset, euler_from_quat, euler_ned_to_enu, ned_to_enu};
use crate::setpoint::{
    Action, OneShot, Setpoint, SetpointMapper, VehicleView, command_for, command_long, to_message,
};

/// PX4 main mode OFFBOARD (`PX4_CUSTOM_MAIN_MODE_OFFBOARD`).
pub const PX4_MAIN_MODE_OFFBOARD: u8 = 6;
/// PX4 main mode AUTO (sub mode LAND = 6).
pub const PX4_MAIN_MODE_AUTO: u8 = 4;

/// PX4's name of a custom-mode word (`AUTO.LOITER`, `POSCTL`, ...).
pub const fn px4_mode_name(custom_mode: u32) -> &'static str {
    let sub = ((custom_mode >> 24) & 0xff) as u8;
    match px4_main_mode(custom_mode) {
        1 => "MANUAL",
        2 => "ALTCTL",
        3 => "POSCTL",
        4 => match sub {
            1 => "AUTO.READY",
            2 => "AUTO.TAKEOFF",
            3 => "AUTO.LOITER",
            4 => "AUTO.MISSION",
            5 => "AUTO.RTL",
            6 => "AUTO.LAND",
            8 => "AUTO.FOLLOW_TARGET",
            9 => "AUTO.PRECLAND",
            _ => "AUTO",
        },
        5 => "ACRO",
        6 => "OFFBOARD",
        7 => "STABILIZED",
        _ => "an unknown mode",
    }
}

/// PX4's custom-mode word: main mode in bits 16–23, sub mode in bits 24–31.
pub const fn px4_custom_mode(main: u8, sub: u8) -> u32 {
    ((main as u32) << 16) | ((sub as u32) << 24)
}

/// The main mode of a PX4 custom-mode word.
pub const fn px4_main_mode(custom_mode: u32) -> u8 {
    ((custom_mode >> 16) & 0xff) as u8
}

/// How to reach and fly one vehicle.
#[derive(Clone, Debug)]
pub struct VehicleConfig {
    /// Our global drone id (DroneState::drone).
    pub drone: u32,
    /// `udpin:host:port` we listen on (PX4 SITL instance i talks to 14540+i).
    pub address: String,
    /// The vehicle's MAVLink system id (SITL: 1+i).
    pub target_system: u8,
    /// Our system id (GCS convention 255).
    pub own_system: u8,
    /// Our component id (190 = mission planner / GCS).
    pub own_component: u8,
    /// Where the vehicle's local origin sits in the world.
    pub spawn: SpawnOffset,
    /// Takeoff height when the command gives none, m above the spawn point.
    pub takeoff_height_m: f64,
    /// Setpoint stream rate, Hz (PX4 needs > 2; we use ≥ 20).
    pub setpoint_rate_hz: f64,
    /// The vehicle is lost after this long without its heartbeat, s.
    pub heartbeat_timeout_s: f64,
    /// Time to wait for one COMMAND_ACK, s.
    pub ack_timeout_s: f64,
    /// Sends of one command before giving up.
    pub ack_attempts: u32,
    /// How long the setpoint stream runs before we ask for OFFBOARD, s (PX4 ≥ 1.16 wants > 1).
    pub prestream_s: f64,
    /// Time constant of the low-pass filter on the velocity differences that give the
    /// acceleration, s.
    pub accel_filter_tau_s: f64,
    /// Position data (LOCAL_POSITION_NED) older than this: pose invalid, not flying, s.
    pub data_timeout_s: f64,
    /// MAVLink 2 message signing (real vehicles over WiFi); `None` sends unsigned.
    pub signing: Option<Signing>,
}

/// MAVLink 2 signing of one link: every message we send is signed with `key`; received
/// messages must carry a valid signature with it (and a fresh timestamp) unless
/// `allow_unsigned`.
#[derive(Clone, PartialEq, Eq)]
pub struct Signing {
    /// The 32-byte secret key shared with the vehicle (PX4: `MAV_SIGN_CFG`, key set by
    /// SETUP_SIGNING).
    pub key: [u8; 32],
    /// Our link id in the signature.
    pub link_id: u8,
    /// Accept unsigned messages from the vehicle too.
    pub allow_unsigned: bool,
}

impl std::fmt::Debug for Signing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Signing")
            .field("key", &"<secret>")
            .field("link_id", &self.link_id)
            .field("allow_unsigned", &self.allow_unsigned)
            .finish()
    }
}

impl Signing {
    /// Parses a key written as 64 hex digits (surrounding whitespace ignored).
    pub fn parse_hex_key(text: &str) -> Option<[u8; 32]> {
        let t = text.trim().as_bytes();
        if t.len() != 64 {
            return None;
        }
        let nib = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
        let mut key = [0u8; 32];
        for (k, pair) in t.chunks(2).enumerate() {
            key[k] = nib(pair[0])? << 4 | nib(pair[1])?;
        }
        Some(key)
    }
}

impl VehicleConfig {
    /// Defaults for SITL instance `index` (0-based), flown as drone `drone`.
    pub fn sitl(drone: u32, index: u16) -> Self {
        Self {
            drone,
            address: format!("udpin:127.0.0.1:{}", 14540u32 + u32::from(index)),
            target_system: (index as u8).wrapping_add(1),
            own_system: 255,
            own_component: 190,
            spawn: SpawnOffset::default(),
            takeoff_height_m: 2.0,
            setpoint_rate_hz: 20.0,
            heartbeat_timeout_s: 3.0,
            ack_timeout_s: 1.0,
            ack_attempts: 3,
            prestream_s: 1.2,
            accel_filter_tau_s: 0.1,
            data_timeout_s: 0.5,
            signing: None,
        }
    }
}

/// A vehicle that failed, naming it.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// The UDP endpoint could not be opened.
    #[error("vehicle {drone} (sysid {sysid}): cannot open `{address}`: {source}")]
    Open {
        drone: u32,
        sysid: u8,
        address: String,
        source: io::Error,
    },
    /// No heartbeat from the vehicle.
    #[error("vehicle {drone} (sysid {sysid}, {address}): no heartbeat within {waited_s} s")]
    NoHeartbeat {
        drone: u32,
        sysid: u8,
        address: String,
        waited_s: f64,
    },
    /// The vehicle answered a command with a failure.
    #[error(
        "vehicle {drone} (sysid {sysid}): {what} rejected: {result:?}{}",
        if reason.is_empty() { String::new() } else { format!(" (PX4: \"{reason}\")") }
    )]
    Rejected {
        drone: u32,
        sysid: u8,
        what: &'static str,
        result: mav::MavResult,
        reason: String,
    },
    /// The vehicle never acknowledged a command.
    #[error(
        "vehicle {drone} (sysid {sysid}): {what} not acknowledged after {attempts} attempts of {timeout_s} s"
    )]
    NoAck {
        drone: u32,
        sysid: u8,
        what: &'static str,
        attempts: u32,
        timeout_s: f64,
    },
    /// The vehicle left OFFBOARD by itself (PX4 failsafe, RC override, another GCS).
    #[error(
        "vehicle {drone} (sysid {sysid}): left OFFBOARD for {mode} (PX4 failsafe: setpoint stream lost, RC or another GCS); reported in failsafe, not re-engaged until a new ARM or TAKEOFF command"
    )]
    LeftOffboard {
        drone: u32,
        sysid: u8,
        mode: &'static str,
    },
    /// A blocking helper ran out of time.
    #[error("vehicle {drone} (sysid {sysid}): {what} not done within {waited_s} s")]
    Timeout {
        drone: u32,
        sysid: u8,
        what: &'static str,
        waited_s: f64,
    },
}

/// Messages read per [`Vehicle::receive`] (bounded work under a flood).
const MAX_MESSAGES_PER_RECEIVE: usize = 1024;
/// How long a rejection waits for PX4's reason after the ack, ns.
const REASON_WAIT_NS: u64 = 500_000_000;
/// Pending notes held.
const NOTES: usize = 4;

/// Something about the link to a vehicle that the bridge says once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Note {
    /// No heartbeat ever arrived.
    NoHeartbeat { waited_s: f64 },
    /// Messages from another system id arrive on the vehicle's port.
    ForeignSystem { sysid: u32 },
    /// The heartbeat stopped: reported lost.
    HeartbeatLost,
    /// The heartbeat is back.
    HeartbeatBack,
    /// Position data stopped: pose invalid, not flying.
    DataStopped { timeout_s: f64 },
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoHeartbeat { waited_s } => write!(
                f,
                "no heartbeat from the vehicle after {waited_s:.1} s (is PX4 running and sending to this port?)"
            ),
            Self::ForeignSystem { sysid } => write!(
                f,
                "messages from system id {sysid} on this port are ignored: check `sysid` / `sysid_base`"
            ),
            Self::HeartbeatLost => write!(f, "heartbeat lost: reported lost"),
            Self::HeartbeatBack => write!(f, "heartbeat back"),
            Self::DataStopped { timeout_s } => write!(
                f,
                "no position data for {timeout_s} s: reported pose invalid, not flying"
            ),
        }
    }
}

/// A rejected command waiting for PX4's reason.
#[derive(Clone, Copy, Debug)]
struct Rejection {
    what: &'static str,
    result: mav::MavResult,
    since_ns: u64,
    acked_ns: u64,
}

/// Chunks of one STATUSTEXT reassembled (`id`, `chunk_seq`; `id` 0 is a single message).
#[derive(Clone, Debug)]
struct StatusText {
    buf: [u8; STATUSTEXT_MAX],
    len: usize,
    id: u16,
    complete: bool,
    since_ns: u64,
}

/// Chunks kept per STATUSTEXT (PX4 splits a text longer than 50 bytes; bounded).
const STATUSTEXT_CHUNKS: usize = 8;
const STATUSTEXT_MAX: usize = 50 * STATUSTEXT_CHUNKS;

impl Default for StatusText {
    fn default() -> Self {
        Self {
            buf: [0; STATUSTEXT_MAX],
            len: 0,
            id: 0,
            complete: false,
            since_ns: 0,
        }
    }
}

impl StatusText {
    /// Adds one STATUSTEXT chunk received at `now_ns`.
    fn add(&mut self, id: u16, chunk_seq: u8, text: &[u8], now_ns: u64) {
        let n = text.iter().position(|&b| b == 0).unwrap_or(text.len());
        if id == 0 || id != self.id || self.complete {
            // A new text (a single message, or the first chunk seen of another id).
            self.buf = [0; STATUSTEXT_MAX];
            self.len = 0;
            self.id = id;
            self.complete = false;
            self.since_ns = now_ns;
        }
        let at = usize::from(chunk_seq) * 50;
        if at + n > STATUSTEXT_MAX {
            self.complete = true;
            return;
        }
        self.buf[at..at + n].copy_from_slice(&text[..n]);
        self.len = self.len.max(at + n);
        // The last chunk is the one that ends before its 50 bytes; a single message is whole.
        if id == 0 || n < text.len().min(50) {
            self.complete = true;
        }
    }

    /// The whole text, if one finished that began at or after `since_ns`.
    fn complete_since(&self, since_ns: u64) -> Option<&[u8]> {
        (self.complete && self.since_ns >= since_ns && self.len > 0).then(|| &self.buf[..self.len])
    }

    /// What arrived of a text that began at or after `since_ns`.
    fn partial_since(&self, since_ns: u64) -> Option<&[u8]> {
        (self.since_ns >= since_ns && self.len > 0).then(|| &self.buf[..self.len])
    }
}

/// Least time between two engage attempts started by TAKEOFF, ns.
const TAKEOFF_ENGAGE_RETRY_NS: u64 = 5_000_000_000;

/// Where the OFFBOARD + arm sequence stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EngageStage {
    /// Not engaging.
    Idle,
    /// Streaming setpoints until the stream is old enough for OFFBOARD.
    Prestream,
    /// Waiting for the OFFBOARD ack.
    Offboard,
    /// Waiting for the arming ack.
    Arming,
    /// Both acked; waiting for a heartbeat that shows armed in OFFBOARD.
    Confirming,
    /// Armed in OFFBOARD.
    Done,
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    what: &'static str,
    command: mav::MavCmd,
    params: [f32; 7],
    confirmation: u8,
    first_sent_ns: u64,
    sent_ns: u64,
    attempts: u32,
}

/// One vehicle's MAVLink session.
pub struct Vehicle {
    cfg: VehicleConfig,
    conn: mavlink::Connection<mav::MavMessage>,
    poll_socket: UdpSocket,
    local_addr: std::net::SocketAddr,
    mapper: SetpointMapper,
    setpoint: Option<Setpoint>,
    stream_since_ns: u64,
    last_stream_ns: u64,
    last_heartbeat_ns: u64,
    heartbeats_sent: u64,
    vehicle_heartbeat_ns: Option<u64>,
    custom_mode: u32,
    armed: bool,
    landed_state: mav::MavLandedState,
    state: DroneState,
    yaw_enu_rad: f64,
    have_position: bool,
    statustext: StatusText,
    rejection: Option<Rejection>,
    /// When the newest LOCAL_POSITION_NED arrived (monotonic).
    position_ns: Option<u64>,
    notes: [Option<Note>; NOTES],
    noted_foreign: bool,
    noted_never: bool,
    noted_lost: bool,
    noted_stale: bool,
    pending: Option<Pending>,
    outcome: Option<Result<&'static str, VehicleError>>,
    /// When a TAKEOFF last started the engage sequence (retried at most every 5 s, as the
    /// original's offboard attempts).
    takeoff_engage_ns: Option<u64>,
    engage: EngageStage,
    confirm_since_ns: u64,
    /// The vehicle left OFFBOARD by itself after we engaged it.
    vehicle_failsafe: bool,
    /// The last engage failed: not available to the swarm until one succeeds.
    unavailable: bool,
    /// The previous command's kind (edges are operator decisions).
    last_kind: Option<coflyers_wire::message::CommandKind>,
    /// Vehicle time and ENU velocity of the previous LOCAL_POSITION_NED.
    last_velocity: Option<(u32, [f64; 3])>,
    start_ns: u64,
    period_ns: u64,
}

impl Vehicle {
    /// Opens the UDP endpoint of `cfg.address` (`udpin:host:port`; port 0 picks a free one,
    /// see [`Vehicle::local_port`]).
    pub fn open(cfg: VehicleConfig, now_ns: u64) -> Result<Self, VehicleError> {
        let open_err = |source: io::Error| VehicleError::Open {
            drone: cfg.drone,
            sysid: cfg.target_system,
            address: cfg.address.clone(),
            source,
        };
        let Some(host_port) = cfg.address.strip_prefix("udpin:") else {
            return Err(open_err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "only `udpin:host:port` addresses are supported",
            )));
        };
        let addr = host_port
            .to_socket_addrs()
            .map_err(open_err)?
            .next()
            .ok_or_else(|| open_err(io::Error::new(io::ErrorKind::InvalidInput, "no address")))?;
        let socket = UdpSocket::bind(addr).map_err(open_err)?;
        let local_addr = socket.local_addr().map_err(open_err)?;
        // A second handle on the same socket for readiness polling (mavlink owns the first).
        let poll_socket = socket.try_clone().map_err(open_err)?;
        let mut conn = UdpConfig::from_socket(socket, UdpMode::Udpin)
            .and_then(|c| c.connect::<mav::MavMessage>())
            .map_err(open_err)?;
        conn.set_protocol_version(mavlink::MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        if let Some(s) = &cfg.signing {
            conn.setup_signing(Some(mavlink::SigningConfig::new(
                s.key,
                s.link_id,
                true,
                s.allow_unsigned,
            )));
        }
        let mapper = SetpointMapper::new(cfg.spawn, cfg.takeoff_height_m);
        let rate = if cfg.setpoint_rate_hz.is_finite() && cfg.setpoint_rate_hz > 0.0 {
            cfg.setpoint_rate_hz
        } else {
            20.0
        };
        let state = DroneState {
            drone: cfg.drone,
            flags: DroneState::FLAG_POSE_INVALID | DroneState::FLAG_LOST,
            battery_frac: f64::NAN,
            ..DroneState::default()
        };
        Ok(Self {
            mapper,
            conn,
            poll_socket,
            local_addr,
            setpoint: None,
            stream_since_ns: 0,
            last_stream_ns: 0,
            last_heartbeat_ns: 0,
            heartbeats_sent: 0,
            vehicle_heartbeat_ns: None,
            custom_mode: 0,
            armed: false,
            landed_state: mav::MavLandedState::MAV_LANDED_STATE_UNDEFINED,
            state,
            yaw_enu_rad: 0.0,
            have_position: false,
            statustext: StatusText::default(),
            rejection: None,
            position_ns: None,
            notes: [None; NOTES],
            noted_foreign: false,
            noted_never: false,
            noted_lost: false,
            noted_stale: false,
            pending: None,
            outcome: None,
            takeoff_engage_ns: None,
            engage: EngageStage::Idle,
            confirm_since_ns: 0,
            vehicle_failsafe: false,
            unavailable: false,
            last_kind: None,
            last_velocity: None,
            start_ns: now_ns,
            period_ns: (1e9 / rate) as u64,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VehicleConfig {
        &self.cfg
    }

    /// The vehicle's socket (a handle for readiness polling; reading stays [`Vehicle::poll`]'s).
    pub fn socket(&self) -> &UdpSocket {
        &self.poll_socket
    }

    /// The UDP port we listen on.
    pub fn local_port(&self) -> u16 {
        self.local_addr.port()
    }

    /// True once a heartbeat arrived within the heartbeat timeout.
    pub fn connected(&self, now_ns: u64) -> bool {
        self.vehicle_heartbeat_ns
            .is_some_and(|t| now_ns.saturating_sub(t) as f64 * 1e-9 < self.cfg.heartbeat_timeout_s)
    }

    /// Armed, per the vehicle's heartbeat.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// In OFFBOARD, per the vehicle's heartbeat.
    pub fn in_offboard(&self) -> bool {
        px4_main_mode(self.custom_mode) == PX4_MAIN_MODE_OFFBOARD
    }

    /// The vehicle's custom-mode word from its last heartbeat.
    pub fn custom_mode(&self) -> u32 {
        self.custom_mode
    }

    /// The OFFBOARD + arm sequence's stage.
    pub fn engage_stage(&self) -> EngageStage {
        self.engage
    }

    /// Heartbeats we sent.
    pub fn heartbeats_sent(&self) -> u64 {
        self.heartbeats_sent
    }

    /// The setpoint being streamed, if any.
    pub fn setpoint(&self) -> Option<&Setpoint> {
        self.setpoint.as_ref()
    }

    /// The newest state (world ENU).
    pub fn state(&self) -> DroneState {
        self.state
    }

    /// The state to publish at `now_ns`: the vehicle's newest data, but a vehicle whose
    /// position data stopped for `data_timeout_s` is `FLAG_POSE_INVALID` and not flying (its
    /// last known state is not evidence that it flies).
    pub fn state_at(&self, now_ns: u64) -> DroneState {
        let mut s = self.state;
        if self.data_stale(now_ns) {
            s.flags |= DroneState::FLAG_POSE_INVALID;
            s.flags &= !DroneState::FLAG_FLYING;
        }
        s
    }

    fn data_stale(&self, now_ns: u64) -> bool {
        self.position_ns
            .is_some_and(|t| now_ns.saturating_sub(t) as f64 * 1e-9 > self.cfg.data_timeout_s)
    }

    /// Takes the oldest unreported note (each said once: no heartbeat ever, another system id
    /// on the port, heartbeat lost, data stopped).
    pub fn take_note(&mut self) -> Option<Note> {
        let k = self.notes.iter().position(Option::is_some)?;
        self.notes[k].take()
    }

    fn note(&mut self, n: Note) {
        if let Some(slot) = self.notes.iter_mut().find(|s| s.is_none()) {
            *slot = Some(n);
        }
    }

    /// The once-said notes about the link to the vehicle.
    fn watch(&mut self, now_ns: u64) {
        let waited_s = now_ns.saturating_sub(self.start_ns) as f64 * 1e-9;
        if self.vehicle_heartbeat_ns.is_none()
            && !self.noted_never
            && waited_s > self.cfg.heartbeat_timeout_s
        {
            self.noted_never = true;
            self.note(Note::NoHeartbeat { waited_s });
        }
        let lost = self.vehicle_heartbeat_ns.is_some() && !self.connected(now_ns);
        if lost != self.noted_lost {
            self.noted_lost = lost;
            self.note(if lost {
                Note::HeartbeatLost
            } else {
                Note::HeartbeatBack
            });
        }
        let stale = self.data_stale(now_ns);
        if stale != self.noted_stale {
            self.noted_stale = stale;
            if stale {
                self.note(Note::DataStopped {
                    timeout_s: self.cfg.data_timeout_s,
                });
            }
        }
    }

    /// Reports a pending rejection once PX4's reason is whole (or waited for long enough, or
    /// `force`).
    fn finish_rejection(&mut self, now_ns: u64, force: bool) {
        let Some(r) = self.rejection else { return };
        let text = self.statustext.complete_since(r.since_ns);
        if text.is_none() && !force && now_ns.saturating_sub(r.acked_ns) < REASON_WAIT_NS {
            return;
        }
        let reason = text
            .or_else(|| self.statustext.partial_since(r.since_ns))
            .map(|b| String::from_utf8_lossy(b).into_owned())
            .unwrap_or_default();
        self.rejection = None;
        self.outcome = Some(Err(VehicleError::Rejected {
            drone: self.cfg.drone,
            sysid: self.cfg.target_system,
            what: r.what,
            result: r.result,
            reason,
        }));
    }

    /// Takes the result of the last finished one-shot command or engage sequence:
    /// `Ok(what)` or the error naming the vehicle.
    pub fn take_outcome(&mut self) -> Option<Result<&'static str, VehicleError>> {
        self.outcome.take()
    }

    fn view(&self) -> VehicleView {
        VehicleView {
            position_m: self.state.position_m,
            yaw_rad: self.yaw_enu_rad,
        }
    }

    /// True while the vehicle is in a failsafe PX4 chose (it left OFFBOARD by itself).
    pub fn in_vehicle_failsafe(&self) -> bool {
        self.vehicle_failsafe
    }

    /// Applies one commander command (and notes that the commander is alive).
    pub fn apply(&mut self, cmd: &DroneCommand, now_ns: u64) {
        let edge = cmd.is_valid() && self.last_kind != Some(cmd.kind);
        if cmd.is_valid() {
            self.last_kind = Some(cmd.kind);
        }
        let view = self.view();
        match self.mapper.apply(cmd, &view) {
            Action::Keep => {}
            Action::Stream(sp) => self.stream(sp, now_ns),
            Action::Command(OneShot::Arm) => self.start_engage(now_ns),
            Action::Command(c) => self.start_one_shot(c, now_ns),
        }
        // A takeoff implies arming and OFFBOARD (as the original's TAKEOFF did): the commander's
        // takeoff mode sends TAKEOFF only, so a disarmed vehicle is engaged here, once. After
        // PX4 took the vehicle out of OFFBOARD, only a new TAKEOFF (an edge) engages again.
        if cmd.kind == coflyers_wire::message::CommandKind::TAKEOFF
            && (edge || !self.vehicle_failsafe)
            && !(self.armed && self.in_offboard())
            && self.engage == EngageStage::Idle
            && self.pending.is_none()
            && (edge
                || self
                    .takeoff_engage_ns
                    .is_none_or(|t| now_ns.saturating_sub(t) > TAKEOFF_ENGAGE_RETRY_NS))
        {
            self.takeoff_engage_ns = Some(now_ns);
            self.start_engage(now_ns);
        }
    }

    /// Streams `sp` from now on (starting the stream if it was not running).
    pub fn stream(&mut self, sp: Setpoint, now_ns: u64) {
        if self.setpoint.is_none() {
            self.stream_since_ns = now_ns;
            self.last_stream_ns = 0;
        }
        self.setpoint = Some(sp);
    }

    /// Starts the OFFBOARD + arm sequence: stream (a hold at the current position if nothing
    /// is streamed yet) for `prestream_s`, then DO_SET_MODE OFFBOARD, then arm.
    pub fn start_engage(&mut self, now_ns: u64) {
        if self.setpoint.is_none() {
            let p = self.state.position_m;
            let sp = self.mapper.position(p, self.yaw_enu_rad);
            self.stream(sp, now_ns);
        }
        self.engage = EngageStage::Prestream;
    }

    /// Sends a one-shot command (land, forced disarm, arm alone) with acks and retries.
    pub fn start_one_shot(&mut self, c: OneShot, now_ns: u64) {
        let what = match c {
            OneShot::Arm => "arming",
            OneShot::Land => "land",
            OneShot::ForceDisarm => "emergency disarm",
        };
        if !matches!(c, OneShot::Arm) {
            self.engage = EngageStage::Idle;
        }
        if matches!(c, OneShot::ForceDisarm | OneShot::Land) {
            self.setpoint = None;
        }
        let msg = command_for(c, self.cfg.target_system, 0);
        self.start_command(what, msg, now_ns);
    }

    fn start_offboard(&mut self, now_ns: u64) {
        let msg = command_long(
            mav::MavCmd::MAV_CMD_DO_SET_MODE,
            self.cfg.target_system,
            0,
            [
                mav::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
                f32::from(PX4_MAIN_MODE_OFFBOARD),
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        );
        self.start_command("offboard", msg, now_ns);
    }

    fn start_command(&mut self, what: &'static str, msg: mav::MavMessage, now_ns: u64) {
        let mav::MavMessage::COMMAND_LONG(c) = msg else {
            return;
        };
        let p = Pending {
            what,
            command: c.command,
            params: [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ],
            confirmation: 0,
            first_sent_ns: now_ns,
            sent_ns: now_ns,
            attempts: 1,
        };
        self.pending = Some(p);
        self.send_pending(&p);
    }

    fn send_pending(&mut self, p: &Pending) {
        let msg = command_long(p.command, self.cfg.target_system, p.confirmation, p.params);
        self.send(&msg);
    }

    fn send(&mut self, msg: &mav::MavMessage) {
        let header = MavHeader {
            system_id: u32::from(self.cfg.own_system),
            component_id: self.cfg.own_component,
            sequence: 0,
        };
        // A send error (no peer yet, buffer full) is like a lost datagram: the stream and the
        // command retries cover it.
        let _ = self.conn.send(&header, msg);
    }

    /// Drains received messages, sends our heartbeat and the setpoint stream when due, retries
    /// or times out the pending command, advances the engage sequence and the failsafes.
    pub fn poll(&mut self, now_ns: u64) {
        self.receive(now_ns);
        self.watch(now_ns);
        self.finish_rejection(now_ns, false);
        if self.heartbeats_sent == 0
            || now_ns.saturating_sub(self.last_heartbeat_ns) >= 1_000_000_000
        {
            let hb = mav::MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: mav::MavType::MAV_TYPE_GCS,
                autopilot: mav::MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: mav::MavModeFlag::empty(),
                system_status: mav::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            });
            self.send(&hb);
            self.last_heartbeat_ns = now_ns;
            self.heartbeats_sent += 1;
        }
        if let Some(sp) = self.setpoint
            && now_ns.saturating_sub(self.last_stream_ns) >= self.period_ns
        {
            let t_ms = (now_ns.saturating_sub(self.start_ns) / 1_000_000) as u32;
            let msg = to_message(&sp, self.cfg.target_system, t_ms);
            self.send(&msg);
            self.last_stream_ns = now_ns;
        }
        if let Some(mut p) = self.pending {
            let waited_s = now_ns.saturating_sub(p.sent_ns) as f64 * 1e-9;
            if waited_s >= self.cfg.ack_timeout_s {
                if p.attempts >= self.cfg.ack_attempts.max(1) {
                    self.pending = None;
                    let e = VehicleError::NoAck {
                        drone: self.cfg.drone,
                        sysid: self.cfg.target_system,
                        what: p.what,
                        attempts: p.attempts,
                        timeout_s: self.cfg.ack_timeout_s,
                    };
                    if self.engage == EngageStage::Idle {
                        self.outcome = Some(Err(e));
                    } else {
                        self.engage_failed(e);
                    }
                } else {
                    p.attempts += 1;
                    p.sent_ns = now_ns;
                    p.confirmation = p.confirmation.saturating_add(1);
                    self.pending = Some(p);
                    self.send_pending(&p);
                }
            }
        }
        if self.engage == EngageStage::Prestream
            && self.pending.is_none()
            && self.setpoint.is_some()
            && now_ns.saturating_sub(self.stream_since_ns) as f64 * 1e-9 >= self.cfg.prestream_s
        {
            if self.in_offboard() {
                self.engage = EngageStage::Arming;
                self.start_one_shot(OneShot::Arm, now_ns);
            } else {
                self.engage = EngageStage::Offboard;
                self.start_offboard(now_ns);
            }
        }
        if self.engage == EngageStage::Confirming {
            if self.armed && self.in_offboard() {
                self.engage = EngageStage::Done;
                self.unavailable = false;
                self.vehicle_failsafe = false;
                self.outcome = Some(Ok("engage"));
            } else if now_ns.saturating_sub(self.confirm_since_ns) as f64 * 1e-9
                > self.cfg.heartbeat_timeout_s
            {
                self.engage_failed(VehicleError::Timeout {
                    drone: self.cfg.drone,
                    sysid: self.cfg.target_system,
                    what: "armed OFFBOARD heartbeat after the acks",
                    waited_s: self.cfg.heartbeat_timeout_s,
                });
            }
        }
        self.update_flags(now_ns);
    }

    /// Drains every received message (bounded per call) without sending anything.
    pub fn receive(&mut self, now_ns: u64) {
        for _ in 0..MAX_MESSAGES_PER_RECEIVE {
            match self.conn.try_recv() {
                Ok((header, msg)) => self.handle(header, &msg, now_ns),
                Err(MessageReadError::Io(e)) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(MessageReadError::Io(e)) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(MessageReadError::Io(_)) => break,
                Err(MessageReadError::Parse(_)) => {}
            }
        }
    }

    fn handle(&mut self, header: MavHeader, msg: &mav::MavMessage, now_ns: u64) {
        if header.system_id != u32::from(self.cfg.target_system) {
            if !self.noted_foreign
                && !matches!(msg, mav::MavMessage::HEARTBEAT(h) if h.mavtype == mav::MavType::MAV_TYPE_GCS)
            {
                self.noted_foreign = true;
                self.note(Note::ForeignSystem {
                    sysid: header.system_id,
                });
            }
            return;
        }
        match msg {
            mav::MavMessage::HEARTBEAT(h) => {
                if h.mavtype == mav::MavType::MAV_TYPE_GCS || header.component_id != 1 {
                    return;
                }
                self.vehicle_heartbeat_ns = Some(now_ns);
                self.custom_mode = h.custom_mode;
                self.armed = h
                    .base_mode
                    .contains(mav::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                if self.engage == EngageStage::Done && !self.in_offboard() {
                    self.engage = EngageStage::Idle;
                    self.vehicle_failsafe = true;
                    self.outcome = Some(Err(VehicleError::LeftOffboard {
                        drone: self.cfg.drone,
                        sysid: self.cfg.target_system,
                        mode: px4_mode_name(self.custom_mode),
                    }));
                }
                if self.vehicle_failsafe
                    && !self.armed
                    && self.landed_state == mav::MavLandedState::MAV_LANDED_STATE_ON_GROUND
                {
                    self.vehicle_failsafe = false;
                }
            }
            mav::MavMessage::LOCAL_POSITION_NED(l) => {
                let p = [f64::from(l.x), f64::from(l.y), f64::from(l.z)];
                let v = [f64::from(l.vx), f64::from(l.vy), f64::from(l.vz)];
                self.state.position_m = self.cfg.spawn.local_ned_to_world_enu(p);
                let v_enu = ned_to_enu(v);
                self.update_acceleration(l.time_boot_ms, v_enu);
                self.state.velocity_mps = v_enu;
                self.state.stamp_ns = unix_ns();
                self.have_position = true;
                self.position_ns = Some(now_ns);
            }
            mav::MavMessage::ATTITUDE_QUATERNION(a) => {
                let q = [a.q1, a.q2, a.q3, a.q4].map(f64::from);
                let [r, p, y] = euler_from_quat(q);
                let [re, pe, ye] = euler_ned_to_enu(r, p, y);
                self.yaw_enu_rad = ye;
                self.state.attitude_rad = [ye, re, pe];
            }
            mav::MavMessage::BATTERY_STATUS(b) => {
                self.state.battery_frac = if b.battery_remaining < 0 {
                    f64::NAN
                } else {
                    f64::from(b.battery_remaining) / 100.0
                };
            }
            mav::MavMessage::EXTENDED_SYS_STATE(e) => {
                self.landed_state = e.landed_state;
            }
            mav::MavMessage::STATUSTEXT(s) => {
                self.statustext.add(s.id, s.chunk_seq, &s.text[..], now_ns);
                self.finish_rejection(now_ns, false);
            }
            mav::MavMessage::COMMAND_ACK(a) => self.handle_ack(a, now_ns),
            _ => {}
        }
    }

    fn update_acceleration(&mut self, t_ms: u32, v_enu: [f64; 3]) {
        match self.last_velocity {
            Some((t0, _)) if t_ms == t0 => return,
            Some((t0, v0)) if t_ms > t0 && t_ms - t0 <= 500 => {
                let dt = f64::from(t_ms - t0) * 1e-3;
                let tau = self.cfg.accel_filter_tau_s.max(0.0);
                let alpha = dt / (tau + dt);
                let a = &mut self.state.acceleration_mps2;
                for k in 0..3 {
                    let raw = (v_enu[k] - v0[k]) / dt;
                    a[k] += alpha * (raw - a[k]);
                }
            }
            _ => self.state.acceleration_mps2 = [0.0; 3],
        }
        self.last_velocity = Some((t_ms, v_enu));
    }

    fn engage_failed(&mut self, e: VehicleError) {
        self.engage = EngageStage::Idle;
        self.unavailable = true;
        self.outcome = Some(Err(e));
    }

    fn handle_ack(&mut self, a: &mav::COMMAND_ACK_DATA, now_ns: u64) {
        let Some(p) = self.pending else { return };
        if a.command != p.command {
            return;
        }
        match a.result {
            mav::MavResult::MAV_RESULT_IN_PROGRESS => {
                // Keep waiting without resending.
                if let Some(pp) = self.pending.as_mut() {
                    pp.sent_ns = now_ns;
                }
            }
            mav::MavResult::MAV_RESULT_ACCEPTED => {
                self.pending = None;
                match (self.engage, p.what) {
                    (EngageStage::Offboard, "offboard") => {
                        self.engage = EngageStage::Arming;
                        self.start_one_shot(OneShot::Arm, now_ns);
                    }
                    (EngageStage::Arming, "arming") => {
                        self.engage = EngageStage::Confirming;
                        self.confirm_since_ns = now_ns;
                    }
                    _ => self.outcome = Some(Ok(p.what)),
                }
            }
            result => {
                self.pending = None;
                let during_engage = self.engage != EngageStage::Idle;
                self.engage = EngageStage::Idle;
                self.unavailable |= during_engage;
                // PX4's reason (STATUSTEXT, maybe in chunks) may come before or after the ack:
                // the rejection is reported once the text is whole, or after REASON_WAIT_NS.
                self.rejection = Some(Rejection {
                    what: p.what,
                    result,
                    since_ns: p.first_sent_ns,
                    acked_ns: now_ns,
                });
                self.finish_rejection(now_ns, false);
            }
        }
    }

    fn flying(&self) -> bool {
        matches!(
            self.landed_state,
            mav::MavLandedState::MAV_LANDED_STATE_IN_AIR
                | mav::MavLandedState::MAV_LANDED_STATE_TAKEOFF
                | mav::MavLandedState::MAV_LANDED_STATE_LANDING
        )
    }

    fn update_flags(&mut self, now_ns: u64) {
        let mut f = 0;
        if self.flying() {
            f |= DroneState::FLAG_FLYING;
        }
        if !self.have_position {
            f |= DroneState::FLAG_POSE_INVALID;
        }
        if !self.connected(now_ns) {
            f |= DroneState::FLAG_LOST | DroneState::FLAG_POSE_INVALID;
        }
        if self.unavailable {
            f |= DroneState::FLAG_LOST | DroneState::FLAG_FAILSAFE;
        }
        if self.vehicle_failsafe {
            f |= DroneState::FLAG_FAILSAFE;
        }
        self.state.flags = f;
    }

    /// Holds the position where the vehicle is (the runtime's silence hold), if it flies.
    pub fn hold(&mut self, now_ns: u64) {
        if self.flying() {
            let sp = self
                .mapper
                .position(self.state.position_m, self.yaw_enu_rad);
            self.stream(sp, now_ns);
        }
    }

    /// Lands (AUTO.LAND; the runtime's silence land and stop policy), if it flies.
    pub fn land(&mut self, now_ns: u64) {
        if self.flying() {
            self.start_one_shot(OneShot::Land, now_ns);
        }
    }

    fn err_timeout(&self, what: &'static str, waited_s: f64) -> VehicleError {
        VehicleError::Timeout {
            drone: self.cfg.drone,
            sysid: self.cfg.target_system,
            what,
            waited_s,
        }
    }

    /// Polls until the vehicle's heartbeat arrives or `timeout_s` passes.
    pub fn wait_heartbeat_blocking(&mut self, timeout_s: f64) -> Result<(), VehicleError> {
        let t0 = coflyers_wire::clock::monotonic_ns();
        loop {
            let now = coflyers_wire::clock::monotonic_ns();
            self.poll(now);
            if self.connected(now) {
                return Ok(());
            }
            if (now - t0) as f64 * 1e-9 > timeout_s {
                return Err(VehicleError::NoHeartbeat {
                    drone: self.cfg.drone,
                    sysid: self.cfg.target_system,
                    address: self.cfg.address.clone(),
                    waited_s: timeout_s,
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Polls until the pending command or engage sequence finishes (or `timeout_s` passes)
    /// and returns its outcome.
    pub fn wait_outcome_blocking(&mut self, timeout_s: f64) -> Result<&'static str, VehicleError> {
        let t0 = coflyers_wire::clock::monotonic_ns();
        loop {
            let now = coflyers_wire::clock::monotonic_ns();
            self.poll(now);
            if let Some(o) = self.take_outcome() {
                return o;
            }
            if (now - t0) as f64 * 1e-9 > timeout_s {
                return Err(self.err_timeout("command", timeout_s));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Engages (stream, OFFBOARD, arm) and waits for the result.
    pub fn engage_blocking(&mut self, timeout_s: f64) -> Result<(), VehicleError> {
        self.start_engage(coflyers_wire::clock::monotonic_ns());
        self.wait_outcome_blocking(timeout_s).map(|_| ())
    }
}
