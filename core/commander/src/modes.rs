//! Per-drone flight modes: what the commander sends a drone when it is not (or no longer) the
//! algorithm's, and how operator commands change the mode (a mission, [`crate::mission`], issues
//! the same commands).
//!
//! | mode | sends | leaves when |
//! |---|---|---|
//! | Idle | `NONE` | operator Takeoff (or Algorithm if the bridge says it is flying) |
//! | TakingOff | `TAKEOFF [h]` | within 0.1 m of `h` → Hover; stale / lost, bridge failsafe → Fallback |
//! | Hover | `HOVER` (position latched) | operator command |
//! | Algorithm | the plugin's command | stale / lost pose, bridge failsafe (`FLAG_FAILSAFE`) or plugin fault → Fallback |
//! | Landing | `LAND [0]` | z < 0.1 m and the bridge cleared FLAG_FLYING → Idle |
//! | Emergency | `EMERGENCY` every tick | never (terminal) |
//! | Fallback | `HOVER`, or `LAND [0]` (config) | operator command; a landed Land-fallback → Idle |
//!
//! A drone in Fallback stays there until an operator (or the mission) hands it back: a pose
//! that turns fresh again, or a bridge failsafe that clears, does not resume the algorithm by
//! itself.

use coflyers_abi::{CommandVerdict, ControlMode, UpperCommand};
use coflyers_wire::message::{CommandKind, DroneState};

use crate::config::FallbackKind;
use crate::control::api::FlightCommand;
use crate::poses::PoseHealth;

/// Takeoff counts as done within this distance of the takeoff height, m.
pub const TAKEOFF_TOLERANCE_M: f64 = 0.1;
/// A drone whose bridge never reported FLAG_FLYING (a CoFlyers-package bridge) has landed below
/// this height, m; a bridge that reports its flight state is trusted instead (its FLAG_FLYING
/// clears on the vehicle's own landed / disarmed state, whatever its height estimate says).
pub const LANDED_HEIGHT_M: f64 = 0.1;

/// A drone's flight mode (`as u32` in the tick record).
#[repr(u32)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Mode {
    /// On the ground; sends `NONE`.
    #[default]
    Idle = 0,
    /// Sends `TAKEOFF` until at height.
    TakingOff = 1,
    /// Sends `HOVER` (position latched).
    Hover = 2,
    /// Flown by the plugin.
    Algorithm = 3,
    /// Sends `LAND` until down.
    Landing = 4,
    /// Sends `EMERGENCY` every tick; terminal.
    Emergency = 5,
    /// The configured fallback after a fault or a bad pose.
    Fallback = 6,
}

impl Mode {
    /// Lower-case name (status, logs).
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Idle => "idle",
            Mode::TakingOff => "taking_off",
            Mode::Hover => "hover",
            Mode::Algorithm => "algorithm",
            Mode::Landing => "landing",
            Mode::Emergency => "emergency",
            Mode::Fallback => "fallback",
        }
    }

    /// The mode numbered `v` in a tick record.
    pub const fn from_u32(v: u32) -> Option<Mode> {
        Some(match v {
            0 => Mode::Idle,
            1 => Mode::TakingOff,
            2 => Mode::Hover,
            3 => Mode::Algorithm,
            4 => Mode::Landing,
            5 => Mode::Emergency,
            6 => Mode::Fallback,
            _ => return None,
        })
    }
}

/// A command kind with its (at most 4-float) payload, before the safety filter.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Setpoint {
    pub kind: CommandKind,
    pub values: [f64; 4],
}

impl Setpoint {
    /// A kind with a zero payload.
    pub const fn of(kind: CommandKind) -> Self {
        Self {
            kind,
            values: [0.0; 4],
        }
    }
}

pub use coflyers_abi::CommandFault;

/// Maps a plugin's upper command onto the wire catalogue (modes 2–8 → the same kinds; 5–8 carry
/// `[x, y, z, yaw]`, `[vx, vy, vz, yaw_rate]`, `[vx, vy, z, yaw_rate]`, `[ax, ay, az, yaw_rate]`),
/// after the one check both hosts apply ([`UpperCommand::validate`]): `Ok(None)` for mode NONE
/// (no command: the drone falls back, no fault), an error for an unknown mode or a non-finite
/// value in any row.
pub fn plugin_setpoint(c: &UpperCommand) -> Result<Option<Setpoint>, CommandFault> {
    if c.validate()? == CommandVerdict::NoCommand {
        return Ok(None);
    }
    let (p, v, a) = (c.position_m, c.velocity_mps, c.acceleration_mps2);
    let (kind, values) = match c.mode {
        ControlMode::ARMING => (CommandKind::ARM, [0.0; 4]),
        ControlMode::TAKEOFF => (CommandKind::TAKEOFF, [p[2], 0.0, 0.0, 0.0]),
        ControlMode::HOVER => (CommandKind::HOVER, [0.0; 4]),
        ControlMode::LAND => (CommandKind::LAND, [p[2].max(0.0), 0.0, 0.0, 0.0]),
        ControlMode::POSITION => (CommandKind::POSITION, [p[0], p[1], p[2], c.yaw_rad]),
        ControlMode::VELOCITY => (CommandKind::VELOCITY, [v[0], v[1], v[2], c.yaw_rate_radps]),
        ControlMode::VELOCITY_HORIZONTAL => (
            CommandKind::VELOCITY_HORIZONTAL,
            [v[0], v[1], p[2], c.yaw_rate_radps],
        ),
        ControlMode::ACCELERATION => (
            CommandKind::ACCELERATION,
            [a[0], a[1], a[2], c.yaw_rate_radps],
        ),
        ControlMode(m) => return Err(CommandFault::UnknownMode(m)),
    };
    Ok(Some(Setpoint { kind, values }))
}

/// What the modes need from the config.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeSettings {
    pub takeoff_height_m: f64,
    pub fallback: FallbackKind,
}

/// One drone's mode and the position latched when it started hovering.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DroneMode {
    mode: Mode,
    hover_m: [f64; 3],
    /// Height of the takeoff in progress, m (0: the settings' height).
    takeoff_m: f64,
    /// The bridge has reported FLAG_FLYING for this drone: it reports its flight state.
    reports_flying: bool,
}

fn flying(s: Option<&DroneState>) -> bool {
    s.is_some_and(|s| s.flags & DroneState::FLAG_FLYING != 0)
}

/// The bridge's own failsafe has the drone (PX4 left OFFBOARD, mocap loss, commander silence,
/// critical battery): the commander stops flying it with the algorithm, so the two never fight.
fn bridge_failsafe(s: Option<&DroneState>) -> bool {
    s.is_some_and(|s| s.flags & DroneState::FLAG_FAILSAFE != 0)
}

impl DroneMode {
    /// A drone starting in `mode`.
    pub const fn new(mode: Mode) -> Self {
        Self {
            mode,
            hover_m: [0.0; 3],
            takeoff_m: 0.0,
            reports_flying: false,
        }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// After a command put the drone in TakingOff: climb to `height_m` (not the settings').
    pub fn latch_takeoff_height(&mut self, height_m: f64) {
        if self.mode == Mode::TakingOff {
            self.takeoff_m = height_m;
        }
    }

    /// The height this drone takes off to, m.
    pub fn takeoff_height_m(&self, settings: &ModeSettings) -> f64 {
        if self.takeoff_m > 0.0 {
            self.takeoff_m
        } else {
            settings.takeoff_height_m
        }
    }

    /// Where the drone was when it last started to hover (Hover or Fallback), m.
    pub fn hover_position_m(&self) -> [f64; 3] {
        self.hover_m
    }

    fn enter(&mut self, mode: Mode, state: Option<&DroneState>) {
        if matches!(mode, Mode::Hover | Mode::Fallback)
            && let Some(s) = state
        {
            self.hover_m = s.position_m;
        }
        self.mode = mode;
    }

    /// Applies an operator command; returns true if the mode changed.
    ///
    /// Emergency is terminal. Takeoff is taken from Idle, Landing and Fallback; Algorithm from
    /// Hover, TakingOff, Fallback, and Idle when the bridge reports the drone flying; Hover from
    /// any airborne mode; Land from anything but Idle.
    pub fn apply(&mut self, cmd: FlightCommand, state: Option<&DroneState>) -> bool {
        use Mode::*;
        let from = self.mode;
        let to = match (cmd, from) {
            (_, Emergency) => return false,
            (FlightCommand::Emergency, _) => Emergency,
            (FlightCommand::Takeoff, Idle | Landing | Fallback) => TakingOff,
            (FlightCommand::Algorithm, Hover | TakingOff | Fallback) => Algorithm,
            (FlightCommand::Algorithm, Idle) if flying(state) => Algorithm,
            (FlightCommand::Hover, TakingOff | Algorithm | Landing | Fallback) => Hover,
            (FlightCommand::Land, TakingOff | Hover | Algorithm | Fallback) => Landing,
            _ => return false,
        };
        self.enter(to, state);
        to != from
    }

    /// A fault or a bad pose: Algorithm and TakingOff go to Fallback. Returns true if it did.
    pub fn fall_back(&mut self, state: Option<&DroneState>) -> bool {
        if matches!(self.mode, Mode::Algorithm | Mode::TakingOff) {
            self.enter(Mode::Fallback, state);
            true
        } else {
            false
        }
    }

    /// Advances the mode for this tick and returns what to send. `plugin` is the plugin's
    /// (already checked) setpoint for this drone, if it ran for it.
    pub fn update(
        &mut self,
        settings: &ModeSettings,
        state: Option<&DroneState>,
        health: PoseHealth,
        plugin: Option<&Setpoint>,
    ) -> Setpoint {
        if matches!(health, PoseHealth::Stale | PoseHealth::Lost) || bridge_failsafe(state) {
            self.fall_back(state);
        }
        let z = state.map(|s| s.position_m[2]);
        self.reports_flying |= flying(state);
        // A bridge that reports its flight state is trusted when the report is live (a vehicle
        // whose data stopped is "not flying" too); otherwise the height decides.
        let live = !matches!(health, PoseHealth::Lost)
            && state.is_some_and(|s| {
                s.flags & (DroneState::FLAG_LOST | DroneState::FLAG_POSE_INVALID) == 0
            });
        let landed = !flying(state)
            && if self.reports_flying {
                live
            } else {
                z.is_some_and(|z| z < LANDED_HEIGHT_M)
            };
        let takeoff_m = self.takeoff_height_m(settings);
        match self.mode {
            Mode::TakingOff if z.is_some_and(|z| (z - takeoff_m).abs() < TAKEOFF_TOLERANCE_M) => {
                self.enter(Mode::Hover, state)
            }
            Mode::Landing if landed => self.enter(Mode::Idle, state),
            Mode::Fallback if settings.fallback == FallbackKind::Land && landed => {
                self.enter(Mode::Idle, state)
            }
            _ => {}
        }
        match self.mode {
            Mode::Idle => Setpoint::of(CommandKind::NONE),
            Mode::TakingOff => Setpoint {
                kind: CommandKind::TAKEOFF,
                values: [takeoff_m, 0.0, 0.0, 0.0],
            },
            Mode::Hover => Setpoint::of(CommandKind::HOVER),
            Mode::Algorithm => plugin.copied().unwrap_or(Setpoint::of(CommandKind::NONE)),
            Mode::Landing => Setpoint::of(CommandKind::LAND),
            Mode::Emergency => Setpoint::of(CommandKind::EMERGENCY),
            Mode::Fallback => match settings.fallback {
                FallbackKind::Hover => Setpoint::of(CommandKind::HOVER),
                FallbackKind::Land => Setpoint::of(CommandKind::LAND),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bridge_that_reports_landed_is_trusted_whatever_its_height_estimate() {
        let settings = ModeSettings {
            takeoff_height_m: 1.0,
            fallback: FallbackKind::Land,
        };
        let mut s = DroneState {
            flags: DroneState::FLAG_FLYING,
            position_m: [0.0, 0.0, 0.8],
            ..DroneState::default()
        };
        let mut m = DroneMode::new(Mode::Landing);
        m.update(&settings, Some(&s), PoseHealth::Fresh, None);
        assert_eq!(m.mode(), Mode::Landing);
        // PX4 landed and disarmed with its estimate 0.8 m above ground.
        s.flags = 0;
        m.update(&settings, Some(&s), PoseHealth::Fresh, None);
        assert_eq!(m.mode(), Mode::Idle);
        // A bridge that never reports FLAG_FLYING: only the height says landed.
        let mut m = DroneMode::new(Mode::Landing);
        m.update(&settings, Some(&s), PoseHealth::Fresh, None);
        assert_eq!(m.mode(), Mode::Landing);
        s.position_m[2] = 0.05;
        m.update(&settings, Some(&s), PoseHealth::Fresh, None);
        assert_eq!(m.mode(), Mode::Idle);
    }

    #[test]
    fn plugin_modes_map_onto_the_catalogue() {
        let c = UpperCommand {
            mode: ControlMode::VELOCITY_HORIZONTAL,
            position_m: [1.0, 2.0, 0.7],
            velocity_mps: [0.3, -0.2, 9.0],
            yaw_rate_radps: 0.1,
            ..Default::default()
        };
        let s = plugin_setpoint(&c).unwrap().unwrap();
        assert_eq!(s.kind, CommandKind::VELOCITY_HORIZONTAL);
        assert_eq!(s.values, [0.3, -0.2, 0.7, 0.1]);
        let s = plugin_setpoint(&UpperCommand {
            mode: ControlMode::POSITION,
            yaw_rad: 0.5,
            ..c
        })
        .unwrap()
        .unwrap();
        assert_eq!(
            (s.kind, s.values),
            (CommandKind::POSITION, [1.0, 2.0, 0.7, 0.5])
        );
        let s = plugin_setpoint(&UpperCommand {
            mode: ControlMode::VELOCITY,
            ..c
        })
        .unwrap()
        .unwrap();
        assert_eq!(s.values, [0.3, -0.2, 9.0, 0.1]);
        let s = plugin_setpoint(&UpperCommand {
            mode: ControlMode::ACCELERATION,
            acceleration_mps2: [1.0, 0.0, -1.0],
            ..c
        })
        .unwrap()
        .unwrap();
        assert_eq!(
            (s.kind, s.values),
            (CommandKind::ACCELERATION, [1.0, 0.0, -1.0, 0.1])
        );
        assert_eq!(
            plugin_setpoint(&UpperCommand {
                mode: ControlMode::TAKEOFF,
                ..c
            })
            .unwrap()
            .unwrap(),
            Setpoint {
                kind: CommandKind::TAKEOFF,
                values: [0.7, 0.0, 0.0, 0.0]
            }
        );
        assert_eq!(
            plugin_setpoint(&UpperCommand {
                mode: ControlMode::HOVER,
                ..c
            })
            .unwrap()
            .unwrap()
            .kind,
            CommandKind::HOVER
        );
        assert_eq!(
            plugin_setpoint(&UpperCommand {
                mode: ControlMode::LAND,
                ..c
            })
            .unwrap()
            .unwrap()
            .kind,
            CommandKind::LAND
        );
        assert_eq!(
            plugin_setpoint(&UpperCommand {
                mode: ControlMode(9),
                ..c
            }),
            Err(CommandFault::UnknownMode(9))
        );
        assert_eq!(
            plugin_setpoint(&UpperCommand {
                mode: ControlMode::NONE,
                ..c
            }),
            Ok(None)
        );
        let mut nan = c;
        nan.velocity_mps[0] = f64::NAN;
        assert_eq!(
            plugin_setpoint(&nan),
            Err(CommandFault::NonFinite { row: 4 })
        );
        // A row the mode does not use must be finite too (the one rule of both hosts,
        // `UpperCommand::validate`): the simulator has always faulted on it.
        let mut unused = c;
        unused.acceleration_mps2[0] = f64::INFINITY;
        assert_eq!(
            plugin_setpoint(&unused),
            Err(CommandFault::NonFinite { row: 8 })
        );
    }
}
