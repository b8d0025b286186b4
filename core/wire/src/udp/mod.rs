//! Our authenticated framing ([`crate::frame`]) over UDP (mio, non-blocking): one socket per
//! fleet, bound to an explicit local address, talking to one allow-listed peer address.
//!
//! * Datagrams from any other address are counted `foreign` and not even opened.
//! * Each end has a sender id whose top bit tells its role (set: bridge, clear: commander); a
//!   frame from a sender of the receiver's own role (a reflected frame) is counted `foreign`,
//!   as is a frame of the wrong kind for the direction.
//! * States or commands for drones the end does not serve are counted `foreign`, non-finite
//!   ones (or unknown command kinds) `invalid`; the rest are handed over oldest first.
//! * `send` splits a batch into frames of at most [`STATES_PER_DATAGRAM`] states or
//!   [`COMMANDS_PER_DATAGRAM`] commands, so that no datagram exceeds [`MAX_DATAGRAM_BYTES`] and
//!   none is IP-fragmented on an Ethernet or WiFi path (a lost fragment loses the datagram).
//!   Batches of any length are accepted (in order), never `TooMany`.
//! * `poll` drains the socket until it would block. Nothing allocates after construction.

use std::net::SocketAddr;

use mio::net::UdpSocket;

use crate::frame::{
    Body, FrameBuf, FrameError, HEADER_LEN, Key, Kind, MAC_LEN, MAX_COMMAND_BYTES, MAX_FRAME_LEN,
    MAX_STATE_BYTES, Opener, Sealer,
};
use crate::link::{BridgeLink, CommanderLink, LinkError, LinkStats, LinkTiming, PeerStatus};
use crate::message::{DroneCommand, DroneState, Heartbeat, MAX_FLEET_DRONES};
use crate::shm::{Record, hand_over};

/// Largest datagram the links send (fits a 1500-byte MTU with IPv6 and UDP headers).
pub const MAX_DATAGRAM_BYTES: usize = 1400;

/// States per datagram (worst-case encoding).
pub const STATES_PER_DATAGRAM: usize =
    (MAX_DATAGRAM_BYTES - HEADER_LEN - MAC_LEN - 1) / MAX_STATE_BYTES;

/// Commands per datagram (worst-case encoding).
pub const COMMANDS_PER_DATAGRAM: usize =
    (MAX_DATAGRAM_BYTES - HEADER_LEN - MAC_LEN - 1) / MAX_COMMAND_BYTES;

/// Top bit of a bridge end's sender id.
pub const BRIDGE_ROLE_BIT: u32 = 0x8000_0000;

/// The parts both ends share.
struct End {
    socket: UdpSocket,
    local: SocketAddr,
    peer: SocketAddr,
    describe: String,
    drones: heapless::Vec<u32, MAX_FLEET_DRONES>,
    sealer: Sealer,
    opener: Opener,
    timing: LinkTiming,
    bridge_role: bool,
    stats: LinkStats,
    last_heard_ns: Option<u64>,
    last_heartbeat_ns: Option<u64>,
    heartbeat_counter: u64,
    /// Outgoing frame buffer.
    out: Box<FrameBuf>,
    /// Incoming datagram buffer, one byte longer than any valid frame to detect oversize.
    inbuf: Box<[u8; MAX_FRAME_LEN + 1]>,
}

fn io_error(place: String) -> impl FnOnce(std::io::Error) -> LinkError {
    move |source| LinkError::Io { place, source }
}

/// The error of a frame that could not be sealed on the link `describe`.
fn sealing(describe: &str) -> impl FnOnce(FrameError) -> LinkError + '_ {
    move |e| LinkError::Transport {
        place: describe.to_string(),
        message: e.to_string(),
    }
}

/// Seals one frame of records into the buffer given (a [`Sealer`] method).
type Seal<R> = for<'b> fn(&mut Sealer, &[R], u64, &'b mut [u8]) -> Result<&'b [u8], FrameError>;

/// A record the framed links send: how many fit one datagram and how a frame of them is sealed.
trait Framed: Record {
    /// Most records per datagram (worst-case encoding).
    const PER_DATAGRAM: usize;
    /// Seals one frame of them.
    const SEAL: Seal<Self>;
}

impl Framed for DroneState {
    const PER_DATAGRAM: usize = STATES_PER_DATAGRAM;
    const SEAL: Seal<Self> = Sealer::seal_states;
}

impl Framed for DroneCommand {
    const PER_DATAGRAM: usize = COMMANDS_PER_DATAGRAM;
    const SEAL: Seal<Self> = Sealer::seal_commands;
}

fn secs_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9) as u64
    } else {
        0
    }
}

impl End {
    fn new(
        socket: std::net::UdpSocket,
        peer: SocketAddr,
        key: Key,
        drones: &[u32],
        timing: LinkTiming,
        bridge_role: bool,
    ) -> Result<Self, LinkError> {
        let local = socket
            .local_addr()
            .map_err(io_error("reading the UDP socket's local address".into()))?;
        let role = if bridge_role { "bridge" } else { "commander" };
        // The fleet file's `link = "udp"`: our authenticated framing (not the original,
        // unauthenticated `coflyers-udp` package).
        let describe = format!("udp (authenticated) {role} {local} <-> {peer}");
        let mut set = heapless::Vec::new();
        for &d in drones {
            if !set.contains(&d) && set.push(d).is_err() {
                return Err(LinkError::TooMany {
                    count: drones.len(),
                    capacity: MAX_FLEET_DRONES,
                });
            }
        }
        socket
            .set_nonblocking(true)
            .map_err(io_error(format!("{describe}: setting non-blocking")))?;
        let id = (std::process::id() << 16) ^ u32::from(local.port());
        let id = if bridge_role {
            id | BRIDGE_ROLE_BIT
        } else {
            id & !BRIDGE_ROLE_BIT
        };
        Ok(Self {
            socket: UdpSocket::from_std(socket),
            local,
            peer,
            describe,
            drones: set,
            sealer: Sealer::new(key.clone(), id),
            opener: Opener::new(key, &timing),
            timing,
            bridge_role,
            stats: LinkStats::default(),
            last_heard_ns: None,
            last_heartbeat_ns: None,
            heartbeat_counter: 0,
            out: Box::new([0; MAX_FRAME_LEN]),
            inbuf: Box::new([0; MAX_FRAME_LEN + 1]),
        })
    }

    fn bind(
        local: SocketAddr,
        peer: SocketAddr,
        key: Key,
        drones: &[u32],
        timing: LinkTiming,
        bridge_role: bool,
    ) -> Result<Self, LinkError> {
        let socket = std::net::UdpSocket::bind(local)
            .map_err(io_error(format!("binding UDP {local} (peer {peer})")))?;
        Self::new(socket, peer, key, drones, timing, bridge_role)
    }

    fn serves(&self, drone: u32) -> bool {
        self.drones.contains(&drone)
    }

    fn transmit(&mut self, len: usize) -> Result<(), LinkError> {
        match self.socket.send_to(&self.out[..len], self.peer) {
            Ok(_) => Ok(()),
            Err(source) => Err(LinkError::Io {
                place: format!("{}: sending {len} bytes", self.describe),
                source,
            }),
        }
    }

    fn check_drones(&self, drones: impl Iterator<Item = u32>) -> Result<(), LinkError> {
        for d in drones {
            if !self.serves(d) {
                return Err(LinkError::UnknownDrone {
                    drone: d,
                    link: self.describe.clone(),
                });
            }
        }
        Ok(())
    }

    /// Sends `records` in frames of at most `R::PER_DATAGRAM`, after checking every drone is
    /// served.
    fn send<R: Framed>(&mut self, records: &[R], now_ns: u64) -> Result<(), LinkError> {
        self.check_drones(records.iter().map(|r| r.drone()))?;
        for chunk in records.chunks(R::PER_DATAGRAM) {
            let len = (R::SEAL)(&mut self.sealer, chunk, now_ns, &mut self.out[..])
                .map_err(sealing(&self.describe))?
                .len();
            self.transmit(len)?;
            self.stats.sent += chunk.len() as u64;
        }
        Ok(())
    }

    fn heartbeat(&mut self, now_ns: u64) -> Result<(), LinkError> {
        let interval = secs_to_ns(self.timing.heartbeat_interval_s);
        if let Some(last) = self.last_heartbeat_ns
            && now_ns.saturating_sub(last) < interval
        {
            return Ok(());
        }
        self.last_heartbeat_ns = Some(now_ns);
        self.heartbeat_counter += 1;
        let hb = Heartbeat {
            pid: std::process::id(),
            n_drones: self.drones.len() as u32,
            counter: self.heartbeat_counter,
            stamp_ns: now_ns,
        };
        let len = self
            .sealer
            .seal_heartbeat(&hb, now_ns, &mut self.out[..])
            .map_err(sealing(&self.describe))?
            .len();
        self.transmit(len)
    }

    /// Drains the socket; hands accepted states (commander end) or commands (bridge end).
    fn poll(
        &mut self,
        now_ns: u64,
        on_state: &mut dyn FnMut(&DroneState),
        on_command: &mut dyn FnMut(&DroneCommand),
    ) -> Result<(), LinkError> {
        loop {
            let (n, from) = match self.socket.recv_from(&mut self.inbuf[..]) {
                Ok(r) => r,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                // An ICMP error for an earlier send: the peer is not there (yet). Not input.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                Err(source) => {
                    return Err(LinkError::Io {
                        place: format!("{}: receiving", self.describe),
                        source,
                    });
                }
            };
            self.stats.received += 1;
            if from != self.peer {
                self.stats.foreign += 1;
                continue;
            }
            let opened = match self.opener.open(&self.inbuf[..n], now_ns) {
                Ok(o) => o,
                Err(r) => {
                    r.count(&mut self.stats);
                    continue;
                }
            };
            let from_bridge = opened.header.sender & BRIDGE_ROLE_BIT != 0;
            if from_bridge == self.bridge_role {
                // A reflection of a frame of our own role.
                self.stats.foreign += 1;
                continue;
            }
            let drones = &self.drones;
            let stats = &mut self.stats;
            match (opened.header.kind, opened.body, self.bridge_role) {
                (Kind::Heartbeat, Body::Heartbeat(_), _) => stats.heartbeats += 1,
                (Kind::States, Body::States(states), false) => {
                    hand_over(states, drones, stats, on_state)
                }
                (Kind::Commands, Body::Commands(commands), true) => {
                    hand_over(commands, drones, stats, on_command)
                }
                _ => {
                    // Authentic but the wrong direction (states sent to a bridge, ...).
                    stats.foreign += 1;
                    continue;
                }
            }
            self.last_heard_ns = Some(now_ns);
        }
    }

    fn peer_status(&self, now_ns: u64) -> PeerStatus {
        match self.last_heard_ns {
            None => PeerStatus::Waiting,
            Some(t) if now_ns.saturating_sub(t) > secs_to_ns(self.timing.peer_timeout_s) => {
                PeerStatus::Lost
            }
            Some(_) => PeerStatus::Alive,
        }
    }
}

/// The commander's end of an authenticated UDP link to one fleet's bridge.
pub struct FramedCommanderLink {
    end: End,
}

impl FramedCommanderLink {
    /// Binds `local` (use an explicit interface address, not 0.0.0.0, off loopback) and talks to
    /// the bridge at `peer`, serving `drones` (at most [`MAX_FLEET_DRONES`]).
    pub fn bind(
        local: SocketAddr,
        peer: SocketAddr,
        key: Key,
        drones: &[u32],
        timing: LinkTiming,
    ) -> Result<Self, LinkError> {
        End::bind(local, peer, key, drones, timing, false).map(|end| Self { end })
    }

    /// As [`Self::bind`] over an already bound socket (tests keep a clone of it).
    pub fn from_std(
        socket: std::net::UdpSocket,
        peer: SocketAddr,
        key: Key,
        drones: &[u32],
        timing: LinkTiming,
    ) -> Result<Self, LinkError> {
        End::new(socket, peer, key, drones, timing, false).map(|end| Self { end })
    }

    /// The bound local address.
    pub fn local_addr(&self) -> SocketAddr {
        self.end.local
    }

    /// This end's sender id (top bit clear).
    pub fn sender_id(&self) -> u32 {
        self.end.sealer.sender()
    }
}

impl CommanderLink for FramedCommanderLink {
    fn describe(&self) -> &str {
        &self.end.describe
    }

    fn send(&mut self, commands: &[DroneCommand], now_ns: u64) -> Result<(), LinkError> {
        self.end.send(commands, now_ns)
    }

    fn poll(
        &mut self,
        now_ns: u64,
        on_state: &mut dyn FnMut(&DroneState),
    ) -> Result<(), LinkError> {
        self.end.poll(now_ns, on_state, &mut |_| {})
    }

    fn heartbeat(&mut self, now_ns: u64) -> Result<(), LinkError> {
        self.end.heartbeat(now_ns)
    }

    fn stats(&self) -> LinkStats {
        self.end.stats
    }

    fn peer(&self, now_ns: u64) -> PeerStatus {
        self.end.peer_status(now_ns)
    }
}

/// A bridge's end of an authenticated UDP link to the commander.
pub struct FramedBridgeLink {
    end: End,
}

impl FramedBridgeLink {
    /// Binds `local` and talks to the commander at `peer`, serving `drones`.
    pub fn bind(
        local: SocketAddr,
        peer: SocketAddr,
        key: Key,
        drones: &[u32],
        timing: LinkTiming,
    ) -> Result<Self, LinkError> {
        End::bind(local, peer, key, drones, timing, true).map(|end| Self { end })
    }

    /// As [`Self::bind`] over an already bound socket.
    pub fn from_std(
        socket: std::net::UdpSocket,
        peer: SocketAddr,
        key: Key,
        drones: &[u32],
        timing: LinkTiming,
    ) -> Result<Self, LinkError> {
        End::new(socket, peer, key, drones, timing, true).map(|end| Self { end })
    }

    /// The bound local address.
    pub fn local_addr(&self) -> SocketAddr {
        self.end.local
    }

    /// This end's sender id (top bit set).
    pub fn sender_id(&self) -> u32 {
        self.end.sealer.sender()
    }
}

impl BridgeLink for FramedBridgeLink {
    fn describe(&self) -> &str {
        &self.end.describe
    }

    fn send(&mut self, states: &[DroneState], now_ns: u64) -> Result<(), LinkError> {
        self.end.send(states, now_ns)
    }

    fn poll(
        &mut self,
        now_ns: u64,
        on_command: &mut dyn FnMut(&DroneCommand),
    ) -> Result<(), LinkError> {
        self.end.poll(now_ns, &mut |_| {}, on_command)
    }

    fn heartbeat(&mut self, now_ns: u64) -> Result<(), LinkError> {
        self.end.heartbeat(now_ns)
    }

    fn stats(&self) -> LinkStats {
        self.end.stats
    }

    fn peer(&self, now_ns: u64) -> PeerStatus {
        self.end.peer_status(now_ns)
    }
}
