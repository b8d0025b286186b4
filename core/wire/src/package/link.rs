//! [`CommanderLink`] and [`BridgeLink`] over the original CoFlyers UDP package, so unmodified
//! CoFlyers bridges (PX4, Crazyswarm, Tello) can fly under our commander, and our bridges can
//! speak the original protocol.
//!
//! Stricter than the original (spec §7): one non-blocking mio socket per drone and port, drained
//! to empty every poll; a datagram is accepted only from the drone's configured peer IP, only
//! with the right type for its port and the drone's system id, and only once (the replay rule
//! of [`super::window`], per drone and port: a sequence window anchored on the newest accepted
//! package and its timestamp, resynchronised only on consistent evidence, reset after
//! `peer_timeout_s` of silence so a restarted peer is accepted). Sockets are bound without `SO_REUSEADDR`, so a busy port is an error, not the
//! original's silent collision (§7.10). The original has no timestamp unit, so staleness cannot
//! be judged: `stale` stays 0 and records are stamped with the receive time.

use std::io::ErrorKind;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use mio::net::UdpSocket;

use super::codec::{self, Component, MAX_DATAGRAM_LEN, MessageType, Package};
use super::convert::{self, AngleUnit, BatteryUnit, Units};
use super::ports::PortPlan;
use super::window::{SeqWindow, Verdict};
use crate::link::{BridgeLink, CommanderLink, LinkError, LinkStats, LinkTiming, PeerStatus};
use crate::message::{DroneCommand, DroneState, MAX_DRONE_ID, MAX_FLEET_DRONES};

/// Receive buffer: larger than any valid package so oversized datagrams are seen as such.
const RECV_BUF: usize = 512;
/// Slot marker for "drone not served".
const NO_SLOT: u8 = u8::MAX;

/// Addresses, ports and units of one CoFlyers UDP link, as a fleet file gives them.
///
/// On the commander side `local_ip` is the commander's address and the peers are the bridges;
/// on the bridge side `local_ip` is the bridge's address and the peer is the commander.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoflyersUdpConfig {
    /// Address the sockets bind to (loopback or one explicit interface, never a wildcard by
    /// default).
    pub local_ip: IpAddr,
    /// The peer's address for every drone not listed in `peer_ips`.
    pub peer_ip: IpAddr,
    /// Per-drone peer addresses `(drone id, ip)` overriding `peer_ip` (the original's
    /// `target_ip` host numbers, spelled out).
    #[serde(default)]
    pub peer_ips: Vec<(u32, IpAddr)>,
    /// Base ports.
    #[serde(default)]
    pub ports: PortPlan,
    /// Unit of absolute angles on the wire (Tello: degrees).
    #[serde(default)]
    pub angles: AngleUnit,
    /// Unit of the battery value on the wire (PX4: volts, Tello: percent).
    #[serde(default)]
    pub battery: BatteryUnit,
}

impl CoflyersUdpConfig {
    /// Everything on 127.0.0.1 with the original ports, radians and percent.
    pub fn loopback() -> Self {
        Self {
            local_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            peer_ip: IpAddr::V4(Ipv4Addr::LOCALHOST),
            peer_ips: Vec::new(),
            ports: PortPlan::default(),
            angles: AngleUnit::Radians,
            battery: BatteryUnit::Percent,
        }
    }

    /// The peer address of `drone`.
    pub fn peer_for(&self, drone: u32) -> IpAddr {
        self.peer_ips
            .iter()
            .find(|(d, _)| *d == drone)
            .map_or(self.peer_ip, |(_, ip)| *ip)
    }

    /// The unit options.
    pub fn units(&self) -> Units {
        Units {
            angles: self.angles,
            battery: self.battery,
        }
    }
}

/// Why a received datagram was dropped, i.e. which counter it goes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reject {
    Malformed,
    Invalid,
    Foreign,
    Replayed,
}

fn count(stats: &mut LinkStats, reject: Reject) {
    match reject {
        Reject::Malformed => stats.malformed += 1,
        Reject::Invalid => stats.invalid += 1,
        Reject::Foreign => stats.foreign += 1,
        Reject::Replayed => stats.replayed += 1,
    }
}

/// Who may send on a port: the peer's IP and the drone's system id.
#[derive(Clone, Copy, Debug)]
struct Expect {
    peer_ip: IpAddr,
    sys: u8,
}

/// Checks one datagram against what its port expects (`wanted` types only); on success the
/// caller must [`SeqWindow::accept`] it. `clock` is `(now_ns, timeout_ns)`.
fn screen(
    bytes: &[u8],
    from: SocketAddr,
    expect: Expect,
    wanted: fn(MessageType) -> bool,
    window: &mut SeqWindow,
    clock: (u64, u64),
) -> Result<Package, Reject> {
    if from.ip() != expect.peer_ip {
        return Err(Reject::Foreign);
    }
    let package = codec::decode(bytes).map_err(|e| {
        if e.is_value_error() {
            Reject::Invalid
        } else {
            Reject::Malformed
        }
    })?;
    if !package.message_type().is_some_and(wanted) {
        return Err(Reject::Invalid);
    }
    if package.system_id != expect.sys {
        return Err(Reject::Foreign);
    }
    if window.check(package.seq, package.timestamp, clock.0, clock.1) == Verdict::Refused {
        return Err(Reject::Replayed);
    }
    Ok(package)
}

fn is_battery(t: MessageType) -> bool {
    t == MessageType::BATTERY
}

fn is_state12(t: MessageType) -> bool {
    t == MessageType::STATE_12
}

fn is_command(t: MessageType) -> bool {
    t.component() == Component::Command
}

/// Receives one datagram; `Ok(None)` when the socket is drained.
fn recv(
    socket: &UdpSocket,
    buf: &mut [u8; RECV_BUF],
    drone: u32,
    what: &str,
) -> Result<Option<(usize, SocketAddr)>, LinkError> {
    loop {
        match socket.recv_from(buf) {
            Ok(got) => return Ok(Some(got)),
            Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(None),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            // An ICMP error from an earlier send: not about this datagram.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset
                ) =>
            {
                continue;
            }
            Err(source) => {
                return Err(LinkError::Io {
                    place: format!(
                        "receiving {what} on {} (drone {drone})",
                        socket
                            .local_addr()
                            .map_or_else(|_| "?".to_string(), |a| a.to_string())
                    ),
                    source,
                });
            }
        }
    }
}

/// Sends one datagram; a full send buffer drops it (returns false), like any UDP loss.
fn send_datagram(
    socket: &UdpSocket,
    bytes: &[u8],
    to: SocketAddr,
    drone: u32,
    what: &str,
) -> Result<bool, LinkError> {
    loop {
        match socket.send_to(bytes, to) {
            Ok(_) => return Ok(true),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(false),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset
                ) =>
            {
                return Ok(false);
            }
            Err(source) => {
                return Err(LinkError::Io {
                    place: format!("sending {what} to {to} (drone {drone})"),
                    source,
                });
            }
        }
    }
}

fn bind(ip: IpAddr, port: u16, drone: u32, what: &str) -> Result<UdpSocket, LinkError> {
    let addr = SocketAddr::new(ip, port);
    UdpSocket::bind(addr).map_err(|source| LinkError::Io {
        place: format!("binding the {what} port {addr} (drone {drone})"),
        source,
    })
}

fn port_error(e: super::ports::PortError) -> LinkError {
    LinkError::Transport {
        place: "coflyers-udp port plan".to_string(),
        message: e.to_string(),
    }
}

/// Checks the drone list and builds the id → slot table.
fn slot_table(drones: &[u32], side: &str) -> Result<Box<[u8; MAX_DRONE_ID as usize]>, LinkError> {
    if drones.len() > MAX_FLEET_DRONES {
        return Err(LinkError::TooMany {
            count: drones.len(),
            capacity: MAX_FLEET_DRONES,
        });
    }
    let mut table = Box::new([NO_SLOT; MAX_DRONE_ID as usize]);
    for (slot, &drone) in drones.iter().enumerate() {
        let place = || format!("coflyers-udp {side}, drone list entry {slot}");
        let Some(entry) = table.get_mut(drone as usize) else {
            return Err(LinkError::Transport {
                place: place(),
                message: format!(
                    "drone id {drone} does not fit the package's u8 system id (ids 0..{})",
                    MAX_DRONE_ID - 1
                ),
            });
        };
        if *entry != NO_SLOT {
            return Err(LinkError::Transport {
                place: place(),
                message: format!("drone {drone} is listed twice"),
            });
        }
        *entry = slot as u8;
    }
    Ok(table)
}

fn timeout_ns(timing: &LinkTiming) -> u64 {
    (timing.peer_timeout_s.max(0.0) * 1e9) as u64
}

fn peer_status(last_ns: Option<u64>, now_ns: u64, timeout_ns: u64) -> PeerStatus {
    match last_ns {
        None => PeerStatus::Waiting,
        Some(at) if now_ns.saturating_sub(at) > timeout_ns => PeerStatus::Lost,
        Some(_) => PeerStatus::Alive,
    }
}

/// What both ends keep besides their per-drone sockets.
struct Common {
    describe: String,
    units: Units,
    timeout_ns: u64,
    /// Drone id → index into the end's drone list ([`NO_SLOT`]: not served).
    slots: Box<[u8; MAX_DRONE_ID as usize]>,
    buf: Box<[u8; RECV_BUF]>,
    out: [u8; MAX_DATAGRAM_LEN],
    stats: LinkStats,
    last_accept_ns: Option<u64>,
}

/// One receiving socket of one drone and what it accepts.
struct Port<'a> {
    socket: &'a UdpSocket,
    drone: u32,
    /// For errors: "a state", "a battery", "a command".
    what: &'static str,
    expect: Expect,
    wanted: fn(MessageType) -> bool,
    window: &'a mut SeqWindow,
}

impl Common {
    fn new(
        describe: String,
        config: &CoflyersUdpConfig,
        timing: &LinkTiming,
        slots: Box<[u8; MAX_DRONE_ID as usize]>,
    ) -> Self {
        Self {
            describe,
            units: config.units(),
            timeout_ns: timeout_ns(timing),
            slots,
            buf: Box::new([0; RECV_BUF]),
            out: [0; MAX_DATAGRAM_LEN],
            stats: LinkStats::default(),
            last_accept_ns: None,
        }
    }

    /// The entry of `drone` in the end's drone list `drones`, if served.
    fn served<'a, D>(&self, drones: &'a mut [D], drone: u32) -> Option<&'a mut D> {
        match self.slots.get(drone as usize) {
            Some(&slot) if slot != NO_SLOT => drones.get_mut(slot as usize),
            _ => None,
        }
    }

    /// The result of a send that skipped the records with `fault` (the first one kept).
    fn finish(&self, fault: Option<convert::ConvertError>) -> Result<(), LinkError> {
        match fault {
            None => Ok(()),
            Some(e) => Err(LinkError::Transport {
                place: self.describe.clone(),
                message: e.to_string(),
            }),
        }
    }

    /// Drains `port`: each datagram is counted `received`, screened, then converted by
    /// `convert` (an error counts as its reject); what passes moves the port's window on,
    /// counts as hearing from the peer and goes to `on`, which returns whether it handed a
    /// record over (counted `accepted`).
    fn drain<R>(
        &mut self,
        port: Port<'_>,
        now_ns: u64,
        convert: impl Fn(&Package, &Units) -> Result<R, Reject>,
        mut on: impl FnMut(R) -> bool,
    ) -> Result<(), LinkError> {
        let buf = &mut *self.buf;
        while let Some((n, from)) = recv(port.socket, buf, port.drone, port.what)? {
            self.stats.received += 1;
            let screened = screen(
                &buf[..n],
                from,
                port.expect,
                port.wanted,
                port.window,
                (now_ns, self.timeout_ns),
            )
            .and_then(|p| convert(&p, &self.units).map(|r| (p.seq, p.timestamp, r)));
            match screened {
                Ok((seq, timestamp, record)) => {
                    port.window.accept(seq, timestamp, now_ns);
                    self.last_accept_ns = Some(now_ns);
                    if on(record) {
                        self.stats.accepted += 1;
                    }
                }
                Err(reject) => count(&mut self.stats, reject),
            }
        }
        Ok(())
    }

    fn peer(&self, now_ns: u64) -> PeerStatus {
        peer_status(self.last_accept_ns, now_ns, self.timeout_ns)
    }
}

struct CommanderDrone {
    drone: u32,
    expect: Expect,
    command_addr: SocketAddr,
    state_socket: UdpSocket,
    battery_socket: UdpSocket,
    state_window: SeqWindow,
    battery_window: SeqWindow,
    /// Newest battery fraction, merged into the next state (NaN until one arrives).
    battery_frac: f64,
    /// Last sequence number sent (the first command goes out with 1, as in the original).
    command_seq: u8,
}

/// The commander's end of a CoFlyers UDP link: per drone i a state socket on
/// `local_ip:state_base+2i` (also the source of its commands, sent to
/// `peer:state_base+2i+1`) and a battery socket on `local_ip:battery_base+2i`.
pub struct CoflyersCommanderLink {
    common: Common,
    drones: Vec<CommanderDrone>,
}

impl CoflyersCommanderLink {
    /// Binds the sockets of `drones` (global ids, at most [`MAX_FLEET_DRONES`], each < 256).
    /// A busy port is an error naming the drone and the port.
    pub fn bind(
        config: &CoflyersUdpConfig,
        drones: &[u32],
        timing: LinkTiming,
    ) -> Result<Self, LinkError> {
        let slots = slot_table(drones, "commander")?;
        let mut list = Vec::with_capacity(drones.len());
        for &drone in drones {
            let plan = config.ports;
            let state_port = plan.commander_state_port(drone).map_err(port_error)?;
            let battery_port = plan.commander_battery_port(drone).map_err(port_error)?;
            let command_port = plan.bridge_command_port(drone).map_err(port_error)?;
            let peer_ip = config.peer_for(drone);
            list.push(CommanderDrone {
                drone,
                expect: Expect {
                    peer_ip,
                    sys: drone as u8,
                },
                command_addr: SocketAddr::new(peer_ip, command_port),
                state_socket: bind(config.local_ip, state_port, drone, "state")?,
                battery_socket: bind(config.local_ip, battery_port, drone, "battery")?,
                state_window: SeqWindow::default(),
                battery_window: SeqWindow::default(),
                battery_frac: f64::NAN,
                command_seq: 0,
            });
        }
        let describe = format!(
            "coflyers-udp commander {}:{}+2i (battery {}+2i) -> {}:{}+2i, {} drones",
            config.local_ip,
            config.ports.state_base,
            config.ports.battery_base,
            config.peer_ip,
            config.ports.state_base as u32 + 1,
            drones.len()
        );
        Ok(Self {
            common: Common::new(describe, config, &timing, slots),
            drones: list,
        })
    }

    /// The local addresses `(state, battery)` of each served drone, in list order.
    pub fn local_addrs(&self) -> Vec<(u32, Option<SocketAddr>, Option<SocketAddr>)> {
        self.drones
            .iter()
            .map(|d| {
                (
                    d.drone,
                    d.state_socket.local_addr().ok(),
                    d.battery_socket.local_addr().ok(),
                )
            })
            .collect()
    }
}

impl CommanderLink for CoflyersCommanderLink {
    fn describe(&self) -> &str {
        &self.common.describe
    }

    /// Sends one package per command of a served drone (others are skipped: the batch may
    /// carry other fleets' drones). An unknown kind or non-finite payload is not sent; the
    /// rest of the batch still is, then the first such fault is returned.
    fn send(&mut self, commands: &[DroneCommand], now_ns: u64) -> Result<(), LinkError> {
        let timestamp = convert::epoch_seconds(now_ns);
        let mut fault = None;
        for command in commands {
            let Some(d) = self.common.served(&mut self.drones, command.drone) else {
                continue;
            };
            let seq = d.command_seq.wrapping_add(1);
            let package =
                match convert::command_to_package(command, &self.common.units, seq, timestamp) {
                    Ok(p) => p,
                    Err(e) => {
                        fault.get_or_insert(e);
                        continue;
                    }
                };
            let n = match codec::encode(&package, &mut self.common.out) {
                Ok(n) => n,
                Err(_) => {
                    fault.get_or_insert(convert::ConvertError::NonFiniteCommand {
                        drone: command.drone,
                        kind: command.kind.name(),
                        index: 0,
                    });
                    continue;
                }
            };
            d.command_seq = seq;
            if send_datagram(
                &d.state_socket,
                &self.common.out[..n],
                d.command_addr,
                d.drone,
                "a command",
            )? {
                self.common.stats.sent += 1;
            }
        }
        self.common.finish(fault)
    }

    fn poll(
        &mut self,
        now_ns: u64,
        on_state: &mut dyn FnMut(&DroneState),
    ) -> Result<(), LinkError> {
        for d in &mut self.drones {
            // Batteries first, so a state handed over carries the newest battery.
            let battery = Port {
                socket: &d.battery_socket,
                drone: d.drone,
                what: "a battery",
                expect: d.expect,
                wanted: is_battery,
                window: &mut d.battery_window,
            };
            let battery_frac = &mut d.battery_frac;
            self.common.drain(
                battery,
                now_ns,
                |p, units| {
                    convert::battery_to_frac(p, units)
                        .map(Some)
                        .map_err(|_| Reject::Invalid)
                },
                |frac| {
                    if let Some(frac) = frac {
                        *battery_frac = frac;
                    }
                    false
                },
            )?;
            let state = Port {
                socket: &d.state_socket,
                drone: d.drone,
                what: "a state",
                expect: d.expect,
                wanted: is_state12,
                window: &mut d.state_window,
            };
            let (drone, battery_frac) = (d.drone, d.battery_frac);
            self.common.drain(
                state,
                now_ns,
                |p, units| {
                    convert::state12_to_state(p, drone, units, now_ns).map_err(|_| Reject::Invalid)
                },
                |mut state| {
                    state.battery_frac = battery_frac;
                    on_state(&state);
                    true
                },
            )?;
        }
        Ok(())
    }

    /// No-op: the original protocol has no heartbeat (commands stream every tick).
    fn heartbeat(&mut self, _now_ns: u64) -> Result<(), LinkError> {
        Ok(())
    }

    fn stats(&self) -> LinkStats {
        self.common.stats
    }

    fn peer(&self, now_ns: u64) -> PeerStatus {
        self.common.peer(now_ns)
    }
}

struct BridgeDrone {
    drone: u32,
    expect: Expect,
    state_addr: SocketAddr,
    battery_addr: SocketAddr,
    socket: UdpSocket,
    window: SeqWindow,
    state_seq: u8,
    battery_seq: u8,
}

/// A bridge's end of a CoFlyers UDP link: per drone i one socket on
/// `local_ip:state_base+2i+1` that receives commands and sends STATE_12 to
/// `commander:state_base+2i` and BATTERY to `commander:battery_base+2i`.
pub struct CoflyersBridgeLink {
    common: Common,
    drones: Vec<BridgeDrone>,
}

impl CoflyersBridgeLink {
    /// Binds the command sockets of `drones`; `config.peer_for(i)` is the commander's address.
    pub fn bind(
        config: &CoflyersUdpConfig,
        drones: &[u32],
        timing: LinkTiming,
    ) -> Result<Self, LinkError> {
        let slots = slot_table(drones, "bridge")?;
        let mut list = Vec::with_capacity(drones.len());
        for &drone in drones {
            let plan = config.ports;
            let command_port = plan.bridge_command_port(drone).map_err(port_error)?;
            let state_port = plan.commander_state_port(drone).map_err(port_error)?;
            let battery_port = plan.commander_battery_port(drone).map_err(port_error)?;
            let commander_ip = config.peer_for(drone);
            list.push(BridgeDrone {
                drone,
                expect: Expect {
                    peer_ip: commander_ip,
                    sys: drone as u8,
                },
                state_addr: SocketAddr::new(commander_ip, state_port),
                battery_addr: SocketAddr::new(commander_ip, battery_port),
                socket: bind(config.local_ip, command_port, drone, "command")?,
                window: SeqWindow::default(),
                state_seq: 0,
                battery_seq: 0,
            });
        }
        let describe = format!(
            "coflyers-udp bridge {}:{}+2i -> {}:{}+2i (battery {}+2i), {} drones",
            config.local_ip,
            config.ports.state_base as u32 + 1,
            config.peer_ip,
            config.ports.state_base,
            config.ports.battery_base,
            drones.len()
        );
        Ok(Self {
            common: Common::new(describe, config, &timing, slots),
            drones: list,
        })
    }
}

impl BridgeLink for CoflyersBridgeLink {
    fn describe(&self) -> &str {
        &self.common.describe
    }

    /// Sends STATE_12 (and BATTERY when the battery is known and not ignored) for each state
    /// of a served drone (others are skipped). A state flagged
    /// [`DroneState::FLAG_POSE_INVALID`] is not sent: the original protocol cannot say "no
    /// pose", so silence lets the commander see the drone go stale. A state with a field that
    /// is not finite as f32 is not sent either; the rest of the batch still is, then the first
    /// such fault is returned. Flags are not carried (the package has none).
    fn send(&mut self, states: &[DroneState], now_ns: u64) -> Result<(), LinkError> {
        let timestamp = convert::epoch_seconds(now_ns);
        let mut fault = None;
        for state in states {
            let Some(d) = self.common.served(&mut self.drones, state.drone) else {
                continue;
            };
            if state.flags & DroneState::FLAG_POSE_INVALID != 0 {
                continue;
            }
            let seq = d.state_seq.wrapping_add(1);
            let package = match convert::state_to_state12(state, &self.common.units, seq, timestamp)
            {
                Ok(p) => p,
                Err(e) => {
                    fault.get_or_insert(e);
                    continue;
                }
            };
            let Ok(n) = codec::encode(&package, &mut self.common.out) else {
                continue;
            };
            d.state_seq = seq;
            if send_datagram(
                &d.socket,
                &self.common.out[..n],
                d.state_addr,
                d.drone,
                "a state",
            )? {
                self.common.stats.sent += 1;
            }
            let seq = d.battery_seq.wrapping_add(1);
            if let Ok(Some(package)) =
                convert::state_to_battery(state, &self.common.units, seq, timestamp)
                && let Ok(n) = codec::encode(&package, &mut self.common.out)
            {
                d.battery_seq = seq;
                send_datagram(
                    &d.socket,
                    &self.common.out[..n],
                    d.battery_addr,
                    d.drone,
                    "a battery",
                )?;
            }
        }
        self.common.finish(fault)
    }

    fn poll(
        &mut self,
        now_ns: u64,
        on_command: &mut dyn FnMut(&DroneCommand),
    ) -> Result<(), LinkError> {
        for d in &mut self.drones {
            let port = Port {
                socket: &d.socket,
                drone: d.drone,
                what: "a command",
                expect: d.expect,
                wanted: is_command,
                window: &mut d.window,
            };
            let drone = d.drone;
            self.common.drain(
                port,
                now_ns,
                |p, units| {
                    convert::package_to_command(p, drone, units, now_ns)
                        .map_err(|_| Reject::Invalid)
                },
                |command| {
                    on_command(&command);
                    true
                },
            )?;
        }
        Ok(())
    }

    /// No-op: the original protocol has no heartbeat (states stream continuously).
    fn heartbeat(&mut self, _now_ns: u64) -> Result<(), LinkError> {
        Ok(())
    }

    fn stats(&self) -> LinkStats {
        self.common.stats
    }

    fn peer(&self, now_ns: u64) -> PeerStatus {
        self.common.peer(now_ns)
    }
}
