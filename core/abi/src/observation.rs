//! What the algorithm sees of each agent at an upper-control tick.

/// One agent's observed state, world frame ENU, SI units.
///
/// Matches the original's observation rows: position, (noisy) velocity, acceleration and
/// ZXY Euler attitude (yaw, roll, pitch). Point-mass models report zero attitude.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AgentObservation {
    /// Global drone id (0-based), stable across hosts.
    pub id: u32,
    /// Bit flags, see [`AgentObservation::FLAG_STALE`] and friends.
    pub flags: u32,
    pub position_m: [f64; 3],
    pub velocity_mps: [f64; 3],
    pub acceleration_mps2: [f64; 3],
    /// Yaw, roll, pitch (ZXY convention), radians.
    pub attitude_rad: [f64; 3],
}

impl AgentObservation {
    /// The pose is older than the host's staleness limit (commander only).
    pub const FLAG_STALE: u32 = 1;
    /// The drone is not flying under the algorithm (landed, hovering on a failsafe).
    pub const FLAG_INACTIVE: u32 = 2;
}
