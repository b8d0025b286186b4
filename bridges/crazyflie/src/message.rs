//! Packets from a Crazyflie, decoded strictly: each answer the bridge waits for is checked for
//! its exact layout; anything else is [`Incoming::Other`] (counted, never acted on).

use crate::crtp::{DecodeError, Packet, Reader, port};

/// TOC commands (version 2: 16-bit ids).
pub const TOC_ITEM_V2: u8 = 2;
/// TOC info, version 2.
pub const TOC_INFO_V2: u8 = 3;

/// Log control commands.
pub mod log_cmd {
    /// Delete a block.
    pub const DELETE: u8 = 2;
    /// Start a block.
    pub const START: u8 = 3;
    /// Stop a block.
    pub const STOP: u8 = 4;
    /// Delete every block.
    pub const RESET: u8 = 5;
    /// Create a block (16-bit ids).
    pub const CREATE_V2: u8 = 6;
}

/// One decoded packet from a Crazyflie.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Incoming<'a> {
    /// Platform: the CRTP protocol version.
    ProtocolVersion(u8),
    /// Log or param TOC info: item count and CRC.
    TocInfo {
        /// `port::LOG` or `port::PARAM`.
        port: u8,
        /// Number of items.
        count: u16,
        /// The TOC's CRC (the cache key).
        crc: u32,
    },
    /// Log or param TOC item: id, type byte and `group\0name\0`.
    TocItem {
        /// `port::LOG` or `port::PARAM`.
        port: u8,
        /// Item id.
        id: u16,
        /// Type byte.
        ty: u8,
        /// Group name.
        group: &'a [u8],
        /// Variable name.
        name: &'a [u8],
    },
    /// Log control answer: command, block id, errno (0 = success).
    LogControl {
        /// The command answered.
        cmd: u8,
        /// Block id.
        block: u8,
        /// errno.
        errno: u8,
    },
    /// Log data: block id, the Crazyflie's milliseconds (24 bit) and the packed values.
    LogData {
        /// Block id.
        block: u8,
        /// Milliseconds since boot, modulo 2^24.
        ms: u32,
        /// The block's values.
        values: &'a [u8],
    },
    /// Param value (read answer: status 0 ok; write answer: the value set).
    ParamValue {
        /// Param id.
        id: u16,
        /// errno of a read (0 for a write answer).
        status: u8,
        /// The value bytes.
        value: &'a [u8],
        /// True for a write answer.
        write: bool,
    },
    /// Supervisor info bitfield.
    SupervisorInfo(u16),
    /// Supervisor arming answer.
    Arming {
        /// The request was accepted.
        ok: bool,
        /// The system is armed now.
        armed: bool,
    },
    /// Link-control echo (a latency ping answered).
    Echo,
    /// Console text.
    Console(&'a [u8]),
    /// Anything the bridge does not act on.
    Other,
}

/// Decodes `pk`.
pub fn decode(pk: &Packet) -> Result<Incoming<'_>, DecodeError> {
    let mut r = Reader::new(pk);
    match (pk.port, pk.channel) {
        (port::PLATFORM, 1) => platform(pk, &mut r),
        (port::LOG | port::PARAM, 0) => toc(pk, &mut r),
        (port::LOG, 1) => log_control(&mut r),
        (port::LOG, 2) => {
            let block = r.u8("log data without block id")?;
            let t = r.take(3, "log data without timestamp")?;
            let ms = u32::from_le_bytes([t[0], t[1], t[2], 0]);
            Ok(Incoming::LogData {
                block,
                ms,
                values: r.rest(),
            })
        }
        (port::PARAM, 1) => {
            let id = r.u16("param read answer without id")?;
            let status = r.u8("param read answer without status")?;
            Ok(Incoming::ParamValue {
                id,
                status,
                value: r.rest(),
                write: false,
            })
        }
        (port::PARAM, 2) => {
            let id = r.u16("param write answer without id")?;
            Ok(Incoming::ParamValue {
                id,
                status: 0,
                value: r.rest(),
                write: true,
            })
        }
        (port::SUPERVISOR, _) => supervisor(pk, &mut r),
        (port::LINK, 0) => Ok(Incoming::Echo),
        (port::CONSOLE, 0) => Ok(Incoming::Console(pk.payload())),
        _ => Ok(Incoming::Other),
    }
}

fn platform<'a>(pk: &'a Packet, r: &mut Reader<'a>) -> Result<Incoming<'a>, DecodeError> {
    match r.u8("empty platform answer")? {
        0 => {
            let v = r.u8("protocol version answer without version")?;
            r.end("protocol version answer too long")?;
            Ok(Incoming::ProtocolVersion(v))
        }
        _ => {
            let _ = pk;
            Ok(Incoming::Other)
        }
    }
}

fn toc<'a>(pk: &'a Packet, r: &mut Reader<'a>) -> Result<Incoming<'a>, DecodeError> {
    match r.u8("empty TOC answer")? {
        TOC_INFO_V2 => {
            let count = r.u16("TOC info without count")?;
            let crc = r.u32("TOC info without CRC")?;
            Ok(Incoming::TocInfo {
                port: pk.port,
                count,
                crc,
            })
        }
        TOC_ITEM_V2 => {
            let id = r.u16("TOC item without id")?;
            let ty = r.u8("TOC item without type")?;
            let rest = r.rest();
            let mut parts = rest.splitn(3, |&b| b == 0);
            let group = parts.next().unwrap_or_default();
            let name = parts
                .next()
                .ok_or(pk.bad("TOC item without a NUL after the group"))?;
            let tail = parts
                .next()
                .ok_or(pk.bad("TOC item without a NUL after the name"))?;
            if group.is_empty() || name.is_empty() || !tail.is_empty() {
                return Err(pk.bad("TOC item name is not group\\0name\\0"));
            }
            Ok(Incoming::TocItem {
                port: pk.port,
                id,
                ty,
                group,
                name,
            })
        }
        _ => Ok(Incoming::Other),
    }
}

fn log_control<'a>(r: &mut Reader<'a>) -> Result<Incoming<'a>, DecodeError> {
    let cmd = r.u8("empty log control answer")?;
    let block = r.u8("log control answer without block id")?;
    let errno = r.u8("log control answer without status")?;
    r.end("log control answer too long")?;
    Ok(Incoming::LogControl { cmd, block, errno })
}

fn supervisor<'a>(pk: &'a Packet, r: &mut Reader<'a>) -> Result<Incoming<'a>, DecodeError> {
    match (pk.channel, r.u8("empty supervisor answer")?) {
        (0, 0x8C) => {
            let v = r.u16("supervisor info without bitfield")?;
            r.end("supervisor info too long")?;
            Ok(Incoming::SupervisorInfo(v))
        }
        (1, 0x81) => {
            let ok = r.u8("arming answer without result")? != 0;
            let armed = r.u8("arming answer without state")? != 0;
            Ok(Incoming::Arming { ok, armed })
        }
        _ => Ok(Incoming::Other),
    }
}
