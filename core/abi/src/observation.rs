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

/// Per-observer knowledge, for hosts that model imperfect communication (delay, GPS error,
/// range and packet loss: the realistic unit model).
///
/// With it, row `j` of `StepInput::agents` is what the others receive from agent `j`, `own[i]`
/// is what agent `i` measures of itself, and agent `i` hears exactly the agents
/// `heard[heard_offsets[i]..heard_offsets[i + 1]]` (ascending, never `i`). A null `own` means
/// the `agents` rows; a null `heard_offsets` means everyone hears everyone.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ObserverView {
    /// `n_agents` rows, or null.
    pub own: *const AgentObservation,
    /// `n_agents + 1` non-decreasing offsets into `heard`, starting at 0, or null.
    pub heard_offsets: *const u32,
    /// Agent indices, `heard_offsets[n_agents]` of them.
    pub heard: *const u32,
}

impl ObserverView {
    /// No per-observer knowledge: everyone sees the `agents` rows and hears everyone.
    pub const NONE: Self = Self {
        own: core::ptr::null(),
        heard_offsets: core::ptr::null(),
        heard: core::ptr::null(),
    };
}

impl Default for ObserverView {
    fn default() -> Self {
        Self::NONE
    }
}
