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

/// What a host does with one plugin command that passed [`UpperCommand::validate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandVerdict {
    /// Fly it: a mode of 1–8 with every row finite.
    Fly,
    /// Mode [`ControlMode::NONE`]: the plugin has no command for this agent. The host applies
    /// its fallback for the agent (the simulator hovers it at its observed position, the
    /// commander sends the drone's configured fallback); not a fault. The rows are not read.
    NoCommand,
}

/// Why a plugin command is invalid: the host treats it as a plugin fault for that agent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandFault {
    /// A mode outside 0..=8.
    UnknownMode(u32),
    /// Row `row` (0-based, the original's order of [`UpperCommand::rows`]) is NaN or ±∞.
    NonFinite { row: u8 },
}

impl CommandFault {
    /// Short description (static, so reporting never allocates).
    pub const fn message(self) -> &'static str {
        match self {
            CommandFault::UnknownMode(_) => "plugin gave an unknown control mode",
            CommandFault::NonFinite { .. } => "plugin gave a NaN or infinite value",
        }
    }
}

impl core::fmt::Display for CommandFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            CommandFault::UnknownMode(m) => write!(f, "unknown control mode {m}"),
            CommandFault::NonFinite { row } => write!(f, "non-finite value in row {row}"),
        }
    }
}

impl UpperCommand {
    /// The one definition of a valid plugin command, applied by both hosts (simulator and
    /// commander) to every command of every step:
    ///
    /// * mode [`ControlMode::NONE`] → [`CommandVerdict::NoCommand`] (the rows are ignored);
    /// * a mode outside 0..=8 → [`CommandFault::UnknownMode`];
    /// * a mode of 1–8 with any of the 12 rows NaN or infinite — used by that mode or not →
    ///   [`CommandFault::NonFinite`] naming the first such row;
    /// * otherwise [`CommandVerdict::Fly`].
    ///
    /// Unused rows are checked too: a non-finite value anywhere is a plugin bug, and the check
    /// then stays one branch-free pass over the whole command.
    pub fn validate(&self) -> Result<CommandVerdict, CommandFault> {
        if self.mode == ControlMode::NONE {
            return Ok(CommandVerdict::NoCommand);
        }
        if !self.mode.is_known() {
            return Err(CommandFault::UnknownMode(self.mode.0));
        }
        if self.is_finite() {
            return Ok(CommandVerdict::Fly);
        }
        let row = self.rows().iter().position(|x| !x.is_finite()).unwrap_or(0);
        Err(CommandFault::NonFinite { row: row as u8 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_is_the_documented_rule() {
        let good = UpperCommand {
            mode: ControlMode::VELOCITY_HORIZONTAL,
            position_m: [1.0, 2.0, 0.7],
            velocity_mps: [0.3, -0.2, 0.0],
            ..UpperCommand::default()
        };
        assert_eq!(good.validate(), Ok(CommandVerdict::Fly));
        for m in 1..=8 {
            let c = UpperCommand {
                mode: ControlMode(m),
                ..good
            };
            assert_eq!(c.validate(), Ok(CommandVerdict::Fly), "mode {m}");
        }
        for row in 0..12 {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut r = good.rows();
                r[row] = bad;
                let c = UpperCommand::from_rows(good.mode, &r);
                assert_eq!(
                    c.validate(),
                    Err(CommandFault::NonFinite { row: row as u8 }),
                    "row {row} = {bad}"
                );
                // NONE reads no row.
                let none = UpperCommand::from_rows(ControlMode::NONE, &r);
                assert_eq!(none.validate(), Ok(CommandVerdict::NoCommand));
            }
        }
        for m in [9, 100, u32::MAX] {
            let c = UpperCommand {
                mode: ControlMode(m),
                ..good
            };
            assert_eq!(c.validate(), Err(CommandFault::UnknownMode(m)));
        }
    }
}
