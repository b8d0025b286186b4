//! Packets to a Crazyflie: requests of the connection set-up, setpoints, the high-level
//! commander, external position and the stop / arming commands. Every layout here has a fixed
//! size of at most 30 bytes, so building cannot fail.

use crate::crtp::{Builder, Packet, port};
use crate::message::{TOC_INFO_V2, TOC_ITEM_V2, log_cmd};

fn done(b: Builder) -> Packet {
    b.finish().expect("a fixed CRTP layout of at most 30 bytes")
}

/// Platform: ask for the CRTP protocol version.
pub fn protocol_version() -> Packet {
    done(Builder::new(port::PLATFORM, 1).u8(0))
}

/// Link control echo (a ping).
pub fn echo() -> Packet {
    done(Builder::new(port::LINK, 0).u8(0))
}

/// TOC info (version 2) for `port::LOG` or `port::PARAM`.
pub fn toc_info(toc_port: u8) -> Packet {
    done(Builder::new(toc_port, 0).u8(TOC_INFO_V2))
}

/// TOC item `id` (version 2).
pub fn toc_item(toc_port: u8, id: u16) -> Packet {
    done(Builder::new(toc_port, 0).u8(TOC_ITEM_V2).u16(id))
}

/// Param write: id and the value's little-endian bytes (at most 8).
pub fn param_write(id: u16, value: &[u8]) -> Packet {
    done(Builder::new(port::PARAM, 2).u16(id).bytes(value))
}

/// Log: delete every block.
pub fn log_reset() -> Packet {
    done(Builder::new(port::LOG, 1).u8(log_cmd::RESET))
}

/// Log: create block `block` from (type byte, TOC id) pairs; `None` if they do not fit.
pub fn log_create(block: u8, vars: &[(u8, u16)]) -> Option<Packet> {
    let mut b = Builder::new(port::LOG, 1).u8(log_cmd::CREATE_V2).u8(block);
    for &(ty, id) in vars {
        b = b.u8(ty).u16(id);
    }
    b.finish()
}

/// Log: start block `block` every `period_10ms` × 10 ms.
pub fn log_start(block: u8, period_10ms: u8) -> Packet {
    done(
        Builder::new(port::LOG, 1)
            .u8(log_cmd::START)
            .u8(block)
            .u8(period_10ms),
    )
}

/// Generic commander: stop (motors off).
pub fn stop() -> Packet {
    done(Builder::new(port::GENERIC, 0).u8(0))
}

/// Generic commander: world position (m) and yaw (deg).
pub fn position(p_m: [f32; 3], yaw_deg: f32) -> Packet {
    done(
        Builder::new(port::GENERIC, 0)
            .u8(7)
            .f32(p_m[0])
            .f32(p_m[1])
            .f32(p_m[2])
            .f32(yaw_deg),
    )
}

/// Generic commander: world velocity (m/s) and yaw rate (deg/s), protocol 9 and later.
pub fn velocity_world(v_mps: [f32; 3], yaw_rate_dps: f32) -> Packet {
    done(
        Builder::new(port::GENERIC, 0)
            .u8(8)
            .f32(v_mps[0])
            .f32(v_mps[1])
            .f32(v_mps[2])
            .f32(yaw_rate_dps),
    )
}

/// Generic commander: hover (body-frame vx, vy m/s, yaw rate deg/s, absolute height m),
/// protocol 9 and later.
pub fn hover(v_body_mps: [f32; 2], yaw_rate_dps: f32, z_m: f32) -> Packet {
    done(
        Builder::new(port::GENERIC, 0)
            .u8(10)
            .f32(v_body_mps[0])
            .f32(v_body_mps[1])
            .f32(yaw_rate_dps)
            .f32(z_m),
    )
}

fn mm(v: f32) -> i16 {
    (v * 1000.0).clamp(i16::MIN as f32, i16::MAX as f32) as i16
}

/// Generic commander: full state (position m, velocity m/s, acceleration m/s², quaternion
/// x,y,z,w, body rates rad/s), sent as mm, mm/s, mm/s², the compressed quaternion and mrad/s.
pub fn full_state(
    p_m: [f32; 3],
    v_mps: [f32; 3],
    a_mps2: [f32; 3],
    q_xyzw: [f32; 4],
    w_radps: [f32; 3],
) -> Packet {
    let mut b = Builder::new(port::GENERIC, 0).u8(6);
    for x in p_m.iter().chain(&v_mps).chain(&a_mps2) {
        b = b.i16(mm(*x));
    }
    b = b.u32(compress_quaternion(q_xyzw));
    for x in w_radps {
        b = b.i16(mm(x));
    }
    done(b)
}

/// Generic commander meta: hand control back to the high-level commander.
pub fn notify_setpoint_stop(remain_valid_ms: u32) -> Packet {
    done(Builder::new(port::GENERIC, 1).u8(0).u32(remain_valid_ms))
}

/// High-level commander: takeoff to `height_m` in `duration_s` (keeping the current yaw).
pub fn takeoff(height_m: f32, duration_s: f32) -> Packet {
    done(
        Builder::new(port::HIGH_LEVEL, 0)
            .u8(7)
            .u8(0)
            .f32(height_m)
            .f32(0.0)
            .u8(1)
            .f32(duration_s),
    )
}

/// High-level commander: land to `height_m` in `duration_s` (keeping the current yaw).
pub fn land(height_m: f32, duration_s: f32) -> Packet {
    done(
        Builder::new(port::HIGH_LEVEL, 0)
            .u8(8)
            .u8(0)
            .f32(height_m)
            .f32(0.0)
            .u8(1)
            .f32(duration_s),
    )
}

/// High-level commander: go to an absolute position / yaw (rad) in `duration_s`.
pub fn go_to(p_m: [f32; 3], yaw_rad: f32, duration_s: f32) -> Packet {
    done(
        Builder::new(port::HIGH_LEVEL, 0)
            .u8(4)
            .u8(0)
            .u8(0)
            .f32(p_m[0])
            .f32(p_m[1])
            .f32(p_m[2])
            .f32(yaw_rad)
            .f32(duration_s),
    )
}

/// High-level commander: stop (motors off).
pub fn hl_stop() -> Packet {
    done(Builder::new(port::HIGH_LEVEL, 0).u8(3).u8(0))
}

/// Localization: external position (m).
pub fn extpos(p_m: [f32; 3]) -> Packet {
    done(
        Builder::new(port::LOCALIZATION, 0)
            .f32(p_m[0])
            .f32(p_m[1])
            .f32(p_m[2]),
    )
}

/// Localization: external pose (m, quaternion x,y,z,w).
pub fn extpose(p_m: [f32; 3], q_xyzw: [f32; 4]) -> Packet {
    let mut b = Builder::new(port::LOCALIZATION, 1).u8(8);
    for x in p_m.iter().chain(&q_xyzw) {
        b = b.f32(*x);
    }
    done(b)
}

/// Emergency stop: the supervisor port from protocol 12, the localization port before.
pub fn emergency_stop(protocol: u8) -> Packet {
    if protocol >= 12 {
        done(Builder::new(port::SUPERVISOR, 1).u8(3))
    } else {
        done(Builder::new(port::LOCALIZATION, 1).u8(3))
    }
}

/// Arming request: the supervisor port from protocol 12, the platform port before.
pub fn arm(protocol: u8, arm: bool) -> Packet {
    if protocol >= 12 {
        done(Builder::new(port::SUPERVISOR, 1).u8(1).u8(arm as u8))
    } else {
        done(Builder::new(port::PLATFORM, 0).u8(1).u8(arm as u8))
    }
}

/// Supervisor: ask for the info bitfield.
pub fn supervisor_info() -> Packet {
    done(Builder::new(port::SUPERVISOR, 0).u8(0x0C))
}

/// The firmware's 32-bit "smallest three" quaternion (quatcompress.h): the index of the largest
/// component in the top two bits, then the other three as sign + 9-bit magnitude scaled by √2.
pub fn compress_quaternion(q_xyzw: [f32; 4]) -> u32 {
    let n = q_xyzw.iter().map(|v| v * v).sum::<f32>().sqrt();
    let q = if n > 0.0 && n.is_finite() {
        q_xyzw.map(|v| v / n)
    } else {
        [0.0, 0.0, 0.0, 1.0]
    };
    let mut largest = 0;
    for i in 1..4 {
        if q[i].abs() > q[largest].abs() {
            largest = i;
        }
    }
    let negate = q[largest] < 0.0;
    let mut comp = largest as u32;
    for (i, v) in q.iter().enumerate() {
        if i != largest {
            let neg = (*v < 0.0) ^ negate;
            let mag = ((511.0 * v.abs() * std::f32::consts::SQRT_2) + 0.5).min(511.0) as u32;
            comp = (comp << 10) | ((neg as u32) << 9) | mag;
        }
    }
    comp
}
