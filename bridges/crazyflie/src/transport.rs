//! How packets reach one Crazyflie: the [`Transport`] trait, and its UDP implementation
//! (cflib's `udp://host:port` driver convention: one datagram = one CRTP packet). The
//! Crazyradio implementation is in [`crate::radio`] (feature `radio`).

use std::io;
use std::net::{SocketAddr, UdpSocket};

use thiserror::Error;

use crate::crtp::{DecodeError, MAX_PAYLOAD, Packet};

/// A transport failure (the link, not a packet).
#[derive(Debug, Error)]
pub enum TransportError {
    /// A socket call failed.
    #[error("{what} {addr}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The Crazyflie's address.
        addr: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The radio side thread is gone or reported an error.
    #[error("radio link {uri}: {reason}")]
    Radio {
        /// The Crazyflie's URI.
        uri: String,
        /// What happened.
        reason: String,
    },
}

/// What one receive produced.
#[derive(Debug)]
pub enum Received {
    /// A packet from the Crazyflie.
    Packet(Packet),
    /// Bytes from the Crazyflie that are not a CRTP packet.
    Garbage(DecodeError),
    /// A datagram from another address (dropped).
    Foreign,
}

/// The link to one Crazyflie. Non-blocking: `recv` returns `Ok(None)` when nothing waits.
pub trait Transport: Send {
    /// Sends one packet.
    fn send(&mut self, pk: &Packet) -> Result<(), TransportError>;
    /// The next received item, if any.
    fn recv(&mut self) -> Result<Option<Received>, TransportError>;
    /// The Crazyflie's address or URI, for messages.
    fn peer(&self) -> &str;
    /// A socket whose readability means packets wait (for an event loop), if there is one.
    fn raw_fd(&self) -> Option<std::os::fd::RawFd> {
        None
    }
}

/// CRTP over UDP to `host:port` (a CrazySim / emulator Crazyflie), from an unconnected socket
/// so datagrams from other sources are seen and counted.
pub struct UdpTransport {
    sock: UdpSocket,
    peer: SocketAddr,
    name: String,
}

impl UdpTransport {
    /// Binds an ephemeral port on the interface that reaches `peer`.
    pub fn open(peer: SocketAddr) -> Result<UdpTransport, TransportError> {
        let name = format!("udp://{peer}");
        let io = |what: &'static str| {
            let addr = name.clone();
            move |source| TransportError::Io { what, addr, source }
        };
        let bind: SocketAddr = if peer.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        }
        .parse()
        .expect("literal");
        let sock = UdpSocket::bind(bind).map_err(io("binding a socket for"))?;
        sock.set_nonblocking(true)
            .map_err(io("making the socket non-blocking for"))?;
        Ok(UdpTransport { sock, peer, name })
    }

    /// The local socket address (where the Crazyflie answers).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.sock.local_addr().ok()
    }

    fn err(&self, what: &'static str, source: io::Error) -> TransportError {
        TransportError::Io {
            what,
            addr: self.name.clone(),
            source,
        }
    }
}

impl Transport for UdpTransport {
    fn send(&mut self, pk: &Packet) -> Result<(), TransportError> {
        let mut buf = [0u8; MAX_PAYLOAD + 1];
        let n = pk.encode(&mut buf);
        match self.sock.send_to(&buf[..n], self.peer) {
            Ok(_) => Ok(()),
            // A full socket buffer drops the packet, as a radio would lose it.
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(()),
            Err(e) => Err(self.err("sending to", e)),
        }
    }

    fn recv(&mut self) -> Result<Option<Received>, TransportError> {
        let mut buf = [0u8; 64];
        loop {
            match self.sock.recv_from(&mut buf) {
                Ok((n, from)) if from != self.peer => {
                    let _ = n;
                    return Ok(Some(Received::Foreign));
                }
                Ok((n, _)) if n > MAX_PAYLOAD + 1 => {
                    return Ok(Some(Received::Garbage(DecodeError::TooLong(n))));
                }
                Ok((n, _)) => {
                    return Ok(Some(match Packet::decode(&buf[..n]) {
                        Ok(pk) => Received::Packet(pk),
                        Err(e) => Received::Garbage(e),
                    }));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                // An ICMP port-unreachable from an earlier send: the Crazyflie is not there.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => return Ok(None),
                Err(e) => return Err(self.err("receiving from", e)),
            }
        }
    }

    fn peer(&self) -> &str {
        &self.name
    }

    fn raw_fd(&self) -> Option<std::os::fd::RawFd> {
        use std::os::fd::AsRawFd;
        Some(self.sock.as_raw_fd())
    }
}

impl Transport for Box<dyn Transport> {
    fn send(&mut self, pk: &Packet) -> Result<(), TransportError> {
        (**self).send(pk)
    }

    fn recv(&mut self) -> Result<Option<Received>, TransportError> {
        (**self).recv()
    }

    fn peer(&self) -> &str {
        (**self).peer()
    }

    fn raw_fd(&self) -> Option<std::os::fd::RawFd> {
        (**self).raw_fd()
    }
}
