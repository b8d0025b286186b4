//! The CRTP packet: one header byte (port << 4 | link bits | channel) and 0..=30 payload bytes.
//! Over UDP (cflib's `udp://` driver, CrazySim) one datagram carries exactly one packet.

use thiserror::Error;

/// Largest CRTP payload (CRTP_MAX_DATA_SIZE in the firmware).
pub const MAX_PAYLOAD: usize = 30;

/// CRTP ports used by the bridge.
pub mod port {
    /// Text console.
    pub const CONSOLE: u8 = 0x0;
    /// Parameters.
    pub const PARAM: u8 = 0x2;
    /// Legacy roll/pitch/yaw-rate/thrust commander.
    pub const COMMANDER: u8 = 0x3;
    /// Memories.
    pub const MEM: u8 = 0x4;
    /// Logging.
    pub const LOG: u8 = 0x5;
    /// Localization (external position, emergency stop on old firmware).
    pub const LOCALIZATION: u8 = 0x6;
    /// Generic commander (setpoints).
    pub const GENERIC: u8 = 0x7;
    /// High-level commander.
    pub const HIGH_LEVEL: u8 = 0x8;
    /// Supervisor (protocol version 12 and later).
    pub const SUPERVISOR: u8 = 0x9;
    /// Platform / version.
    pub const PLATFORM: u8 = 0xD;
    /// Link control.
    pub const LINK: u8 = 0xF;
}

/// A CRTP packet, stored inline (no allocation).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// Port, 0..=15.
    pub port: u8,
    /// Channel, 0..=3.
    pub channel: u8,
    len: u8,
    data: [u8; MAX_PAYLOAD],
}

/// Why bytes are not a CRTP packet, or a payload is not the message its port says.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// An empty datagram (no header byte).
    #[error("empty datagram")]
    Empty,
    /// More than a header and 30 payload bytes.
    #[error("{0} bytes: longer than a CRTP packet (31)")]
    TooLong(usize),
    /// A payload too short or of the wrong length for its message.
    #[error("port {port} channel {channel}: {what}")]
    Payload {
        /// Port.
        port: u8,
        /// Channel.
        channel: u8,
        /// What is wrong.
        what: &'static str,
    },
}

impl Packet {
    /// A packet with the given payload; `None` if the payload is longer than 30 bytes.
    pub fn new(port: u8, channel: u8, payload: &[u8]) -> Option<Packet> {
        if payload.len() > MAX_PAYLOAD || port > 15 || channel > 3 {
            return None;
        }
        let mut data = [0u8; MAX_PAYLOAD];
        data[..payload.len()].copy_from_slice(payload);
        Some(Packet {
            port,
            channel,
            len: payload.len() as u8,
            data,
        })
    }

    /// The payload.
    pub fn payload(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The header byte as cflib writes it (the two link bits set).
    pub fn header(&self) -> u8 {
        (self.port << 4) | 0x0C | self.channel
    }

    /// Writes header and payload into `out`, returning the length (at most 31).
    pub fn encode(&self, out: &mut [u8; MAX_PAYLOAD + 1]) -> usize {
        out[0] = self.header();
        let n = self.len as usize;
        out[1..=n].copy_from_slice(self.payload());
        n + 1
    }

    /// Decodes one datagram; every length is checked.
    pub fn decode(bytes: &[u8]) -> Result<Packet, DecodeError> {
        let (&header, payload) = bytes.split_first().ok_or(DecodeError::Empty)?;
        if payload.len() > MAX_PAYLOAD {
            return Err(DecodeError::TooLong(bytes.len()));
        }
        Packet::new(header >> 4, header & 3, payload).ok_or(DecodeError::TooLong(bytes.len()))
    }

    /// A payload error for this packet.
    pub fn bad(&self, what: &'static str) -> DecodeError {
        DecodeError::Payload {
            port: self.port,
            channel: self.channel,
            what,
        }
    }
}

impl std::fmt::Debug for Packet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Packet({}:{} {:02x?})",
            self.port,
            self.channel,
            self.payload()
        )
    }
}

/// A little-endian payload builder over a packet (no allocation); writes past 30 bytes are
/// refused by [`Builder::finish`].
pub struct Builder {
    buf: [u8; MAX_PAYLOAD],
    len: usize,
    overflow: bool,
    port: u8,
    channel: u8,
}

impl Builder {
    /// Starts a packet for `port` / `channel`.
    pub fn new(port: u8, channel: u8) -> Builder {
        Builder {
            buf: [0; MAX_PAYLOAD],
            len: 0,
            overflow: false,
            port,
            channel,
        }
    }

    /// Appends bytes.
    pub fn bytes(mut self, b: &[u8]) -> Builder {
        if self.len + b.len() > MAX_PAYLOAD {
            self.overflow = true;
        } else {
            self.buf[self.len..self.len + b.len()].copy_from_slice(b);
            self.len += b.len();
        }
        self
    }

    /// Appends a byte.
    pub fn u8(self, v: u8) -> Builder {
        self.bytes(&[v])
    }

    /// Appends a u16.
    pub fn u16(self, v: u16) -> Builder {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends an i16.
    pub fn i16(self, v: i16) -> Builder {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends a u32.
    pub fn u32(self, v: u32) -> Builder {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends an f32.
    pub fn f32(self, v: f32) -> Builder {
        self.bytes(&v.to_le_bytes())
    }

    /// The packet, or `None` if the payload overflowed.
    pub fn finish(self) -> Option<Packet> {
        if self.overflow {
            return None;
        }
        Packet::new(self.port, self.channel, &self.buf[..self.len])
    }
}

/// A little-endian payload reader that reports truncation instead of panicking.
pub struct Reader<'a> {
    pk: &'a Packet,
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Reads `pk`'s payload from its start.
    pub fn new(pk: &'a Packet) -> Reader<'a> {
        Reader {
            pk,
            rest: pk.payload(),
        }
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        if self.rest.len() < n {
            return Err(self.pk.bad(what));
        }
        let (head, tail) = self.rest.split_at(n);
        self.rest = tail;
        Ok(head)
    }

    /// The next byte.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }

    /// The next u16.
    pub fn u16(&mut self, what: &'static str) -> Result<u16, DecodeError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    /// The next u32.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// What is left.
    pub fn rest(&self) -> &'a [u8] {
        self.rest
    }

    /// Fails unless everything was read.
    pub fn end(&self, what: &'static str) -> Result<(), DecodeError> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(self.pk.bad(what))
        }
    }
}
