//! OptiTrack Motive's NatNet stream as a [`MocapSource`].
//!
//! Multicast (Motive's default): frames arrive on the group (239.255.42.99) at the data port
//! (1511), joined on the configured local interface; a separate command socket sends
//! NAT_CONNECT to the server's command port (1510). Unicast: one socket, bound to the local
//! interface at the data port, carries the commands and receives the frames (Motive answers
//! and streams to the address the NAT_CONNECT came from); it can send NAT_KEEPALIVE
//! periodically.
//!
//! The SERVERINFO reply gives the NatNet version (the frame layout depends on it) and the
//! camera clock frequency (for latency); without a reply the configured version is used and
//! latency is NaN. A later SERVERINFO (a late reply) still updates both.

pub mod wire;

use std::io::ErrorKind;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::time::{Duration, Instant};

use crate::frame::{UpAxis, normalize_quaternion};
use crate::source::{BodySample, MocapError, MocapSource, MocapStats};
use wire::{DecodedFrame, NatNetVersion, ServerInfo};

/// NatNet's default multicast group.
pub const DEFAULT_MULTICAST_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);
/// NatNet's default data port.
pub const DEFAULT_DATA_PORT: u16 = 1511;
/// NatNet's default command port.
pub const DEFAULT_COMMAND_PORT: u16 = 1510;
/// Receive buffer: the largest UDP datagram.
const RECV_BYTES: usize = 65_536;
/// At most this many datagrams are read per socket per poll (bounded work under a flood).
const MAX_DATAGRAMS_PER_POLL: usize = 4096;

/// How the data stream reaches us.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Connection {
    /// Frames to a multicast group (Motive's default).
    Multicast {
        /// The group, default [`DEFAULT_MULTICAST_GROUP`].
        group: Ipv4Addr,
    },
    /// Frames sent to the address our NAT_CONNECT came from.
    Unicast,
}

/// Everything a [`NatNetSource`] needs.
#[derive(Clone, Debug, PartialEq)]
pub struct NatNetConfig {
    /// Motive's address (datagrams from any other address are counted `foreign`).
    pub server_addr: Ipv4Addr,
    /// Our interface towards Motive (joins the group there; unicast binds there).
    pub local_addr: Ipv4Addr,
    /// Multicast or unicast.
    pub connection: Connection,
    /// Data port (1511). Unicast: the port we bind (0 = kernel-chosen).
    pub data_port: u16,
    /// Motive's command port (1510).
    pub command_port: u16,
    /// The stream's up axis (Motive's default is Y).
    pub up_axis: UpAxis,
    /// Rigid-body streaming id → global drone id; other ids are counted `unmapped`.
    pub body_map: Vec<(i32, u32)>,
    /// Where the mocap origin lies in the ENU world frame, m (added after axis conversion).
    pub origin_offset_m: [f64; 3],
    /// Frame layout used until (or without) a SERVERINFO reply.
    pub fallback_version: NatNetVersion,
    /// How long construction waits for SERVERINFO (0 = send NAT_CONNECT but do not wait), s.
    pub handshake_timeout_s: f64,
    /// Unicast only: send NAT_KEEPALIVE (and NAT_CONNECT again until answered) this often, s.
    pub keepalive_interval_s: Option<f64>,
    /// Refuse datagrams whose header payload size differs from the datagram.
    pub check_declared_size: bool,
}

impl NatNetConfig {
    /// Motive's defaults: multicast 239.255.42.99, ports 1511 / 1510, Y-up, NatNet 4.1
    /// fallback, 1 s handshake, an empty body map.
    pub fn new(server_addr: Ipv4Addr, local_addr: Ipv4Addr) -> Self {
        Self {
            server_addr,
            local_addr,
            connection: Connection::Multicast {
                group: DEFAULT_MULTICAST_GROUP,
            },
            data_port: DEFAULT_DATA_PORT,
            command_port: DEFAULT_COMMAND_PORT,
            up_axis: UpAxis::Y,
            body_map: Vec::new(),
            origin_offset_m: [0.0; 3],
            fallback_version: NatNetVersion::V4_1,
            handshake_timeout_s: 1.0,
            keepalive_interval_s: Some(1.0),
            check_declared_size: true,
        }
    }
}

/// What a [`NatNetSource`] learnt from the server.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SessionInfo {
    /// The SERVERINFO reply, if any arrived.
    pub server: Option<ServerInfo>,
    /// The frame layout in use.
    pub version: NatNetVersion,
    /// Motive's frame rate, if it answered the "FrameRate" request, Hz.
    pub frame_rate_hz: Option<f64>,
}

/// A NatNet client that decodes NAT_FRAMEOFDATA strictly.
pub struct NatNetSource {
    config: NatNetConfig,
    describe: String,
    /// Multicast: the group socket. Unicast: `None` (the command socket gets everything).
    data: Option<UdpSocket>,
    command: UdpSocket,
    server_command: SocketAddr,
    /// Sorted by body id.
    body_map: Vec<(i32, u32)>,
    buf: Box<[u8]>,
    frame: DecodedFrame,
    session: SessionInfo,
    awaiting_frame_rate: bool,
    stats: MocapStats,
    last_keepalive_ns: Option<u64>,
}

fn io_err(place: String) -> impl FnOnce(std::io::Error) -> MocapError {
    move |source| MocapError::Io { place, source }
}

fn config_err(place: &str, message: String) -> MocapError {
    MocapError::Config {
        place: place.to_string(),
        message,
    }
}

impl NatNetSource {
    /// Opens the sockets, sends NAT_CONNECT and waits up to `handshake_timeout_s` for
    /// SERVERINFO (and Motive's frame rate).
    pub fn connect(config: NatNetConfig) -> Result<Self, MocapError> {
        if !config.fallback_version.is_supported() {
            return Err(config_err(
                "natnet fallback_version",
                format!(
                    "NatNet {} is not supported (3.x and 4.x are)",
                    config.fallback_version
                ),
            ));
        }
        if !(config.handshake_timeout_s.is_finite() && config.handshake_timeout_s >= 0.0) {
            return Err(config_err(
                "natnet handshake_timeout_s",
                format!("{} is not a duration", config.handshake_timeout_s),
            ));
        }
        if let Some(k) = config.keepalive_interval_s
            && !(k.is_finite() && k > 0.0)
        {
            return Err(config_err(
                "natnet keepalive_interval_s",
                format!("{k} is not a positive duration"),
            ));
        }
        if config.origin_offset_m.iter().any(|v| !v.is_finite()) {
            return Err(config_err(
                "natnet origin_offset_m",
                "must be finite".to_string(),
            ));
        }
        let mut body_map = config.body_map.clone();
        body_map.sort_unstable();
        for pair in body_map.windows(2) {
            if pair[0].0 == pair[1].0 {
                return Err(config_err(
                    "natnet body_map",
                    format!(
                        "rigid body {} maps to both drone {} and drone {}",
                        pair[0].0, pair[0].1, pair[1].1
                    ),
                ));
            }
        }
        let (data, command) = match config.connection {
            Connection::Multicast { group } => {
                if !group.is_multicast() {
                    return Err(config_err(
                        "natnet connection group",
                        format!("{group} is not a multicast address"),
                    ));
                }
                let data = open_multicast(group, config.local_addr, config.data_port)?;
                let command =
                    UdpSocket::bind(SocketAddrV4::new(config.local_addr, 0)).map_err(io_err(
                        format!("binding the NatNet command socket on {}", config.local_addr),
                    ))?;
                (Some(data), command)
            }
            Connection::Unicast => {
                let command =
                    UdpSocket::bind(SocketAddrV4::new(config.local_addr, config.data_port))
                        .map_err(io_err(format!(
                            "binding the NatNet unicast socket {}:{} (NatNet data port)",
                            config.local_addr, config.data_port
                        )))?;
                (None, command)
            }
        };
        let server_command =
            SocketAddr::V4(SocketAddrV4::new(config.server_addr, config.command_port));
        let mode = match config.connection {
            Connection::Multicast { group } => format!("multicast {group}"),
            Connection::Unicast => "unicast".to_string(),
        };
        let local = match &data {
            Some(d) => d.local_addr(),
            None => command.local_addr(),
        }
        .map_err(io_err("reading the NatNet data socket address".to_string()))?;
        let describe = format!(
            "natnet {}:{} from {} ({mode}, {:?}-up)",
            config.local_addr,
            local.port(),
            config.server_addr,
            config.up_axis
        );
        let session = SessionInfo {
            server: None,
            version: config.fallback_version,
            frame_rate_hz: None,
        };
        let mut source = Self {
            describe,
            data,
            command,
            server_command,
            body_map,
            buf: vec![0u8; RECV_BYTES].into_boxed_slice(),
            frame: DecodedFrame::new(),
            session,
            awaiting_frame_rate: false,
            stats: MocapStats::default(),
            last_keepalive_ns: None,
            config,
        };
        source.handshake()?;
        Ok(source)
    }

    fn send_command(&self, datagram: &[u8], what: &str) -> Result<(), MocapError> {
        match self.command.send_to(datagram, self.server_command) {
            Ok(_) => Ok(()),
            // Nobody listens (yet): unicast keeps retrying NAT_CONNECT; not a failure.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => Ok(()),
            Err(source) => Err(MocapError::Io {
                place: format!(
                    "sending {what} to the NatNet command port {}",
                    self.server_command
                ),
                source,
            }),
        }
    }

    fn send_connect(&self) -> Result<(), MocapError> {
        let mut c = [0u8; wire::CONNECT_BYTES];
        let n = wire::encode_connect(&mut c);
        self.send_command(&c[..n], "NAT_CONNECT")
    }

    fn handshake(&mut self) -> Result<(), MocapError> {
        self.send_connect()?;
        let deadline = Instant::now() + Duration::from_secs_f64(self.config.handshake_timeout_s);
        let place = format!("waiting for SERVERINFO from {}", self.server_command);
        loop {
            let now = Instant::now();
            if now >= deadline || (self.session.server.is_some() && !self.awaiting_frame_rate) {
                break;
            }
            self.command
                .set_read_timeout(Some((deadline - now).max(Duration::from_millis(1))))
                .map_err(io_err(place.clone()))?;
            match self.command.recv_from(&mut self.buf) {
                Ok((n, from)) => {
                    if from.ip() != IpAddr::V4(self.config.server_addr) {
                        continue;
                    }
                    let Ok((id, payload)) =
                        wire::split_header(&self.buf[..n], self.config.check_declared_size)
                    else {
                        continue;
                    };
                    match id {
                        wire::NAT_SERVERINFO => {
                            if let Ok(info) = wire::decode_server_info(payload) {
                                self.apply_server_info(info);
                                let mut req = [0u8; 32];
                                if let Some(n) = wire::encode_request(&mut req, "FrameRate") {
                                    self.send_command(&req[..n], "the FrameRate request")?;
                                    self.awaiting_frame_rate = true;
                                }
                            }
                        }
                        wire::NAT_RESPONSE | wire::NAT_UNRECOGNIZED_REQUEST => {
                            let value = four_bytes(id, payload);
                            self.apply_response(value);
                        }
                        _ => {}
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(MocapError::Io { place, source: e }),
            }
        }
        self.command
            .set_read_timeout(None)
            .map_err(io_err(place.clone()))?;
        self.command
            .set_nonblocking(true)
            .map_err(io_err(place.clone()))?;
        if let Some(d) = &self.data {
            d.set_nonblocking(true).map_err(io_err(place))?;
        }
        Ok(())
    }

    /// Adopts the server's version; an unsupported one is kept too, so that its frames are
    /// refused (counted malformed) rather than misread with another layout.
    fn apply_server_info(&mut self, info: ServerInfo) {
        self.session.version = info.natnet_version;
        self.session.server = Some(info);
    }

    /// Takes a NAT_RESPONSE to our "FrameRate" request (a 4-byte float), or gives up on an
    /// unrecognised-request answer.
    fn apply_response(&mut self, value: Option<[u8; 4]>) {
        if !self.awaiting_frame_rate {
            return;
        }
        self.awaiting_frame_rate = false;
        if let Some(b) = value {
            let hz = f64::from(f32::from_le_bytes(b));
            if hz.is_finite() && hz > 0.0 {
                self.session.frame_rate_hz = Some(hz);
            }
        }
    }

    /// What the server told us (version, clock, frame rate).
    pub fn session(&self) -> SessionInfo {
        self.session
    }

    /// The address frames are received on (the bound data port, e.g. when it was 0).
    pub fn local_data_addr(&self) -> Result<SocketAddr, MocapError> {
        match &self.data {
            Some(d) => d.local_addr(),
            None => self.command.local_addr(),
        }
        .map_err(io_err("reading the NatNet data socket address".to_string()))
    }

    /// The sockets frames arrive on (for readiness polling; reading stays [`MocapSource::poll`]'s).
    pub fn sockets(&self) -> impl Iterator<Item = &UdpSocket> {
        self.data.iter().chain(std::iter::once(&self.command))
    }

    /// The configuration.
    pub fn config(&self) -> &NatNetConfig {
        &self.config
    }

    /// Handles one datagram in `self.buf[..n]`.
    fn handle(
        &mut self,
        n: usize,
        from: SocketAddr,
        now_mono_ns: u64,
        on_body: &mut dyn FnMut(&BodySample),
    ) {
        self.stats.datagrams += 1;
        if from.ip() != IpAddr::V4(self.config.server_addr) {
            self.stats.foreign += 1;
            return;
        }
        let (id, payload) =
            match wire::split_header(&self.buf[..n], self.config.check_declared_size) {
                Ok(x) => x,
                Err(_) => {
                    self.stats.malformed += 1;
                    return;
                }
            };
        match id {
            wire::NAT_FRAMEOFDATA => {
                if wire::decode_frame(payload, self.session.version, &mut self.frame).is_err() {
                    self.stats.malformed += 1;
                    return;
                }
                self.stats.frames += 1;
                self.apply_frame(now_mono_ns, on_body);
            }
            wire::NAT_SERVERINFO => match wire::decode_server_info(payload) {
                Ok(info) => self.apply_server_info(info),
                Err(_) => self.stats.malformed += 1,
            },
            wire::NAT_RESPONSE | wire::NAT_UNRECOGNIZED_REQUEST => {
                let value = four_bytes(id, payload);
                self.apply_response(value);
            }
            wire::NAT_MESSAGESTRING | wire::NAT_MODELDEF | wire::NAT_KEEPALIVE => {}
            _ => self.stats.malformed += 1,
        }
    }

    fn apply_frame(&mut self, now_mono_ns: u64, on_body: &mut dyn FnMut(&BodySample)) {
        let f = &self.frame;
        let clock_hz = self
            .session
            .server
            .map(|s| s.clock_frequency_hz)
            .unwrap_or(0);
        let latency_s = if clock_hz > 0 && f.transmit >= f.camera_mid_exposure {
            (f.transmit - f.camera_mid_exposure) as f64 / clock_hz as f64
        } else {
            f64::NAN
        };
        let up = self.config.up_axis;
        let off = self.config.origin_offset_m;
        for b in f.bodies() {
            let Some(drone) = drone_of(&self.body_map, b.id) else {
                self.stats.unmapped += 1;
                continue;
            };
            let p = up.position_to_enu(b.position.map(f64::from));
            let position_m = [p[0] + off[0], p[1] + off[1], p[2] + off[2]];
            let [qx, qy, qz, qw] = b.orientation_xyzw.map(f64::from);
            let q = up.quaternion_to_enu([qw, qx, qy, qz]);
            let tracking_valid = b.tracking_valid();
            let orientation_wxyz = if tracking_valid {
                match normalize_quaternion(q) {
                    Some(q) if position_m.iter().all(|v| v.is_finite()) => q,
                    _ => {
                        self.stats.invalid += 1;
                        continue;
                    }
                }
            } else {
                self.stats.untracked += 1;
                q
            };
            on_body(&BodySample {
                drone,
                body_id: b.id,
                position_m,
                orientation_wxyz,
                tracking_valid,
                frame_number: u64::from(f.frame_number),
                latency_s,
                received_mono_ns: now_mono_ns,
            });
        }
    }

    fn keepalive(&mut self, now_mono_ns: u64) -> Result<(), MocapError> {
        let (Connection::Unicast, Some(interval_s)) =
            (self.config.connection, self.config.keepalive_interval_s)
        else {
            return Ok(());
        };
        let due = match self.last_keepalive_ns {
            None => true,
            Some(t) => now_mono_ns.saturating_sub(t) as f64 * 1e-9 >= interval_s,
        };
        if !due {
            return Ok(());
        }
        self.last_keepalive_ns = Some(now_mono_ns);
        if self.session.server.is_none() {
            self.send_connect()
        } else {
            self.send_command(&wire::encode_keepalive(), "NAT_KEEPALIVE")
        }
    }
}

/// The 4-byte payload of a NAT_RESPONSE, if it is one.
fn four_bytes(id: u16, payload: &[u8]) -> Option<[u8; 4]> {
    if id != wire::NAT_RESPONSE {
        return None;
    }
    payload.try_into().ok()
}

fn open_multicast(group: Ipv4Addr, local: Ipv4Addr, port: u16) -> Result<UdpSocket, MocapError> {
    use socket2::{Domain, Protocol, Socket, Type};
    let place = format!("joining {group} on {local} (NatNet data port {port})");
    let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
        .map_err(io_err(place.clone()))?;
    // Several clients on one machine share Motive's data port.
    s.set_reuse_address(true).map_err(io_err(place.clone()))?;
    // Bound to the group itself (Linux), so unicast datagrams to the port are not received.
    let bind = if cfg!(target_os = "linux") {
        group
    } else {
        Ipv4Addr::UNSPECIFIED
    };
    s.bind(&SocketAddrV4::new(bind, port).into())
        .map_err(io_err(place.clone()))?;
    s.join_multicast_v4(&group, &local).map_err(io_err(place))?;
    Ok(s.into())
}

impl MocapSource for NatNetSource {
    fn describe(&self) -> &str {
        &self.describe
    }

    fn poll(
        &mut self,
        now_mono_ns: u64,
        on_body: &mut dyn FnMut(&BodySample),
    ) -> Result<(), MocapError> {
        self.keepalive(now_mono_ns)?;
        for which in 0..2 {
            for _ in 0..MAX_DATAGRAMS_PER_POLL {
                let socket = match (which, &self.data) {
                    (0, Some(d)) => d,
                    (0, None) => break,
                    _ => &self.command,
                };
                match socket.recv_from(&mut self.buf) {
                    Ok((n, from)) => self.handle(n, from, now_mono_ns, on_body),
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                    // ICMP port unreachable from an earlier send surfaces here on Linux.
                    Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                    Err(e) => {
                        return Err(MocapError::Io {
                            place: "receiving NatNet datagrams".to_string(),
                            source: e,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    fn stats(&self) -> MocapStats {
        self.stats
    }
}

impl NatNetSource {
    /// The drone a rigid-body id maps to, if any.
    pub fn drone_for_body(&self, body_id: i32) -> Option<u32> {
        drone_of(&self.body_map, body_id)
    }
}

/// Looks `body_id` up in the sorted map.
fn drone_of(map: &[(i32, u32)], body_id: i32) -> Option<u32> {
    map.binary_search_by_key(&body_id, |&(b, _)| b)
        .ok()
        .map(|i| map[i].1)
}
