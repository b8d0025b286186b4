//! The Tellos of one bridge behind one UDP socket.
//!
//! One socket bound at `local_ip:state_port` (8890) sends every request, so the Tellos' replies
//! come back to it, and receives every Tello's state string (all Tellos send to host port
//! 8890). Datagrams are demultiplexed by source IP; those from any other address are counted
//! `foreign`. A reply is accepted only from the Tello's command port (the SDK has no request
//! ids, so a stray `ok` from another port of that host must not complete a request). Non-blocking, no allocation after [`TelloFleet::open`].

use std::io;
use std::net::{IpAddr, SocketAddr, UdpSocket};

use coflyers_mocap::BodySample;
use coflyers_wire::message::{DroneCommand, DroneState};

use crate::drone::{Drone, DroneConfig};

/// Most datagrams read per [`TelloFleet::receive`] (bounded work under a flood).
const MAX_DATAGRAMS_PER_POLL: usize = 4096;

/// The socket could not be opened or read.
#[derive(Debug, thiserror::Error)]
pub enum FleetIoError {
    #[error("{place}: {source}")]
    Io { place: String, source: io::Error },
    #[error("{0}")]
    Config(String),
}

/// Counters of the shared socket.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SocketStats {
    /// Datagrams received.
    pub datagrams: u64,
    /// From an address that is no configured Tello.
    pub foreign: u64,
    /// Mocap samples for a drone this bridge does not fly.
    pub foreign_mocap: u64,
}

/// N Tellos sharing the state-port socket.
pub struct TelloFleet {
    socket: UdpSocket,
    drones: Vec<Drone>,
    buf: Box<[u8; 2048]>,
    stats: SocketStats,
}

impl TelloFleet {
    /// Binds `local` (e.g. `0.0.0.0:8890`, or `127.0.0.1:0` in tests) and creates one session
    /// per config. Two drones may not share a Tello IP.
    pub fn open(local: SocketAddr, configs: Vec<DroneConfig>) -> Result<Self, FleetIoError> {
        for (i, a) in configs.iter().enumerate() {
            if let Some(b) = configs[..i]
                .iter()
                .find(|b| b.tello_addr.ip() == a.tello_addr.ip())
            {
                return Err(FleetIoError::Config(format!(
                    "drones {} and {} have the same Tello IP {}",
                    b.drone,
                    a.drone,
                    a.tello_addr.ip()
                )));
            }
        }
        let place = || format!("binding the Tello state/command socket {local}");
        let socket = UdpSocket::bind(local).map_err(|source| FleetIoError::Io {
            place: place(),
            source,
        })?;
        socket
            .set_nonblocking(true)
            .map_err(|source| FleetIoError::Io {
                place: place(),
                source,
            })?;
        Ok(Self {
            socket,
            drones: configs.into_iter().map(Drone::new).collect(),
            buf: Box::new([0; 2048]),
            stats: SocketStats::default(),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The sessions, in config order.
    pub fn drones(&self) -> &[Drone] {
        &self.drones
    }

    /// The sessions, mutable.
    pub fn drones_mut(&mut self) -> &mut [Drone] {
        &mut self.drones
    }

    /// The session of `drone`.
    pub fn drone_mut(&mut self, drone: u32) -> Option<&mut Drone> {
        self.drones.iter_mut().find(|d| d.config().drone == drone)
    }

    /// The shared socket (for readiness polling).
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// Socket counters.
    pub fn stats(&self) -> SocketStats {
        self.stats
    }

    fn index_of_ip(&self, ip: IpAddr) -> Option<usize> {
        self.drones
            .iter()
            .position(|d| d.config().tello_addr.ip() == ip)
    }

    /// Applies a command to the drone it names (others are ignored: the link filters them).
    pub fn apply(&mut self, c: &DroneCommand, now_ns: u64) {
        if let Some(d) = self.drones.iter_mut().find(|d| d.config().drone == c.drone) {
            d.apply(c, now_ns, &self.socket);
        }
    }

    /// Feeds a mocap sample to the drone it names.
    pub fn on_mocap(&mut self, s: &BodySample) {
        match self.drones.iter_mut().find(|d| d.config().drone == s.drone) {
            Some(d) => d.on_mocap(s),
            None => self.stats.foreign_mocap += 1,
        }
    }

    /// Drains the socket, demultiplexing by source IP.
    pub fn receive(&mut self, now_ns: u64) -> Result<(), FleetIoError> {
        for _ in 0..MAX_DATAGRAMS_PER_POLL {
            match self.socket.recv_from(&mut self.buf[..]) {
                Ok((n, from)) => {
                    self.stats.datagrams += 1;
                    match self.index_of_ip(from.ip()) {
                        Some(k) => self.drones[k].on_datagram(&self.buf[..n], from, now_ns),
                        None => self.stats.foreign += 1,
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                // ICMP port unreachable from a Tello that is off surfaces here on Linux.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => continue,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(source) => {
                    return Err(FleetIoError::Io {
                        place: "receiving on the Tello state/command socket".into(),
                        source,
                    });
                }
            }
        }
        Ok(())
    }

    /// Failsafes, control and SDK traffic of every drone.
    pub fn poll(&mut self, now_ns: u64) {
        for d in &mut self.drones {
            d.poll(now_ns, &self.socket);
        }
    }

    /// Writes every drone's state into `out` (which must hold `drones().len()` entries).
    pub fn states(&self, now_ns: u64, stamp_ns: u64, out: &mut [DroneState]) {
        for (d, o) in self.drones.iter().zip(out.iter_mut()) {
            *o = d.state(now_ns, stamp_ns);
        }
    }
}
