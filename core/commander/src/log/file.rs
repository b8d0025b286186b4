//! The flight-log file format. Everything is little-endian.
//!
//! ```text
//! file   := preamble header frame*
//! preamble (24 bytes):
//!   magic          8 bytes  b"CFLYLOG\0"
//!   version        u32      FORMAT_VERSION
//!   record_size    u32      size_of::<TickRecord>()   (a reader refuses other builds' layouts)
//!   row_size       u32      size_of::<DroneTick>()
//!   max_drones     u32      MAX_DRONES
//! header:
//!   len            u32      length of the JSON text
//!   crc            u32      CRC-32 (IEEE) of the JSON text
//!   json           len bytes, a `LogHeader`
//! frame:
//!   kind           u8       1 = tick, 2 = event
//!   len            u32      payload length
//!   crc            u32      CRC-32 (IEEE) of kind, len (as written) and payload
//!   payload        len bytes
//! tick payload:
//!   the first TICK_FIXED_BYTES bytes of the `#[repr(C)]` TickRecord (tick … lidar_digest), then
//!   n_drones rows of DroneTick, each its raw `#[repr(C)]` bytes (all fields are u32 / u64 /
//!   i64 / f32 / f64 with no padding: checked at compile time below).
//! event payload:
//!   serde_json of a `LogEvent`.
//! ```
//! A frame that is short, has an unknown kind or fails its CRC ends the readable log (a torn
//! tail after a crash): the reader stops there and says so.

use std::mem::{offset_of, size_of};

use coflyers_abi::{AgentObservation, UpperCommand};
use coflyers_wire::message::{DroneCommand, MAX_DRONES};
use serde::{Deserialize, Serialize};

use super::identity::PluginIdentity;
use super::record::{DroneTick, TickRecord};

/// File magic.
pub const MAGIC: [u8; 8] = *b"CFLYLOG\0";
/// Format version written and accepted.
/// Version 3 added the plugin identities (name, version, library hash) replay checks and the
/// digests of what the plugin was handed each tick.
pub const FORMAT_VERSION: u32 = 3;
/// Preamble length in bytes.
pub const PREAMBLE_BYTES: usize = 24;
/// Frame header length: kind, len, crc.
pub const FRAME_HEADER_BYTES: usize = 9;
/// Frame kind of a tick record.
pub const KIND_TICK: u8 = 1;
/// Frame kind of a log event.
pub const KIND_EVENT: u8 = 2;
/// Bytes of a tick payload before the drone rows.
pub const TICK_FIXED_BYTES: usize = offset_of!(TickRecord, drones);
/// Bytes of one drone row.
pub const ROW_BYTES: usize = size_of::<DroneTick>();
/// Largest frame payload a reader accepts (a full tick record, or a generous event).
pub const MAX_PAYLOAD_BYTES: usize = size_of::<TickRecord>() + (1 << 20);
/// Largest JSON header a reader accepts (it carries the scenario's full text).
pub const MAX_HEADER_BYTES: usize = 64 << 20;

// Raw-byte encoding is only sound (no padding bytes are read) and portable (little-endian on
// disk) under these conditions.
const _: () = {
    assert!(cfg!(target_endian = "little"));
    assert!(size_of::<AgentObservation>() == 2 * 4 + 12 * 8);
    assert!(size_of::<UpperCommand>() == 2 * 4 + 12 * 8);
    assert!(size_of::<DroneCommand>() == 2 * 4 + 2 * 8 + 16 * 8);
    assert!(
        size_of::<DroneTick>()
            == size_of::<AgentObservation>()
                + 8
                + size_of::<UpperCommand>()
                + size_of::<DroneCommand>()
                + 4 * 4
    );
    assert!(TICK_FIXED_BYTES == 6 * 8 + 2 * 4 + 8 + 2 * 4 + 3 * 8);
    assert!(size_of::<TickRecord>() == TICK_FIXED_BYTES + MAX_DRONES * ROW_BYTES);
    assert!(MAX_PAYLOAD_BYTES <= u32::MAX as usize);
};

/// What a flight log says about the run, written once at the start as JSON.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LogHeader {
    /// When the log was created, UNIX-epoch nanoseconds.
    pub created_ns: u64,
    /// The commander configuration as it was loaded.
    pub commander_config: serde_json::Value,
    /// The fleet file as it was loaded.
    pub fleet: serde_json::Value,
    /// Scenario file path ("" if none).
    pub scenario_path: String,
    /// Scenario file's full text.
    pub scenario_text: String,
    /// Initial plugin: built-in name or library path.
    pub plugin: String,
    /// Initial plugin's name, version and library hash, as flown.
    pub plugin_identity: PluginIdentity,
    /// Initial plugin's parameter values, declaration order.
    pub plugin_params: Vec<f64>,
    /// Initial plugin's parameter names, declaration order (informational).
    #[serde(default)]
    pub plugin_param_names: Vec<String>,
    /// Generation number of the initial plugin instance (the loop numbers it 1; replay also
    /// accepts the first record's generation if the two disagree).
    #[serde(default)]
    pub plugin_generation: u32,
    /// Capacity the plugin was created with: most agents.
    #[serde(default)]
    pub max_agents: usize,
    /// Capacity the plugin was created with: most shill agents.
    #[serde(default)]
    pub max_shills: usize,
    /// Seed of the plugin's random stream.
    pub rng_seed: u64,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Loop period, s.
    pub period_s: f64,
    /// Global ids of the drones flown, in row order.
    pub drone_ids: Vec<u32>,
}

/// The preamble this build writes.
pub fn preamble() -> [u8; PREAMBLE_BYTES] {
    let mut p = [0u8; PREAMBLE_BYTES];
    p[..8].copy_from_slice(&MAGIC);
    p[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    p[12..16].copy_from_slice(&(size_of::<TickRecord>() as u32).to_le_bytes());
    p[16..20].copy_from_slice(&(ROW_BYTES as u32).to_le_bytes());
    p[20..24].copy_from_slice(&(MAX_DRONES as u32).to_le_bytes());
    p
}

/// The CRC of a frame: kind, len and payload.
pub fn frame_crc(kind: u8, len: u32, payload: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&[kind]);
    h.update(&len.to_le_bytes());
    h.update(payload);
    h.finalize()
}

/// The tick payload of `rec`: fixed fields, then its first `n_drones` rows (clamped to
/// MAX_DRONES). Borrowed straight from the record, no copy.
pub fn tick_payload(rec: &TickRecord) -> &[u8] {
    let n = (rec.n_drones as usize).min(MAX_DRONES);
    let len = TICK_FIXED_BYTES + n * ROW_BYTES;
    // SAFETY: TickRecord is repr(C) with no padding (asserted above), so every one of its bytes
    // is initialised; `len` is at most size_of::<TickRecord>().
    unsafe { std::slice::from_raw_parts(rec as *const TickRecord as *const u8, len) }
}

/// Why a tick payload could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TickDecodeError {
    #[error("tick payload of {0} bytes is shorter than its header")]
    TooShort(usize),
    #[error("tick payload names {0} drones (max {MAX_DRONES})")]
    TooManyDrones(u32),
    #[error("tick payload is {len} bytes, its n_drones needs {expected}")]
    LengthMismatch { len: usize, expected: usize },
}

/// Decodes a tick payload into `rec` (rows beyond n_drones are zeroed).
pub fn decode_tick(payload: &[u8], rec: &mut TickRecord) -> Result<(), TickDecodeError> {
    if payload.len() < TICK_FIXED_BYTES {
        return Err(TickDecodeError::TooShort(payload.len()));
    }
    let off = offset_of!(TickRecord, n_drones);
    let mut nb = [0u8; 4];
    nb.copy_from_slice(&payload[off..off + 4]);
    let n = u32::from_le_bytes(nb);
    if n as usize > MAX_DRONES {
        return Err(TickDecodeError::TooManyDrones(n));
    }
    let expected = TICK_FIXED_BYTES + n as usize * ROW_BYTES;
    if payload.len() != expected {
        return Err(TickDecodeError::LengthMismatch {
            len: payload.len(),
            expected,
        });
    }
    // SAFETY: every bit pattern is a valid TickRecord (integers and floats only, no padding);
    // the copy stays within both buffers.
    unsafe {
        let dst = rec as *mut TickRecord as *mut u8;
        std::ptr::copy_nonoverlapping(payload.as_ptr(), dst, expected);
        std::ptr::write_bytes(dst.add(expected), 0, size_of::<TickRecord>() - expected);
    }
    Ok(())
}

/// A zeroed record on the heap (never on the stack: it is ~96 KB).
pub fn boxed_zeroed_record() -> Box<TickRecord> {
    let layout = std::alloc::Layout::new::<TickRecord>();
    // SAFETY: non-zero-sized layout; all-zero is a valid TickRecord; Box frees with the same
    // layout through the global allocator.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout) as *mut TickRecord;
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_payload_round_trips() {
        let mut a = boxed_zeroed_record();
        a.tick = 7;
        a.time_s = 0.014;
        a.lateness_ns = -3;
        a.n_drones = 2;
        a.drones[0].observation.position_m = [1.0, 2.0, 3.0];
        a.drones[1].sent.values[15] = -0.5;
        a.drones[2].mode = 9; // beyond n_drones: not written
        let bytes = tick_payload(&a).to_vec();
        assert_eq!(bytes.len(), TICK_FIXED_BYTES + 2 * ROW_BYTES);
        let mut b = boxed_zeroed_record();
        b.drones[3].mode = 5;
        decode_tick(&bytes, &mut b).unwrap();
        assert_eq!(b.tick, 7);
        assert_eq!(b.lateness_ns, -3);
        assert_eq!(b.drones(), a.drones());
        assert_eq!(b.drones[2].mode, 0);
        assert_eq!(b.drones[3].mode, 0);
        assert!(decode_tick(&bytes[..bytes.len() - 1], &mut b).is_err());
    }
}
