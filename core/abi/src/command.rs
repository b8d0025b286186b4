//! The upper-level command an algorithm emits per agent.

/// Upper control mode, as numbered by the original (`command_upper_s` modes).
///
/// A plain `u32` newtype rather than an enum so that any value crossing the C boundary is a
/// valid Rust value; hosts reject unknown modes.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ControlMode(pub u32);

impl ControlMode {
    /// No command (host falls back to its configured behaviour).
    pub const NONE: Self = Self(0);
    pub const ARMING: Self = Self(1);
    pub const TAKEOFF: Self = Self(2);
    pub const HOVER: Self = Self(3);
    pub const LAND: Self = Self(4);
    /// Track position and yaw.
    pub const POSITION: Self = Self(5);
    /// Track 3-D velocity and yaw rate.
    pub const VELOCITY: Self = Self(6);
    /// Track horizontal velocity, hold height (`position_m[2]`); the shipped algorithms use this.
    pub const VELOCITY_HORIZONTAL: Self = Self(7);
    /// Acceleration feed-forward.
    pub const ACCELERATION: Self = Self(8);

    /// True for the modes 1–8 the original defines.
    pub const fn is_known(self) -> bool {
        self.0 >= 1 && self.0 <= 8
    }

    /// Human-readable name.
    pub const fn name(self) -> &'static str {
        match self.0 {
            0 => "none",
            1 => "arming",
            2 => "takeoff",
            3 => "hover",
            4 => "land",
            5 => "position",
            6 => "velocity",
            7 => "velocity_horizontal",
            8 => "acceleration",
            _ => "unknown",
        }
    }
}

/// The 12-row upper command of the original plus its control mode, world frame ENU.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpperCommand {
    pub mode: ControlMode,
    pub _reserved: u32,
    /// Desired position (rows 1–3).
    pub position_m: [f64; 3],
    /// Desired yaw (row 4).
    pub yaw_rad: f64,
    /// Desired / feed-forward velocity (rows 5–7).
    pub velocity_mps: [f64; 3],
    /// Desired yaw rate (row 8).
    pub yaw_rate_radps: f64,
    /// Feed-forward acceleration (rows 9–11).
    pub acceleration_mps2: [f64; 3],
    /// Yaw acceleration (row 12, unused by the shipped controllers).
    pub yaw_acceleration_radps2: f64,
}

impl UpperCommand {
    /// The 12 rows in the original's order (pos xyz yaw, vel xyz yaw-rate, acc xyz yaw-acc).
    pub fn rows(&self) -> [f64; 12] {
        let (p, v, a) = (self.position_m, self.velocity_mps, self.acceleration_mps2);
        [
            p[0],
            p[1],
            p[2],
            self.yaw_rad,
            v[0],
            v[1],
            v[2],
            self.yaw_rate_radps,
            a[0],
            a[1],
            a[2],
            self.yaw_acceleration_radps2,
        ]
    }

    /// Builds a command from the original's 12 rows.
    pub fn from_rows(mode: ControlMode, r: &[f64; 12]) -> Self {
        Self {
            mode,
            _reserved: 0,
            position_m: [r[0], r[1], r[2]],
            yaw_rad: r[3],
            velocity_mps: [r[4], r[5], r[6]],
            yaw_rate_radps: r[7],
            acceleration_mps2: [r[8], r[9], r[10]],
            yaw_acceleration_radps2: r[11],
        }
    }

    /// True if every row is finite (all 12 rows tested without early exit, so the test is
    /// branch-free and vectorises).
    pub fn is_finite(&self) -> bool {
        self.rows().iter().fold(true, |ok, x| ok & x.is_finite())
    }
}
