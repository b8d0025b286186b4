//! What the bridge knows of one Crazyflie, from its log blocks, and the two blocks it asks for.

use crate::toc::Toc;

/// Supervisor info bits (supervisor.info / the supervisor port's bitfield).
pub mod supervisor_bit {
    /// Can be armed.
    pub const CAN_BE_ARMED: u16 = 1 << 0;
    /// Armed.
    pub const ARMED: u16 = 1 << 1;
    /// Can fly.
    pub const CAN_FLY: u16 = 1 << 3;
    /// Flying.
    pub const FLYING: u16 = 1 << 4;
    /// Tumbled.
    pub const TUMBLED: u16 = 1 << 5;
    /// Locked (after an emergency stop: restart needed).
    pub const LOCKED: u16 = 1 << 6;
    /// Crashed.
    pub const CRASHED: u16 = 1 << 7;
}

/// The Crazyflie's state estimate and health, ENU world frame (the mocap frame the extpos uses).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CfState {
    /// Position estimate, m.
    pub pos_m: [f32; 3],
    /// Velocity estimate, m/s.
    pub vel_mps: [f32; 3],
    /// Roll, pitch, yaw, rad (pitch turned from the firmware's legacy sign to right-handed).
    pub rpy_rad: [f32; 3],
    /// Battery voltage, V.
    pub vbat_v: f32,
    /// pm.state (0 battery, 1 charging, 2 charged, 3 low power, 4 shutdown).
    pub pm_state: i8,
    /// supervisor.info bits ([`supervisor_bit`]), 0 when the firmware has no such variable.
    pub supervisor: u16,
    /// Pose block updates received.
    pub pose_updates: u64,
    /// Status block updates received.
    pub status_updates: u64,
}

/// Battery charge 0..1 from a single-cell LiPo voltage (the discharge curve of the firmware's
/// power-management module, linear between its points).
pub fn charge_from_voltage(v: f32) -> f32 {
    const CURVE: [(f32, f32); 11] = [
        (3.00, 0.0),
        (3.78, 0.1),
        (3.83, 0.2),
        (3.87, 0.3),
        (3.89, 0.4),
        (3.92, 0.5),
        (3.96, 0.6),
        (4.00, 0.7),
        (4.04, 0.8),
        (4.10, 0.9),
        (4.20, 1.0),
    ];
    if !v.is_finite() || v <= CURVE[0].0 {
        return 0.0;
    }
    for w in CURVE.windows(2) {
        let ((v0, c0), (v1, c1)) = (w[0], w[1]);
        if v <= v1 {
            return c0 + (c1 - c0) * (v - v0) / (v1 - v0);
        }
    }
    1.0
}

/// One variable of a log block: where it sits and how to read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    /// Which field of [`CfState`] it fills.
    pub field: Field,
    /// Log type id it is fetched as (1 u8 .. 7 float).
    pub fetch: u8,
}

/// A state field a log variable fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// Position component.
    Pos(usize),
    /// Velocity component.
    Vel(usize),
    /// Roll / pitch / yaw (deg on the wire).
    Rpy(usize),
    /// pm.vbat.
    Vbat,
    /// pm.state.
    PmState,
    /// supervisor.info.
    Supervisor,
}

/// Log type id → size in bytes.
pub fn log_type_size(fetch: u8) -> Option<usize> {
    match fetch {
        1 | 4 => Some(1),
        2 | 5 | 8 => Some(2),
        3 | 6 | 7 => Some(4),
        _ => None,
    }
}

/// A block the bridge creates: TOC ids with type bytes, and the decode layout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// Block id on the Crazyflie.
    pub id: u8,
    /// (stored << 4 | fetch, TOC id) for the create command.
    pub vars: Vec<(u8, u16)>,
    /// Decode layout, in order.
    pub slots: Vec<Slot>,
    /// Bytes of one data packet's values.
    pub size: usize,
}

/// Pose block id.
pub const POSE_BLOCK: u8 = 1;
/// Status block id.
pub const STATUS_BLOCK: u8 = 2;

/// A variable the bridge logs, and whether the Crazyflie must have it.
struct Wanted(&'static str, Field, u8, bool);

const POSE_VARS: [Wanted; 6] = [
    Wanted("stateEstimate.x", Field::Pos(0), 7, true),
    Wanted("stateEstimate.y", Field::Pos(1), 7, true),
    Wanted("stateEstimate.z", Field::Pos(2), 7, true),
    Wanted("stateEstimate.vx", Field::Vel(0), 7, true),
    Wanted("stateEstimate.vy", Field::Vel(1), 7, true),
    Wanted("stateEstimate.vz", Field::Vel(2), 7, true),
];

const STATUS_VARS: [Wanted; 6] = [
    Wanted("stateEstimate.roll", Field::Rpy(0), 7, true),
    Wanted("stateEstimate.pitch", Field::Rpy(1), 7, true),
    Wanted("stateEstimate.yaw", Field::Rpy(2), 7, true),
    Wanted("pm.vbat", Field::Vbat, 7, true),
    Wanted("supervisor.info", Field::Supervisor, 2, false),
    Wanted("pm.state", Field::PmState, 4, false),
];

fn block(id: u8, wanted: &[Wanted], toc: &Toc) -> Result<Block, &'static str> {
    let mut b = Block {
        id,
        vars: Vec::new(),
        slots: Vec::new(),
        size: 0,
    };
    for w in wanted {
        match toc.find(w.0) {
            Some((toc_id, ty)) => {
                b.vars.push(((ty & 0x0F) << 4 | w.2, toc_id));
                b.slots.push(Slot {
                    field: w.1,
                    fetch: w.2,
                });
                b.size += log_type_size(w.2).unwrap_or(0);
            }
            None if w.3 => return Err(w.0),
            None => {}
        }
    }
    Ok(b)
}

/// The pose and status blocks for this log TOC; `Err(name)` names a missing variable.
pub fn blocks(toc: &Toc) -> Result<[Block; 2], &'static str> {
    Ok([
        block(POSE_BLOCK, &POSE_VARS, toc)?,
        block(STATUS_BLOCK, &STATUS_VARS, toc)?,
    ])
}

fn read(fetch: u8, b: &[u8]) -> f32 {
    match fetch {
        1 => b[0] as f32,
        4 => b[0] as i8 as f32,
        2 => u16::from_le_bytes([b[0], b[1]]) as f32,
        5 => i16::from_le_bytes([b[0], b[1]]) as f32,
        3 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        6 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        7 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        _ => f32::NAN,
    }
}

impl Block {
    /// Fills `state` from one data packet's values; false (state untouched) unless the length
    /// is exactly the block's and every float is finite.
    pub fn apply(&self, values: &[u8], state: &mut CfState) -> bool {
        if values.len() != self.size {
            return false;
        }
        let mut parsed = [0f32; 8];
        let mut off = 0;
        for (i, s) in self.slots.iter().enumerate() {
            let n = log_type_size(s.fetch).unwrap_or(0);
            parsed[i] = read(s.fetch, &values[off..off + n]);
            if !parsed[i].is_finite() {
                return false;
            }
            off += n;
        }
        for (s, v) in self.slots.iter().zip(parsed) {
            match s.field {
                Field::Pos(i) => state.pos_m[i] = v,
                Field::Vel(i) => state.vel_mps[i] = v,
                Field::Rpy(1) => state.rpy_rad[1] = -v.to_radians(),
                Field::Rpy(i) => state.rpy_rad[i] = v.to_radians(),
                Field::Vbat => state.vbat_v = v,
                Field::PmState => state.pm_state = v as i8,
                Field::Supervisor => state.supervisor = v as u16,
            }
        }
        if self.id == POSE_BLOCK {
            state.pose_updates += 1;
        } else {
            state.status_updates += 1;
        }
        true
    }
}
