//! Per-drone flight modes: what the commander sends a drone when it is not (or no longer) the
//! algorithm's, how operator commands change the mode, and the optional unattended mission.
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

use coflyers_abi::{ControlMode, UpperCommand};
use coflyers_wire::message::{CommandKind, DroneState};

use crate::config::{FallbackKind, MissionConfig};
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

/// Why a plugin's command for a drone cannot be sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandFault {
    /// Mode 0: the plugin has no command for this drone (the drone falls back, no revert).
    NoCommand,
    /// A mode outside 1..=8.
    UnknownMode(u32),
    /// A value the mode uses is NaN or infinite.
    NonFinite,
}

impl CommandFault {
    /// Short description (static, so reporting never allocates).
    pub const fn message(self) -> &'static str {
        match self {
            CommandFault::NoCommand => "plugin gave no command (mode 0)",
            CommandFault::UnknownMode(_) => "plugin gave an unknown control mode",
            CommandFault::NonFinite => "plugin gave a NaN or infinite value",
        }
    }
}

/// Maps a plugin's upper command onto the wire catalogue (modes 2–8 → the same kinds; 5–8 carry
/// `[x, y, z, yaw]`, `[vx, vy, vz, yaw_rate]`, `[vx, vy, z, yaw_rate]`, `[ax, ay, az, yaw_rate]`).
pub fn plugin_setpoint(c: &UpperCommand) -> Result<Setpoint, CommandFault> {
    let (p, v, a) = (c.position_m, c.velocity_mps, c.acceleration_mps2);
    let (kind, values, n) = match c.mode {
        ControlMode::NONE => return Err(CommandFault::NoCommand),
        ControlMode::ARMING => (CommandKind::ARM, [0.0; 4], 1),
        ControlMode::TAKEOFF => (CommandKind::TAKEOFF, [p[2], 0.0, 0.0, 0.0], 1),
        ControlMode::HOVER => (CommandKind::HOVER, [0.0; 4], 1),
        ControlMode::LAND => (CommandKind::LAND, [p[2].max(0.0), 0.0, 0.0, 0.0], 1),
        ControlMode::POSITION => (CommandKind::POSITION, [p[0], p[1], p[2], c.yaw_rad], 4),
        ControlMode::VELOCITY => (
            CommandKind::VELOCITY,
            [v[0], v[1], v[2], c.yaw_rate_radps],
            4,
        ),
        ControlMode::VELOCITY_HORIZONTAL => (
            CommandKind::VELOCITY_HORIZONTAL,
            [v[0], v[1], p[2], c.yaw_rate_radps],
            4,
        ),
        ControlMode::ACCELERATION => (
            CommandKind::ACCELERATION,
            [a[0], a[1], a[2], c.yaw_rate_radps],
            4,
        ),
        ControlMode(m) => return Err(CommandFault::UnknownMode(m)),
    };
    if values[..n].iter().all(|x| x.is_finite()) {
        Ok(Setpoint { kind, values })
    } else {
        Err(CommandFault::NonFinite)
    }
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
            reports_flying: false,
        }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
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
        let landed =
            !flying(state) && (self.reports_flying || z.is_some_and(|z| z < LANDED_HEIGHT_M));
        match self.mode {
            Mode::TakingOff
                if z.is_some_and(|z| {
                    (z - settings.takeoff_height_m).abs() < TAKEOFF_TOLERANCE_M
                }) =>
            {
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
                values: [settings.takeoff_height_m, 0.0, 0.0, 0.0],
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

/// Where an unattended mission is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MissionPhase {
    /// Nothing issued yet: waiting for a valid pose of every drone (bridges and their
    /// devices may come up after the commander).
    Start,
    /// Takeoff issued; waiting for every drone to reach height.
    TakingOff,
    /// The algorithm has flown since `since_s` (loop time).
    Flying { since_s: f64 },
    /// Land issued; waiting for every drone to be down.
    Landing,
    /// Everyone is down.
    Done,
}

/// Take off → algorithm once every drone that took off is at height → land after
/// `algorithm_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    config: MissionConfig,
    phase: MissionPhase,
}

impl Mission {
    /// A mission at its start.
    pub fn new(config: MissionConfig) -> Self {
        Self {
            config,
            phase: MissionPhase::Start,
        }
    }

    /// Current phase.
    pub fn phase(&self) -> MissionPhase {
        self.phase
    }

    /// Advances the mission at loop time `time_s`, changing the drones' modes; returns the
    /// command it issued this tick, if any. `state(i)` is the newest state of drone row `i`.
    pub fn step(
        &mut self,
        time_s: f64,
        modes: &mut [DroneMode],
        state: &dyn Fn(usize) -> Option<DroneState>,
    ) -> Option<FlightCommand> {
        let issue = |cmd: FlightCommand, only: Option<Mode>, modes: &mut [DroneMode]| {
            for (i, m) in modes.iter_mut().enumerate() {
                if only.is_none_or(|o| m.mode() == o) {
                    m.apply(cmd, state(i).as_ref());
                }
            }
            Some(cmd)
        };
        let all_posed = (0..modes.len()).all(|i| {
            state(i).is_some_and(|s| {
                s.flags & (DroneState::FLAG_LOST | DroneState::FLAG_POSE_INVALID) == 0
            })
        });
        match self.phase {
            MissionPhase::Start if !all_posed => None,
            MissionPhase::Start if self.config.takeoff => {
                self.phase = MissionPhase::TakingOff;
                issue(FlightCommand::Takeoff, Some(Mode::Idle), modes)
            }
            MissionPhase::Start => {
                self.phase = MissionPhase::Flying { since_s: time_s };
                issue(FlightCommand::Algorithm, None, modes)
            }
            MissionPhase::TakingOff => {
                let pending = modes.iter().any(|m| m.mode() == Mode::TakingOff);
                let ready = modes.iter().any(|m| m.mode() == Mode::Hover);
                if !pending && ready {
                    self.phase = MissionPhase::Flying { since_s: time_s };
                    issue(FlightCommand::Algorithm, Some(Mode::Hover), modes)
                } else {
                    None
                }
            }
            MissionPhase::Flying { since_s } if time_s - since_s >= self.config.algorithm_s => {
                self.phase = MissionPhase::Landing;
                issue(FlightCommand::Land, None, modes)
            }
            MissionPhase::Landing
                if modes
                    .iter()
                    .all(|m| matches!(m.mode(), Mode::Idle | Mode::Emergency)) =>
            {
                self.phase = MissionPhase::Done;
                None
            }
            _ => None,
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
        let s = plugin_setpoint(&c).unwrap();
        assert_eq!(s.kind, CommandKind::VELOCITY_HORIZONTAL);
        assert_eq!(s.values, [0.3, -0.2, 0.7, 0.1]);
        let s = plugin_setpoint(&UpperCommand {
            mode: ControlMode::POSITION,
            yaw_rad: 0.5,
            ..c
        })
        .unwrap();
        assert_eq!(
            (s.kind, s.values),
            (CommandKind::POSITION, [1.0, 2.0, 0.7, 0.5])
        );
        let s = plugin_setpoint(&UpperCommand {
            mode: ControlMode::VELOCITY,
            ..c
        })
        .unwrap();
        assert_eq!(s.values, [0.3, -0.2, 9.0, 0.1]);
        let s = plugin_setpoint(&UpperCommand {
            mode: ControlMode::ACCELERATION,
            acceleration_mps2: [1.0, 0.0, -1.0],
            ..c
        })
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
            .kind,
            CommandKind::HOVER
        );
        assert_eq!(
            plugin_setpoint(&UpperCommand {
                mode: ControlMode::LAND,
                ..c
            })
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
            Err(CommandFault::NoCommand)
        );
        let mut nan = c;
        nan.velocity_mps[0] = f64::NAN;
        assert_eq!(plugin_setpoint(&nan), Err(CommandFault::NonFinite));
        // An unused row may be anything.
        let mut unused = c;
        unused.acceleration_mps2[0] = f64::INFINITY;
        assert!(plugin_setpoint(&unused).is_ok());
    }
}
