//! Maps every [`DroneCommand`] kind to what PX4 offboard understands: a streamed setpoint
//! (SET_POSITION_TARGET_LOCAL_NED with a type mask, or SET_ATTITUDE_TARGET) or a one-shot
//! command (land, arm, forced disarm).
//!
//! Unlike the original node (spec §3.3), VELOCITY and FULL_STATE are flown, not turned into a
//! landing; TAKEOFF uses the commanded height; position commands subtract the spawn offset.

use coflyers_wire::message::{CommandKind, DroneCommand};
use mavlink::dialects::common as mav;

use crate::frames::{
    SpawnOffset, enu_to_ned, euler_enu_to_ned, euler_from_quat, quat_from_euler, yaw_enu_to_ned,
    yaw_rate_enu_to_ned,
};

/// POSITION_TARGET_TYPEMASK bits (MAVLink common; same as mavros PositionTarget).
pub mod mask {
    /// Ignore x.
    pub const X: u16 = 1;
    /// Ignore y.
    pub const Y: u16 = 2;
    /// Ignore z.
    pub const Z: u16 = 4;
    /// Ignore vx.
    pub const VX: u16 = 8;
    /// Ignore vy.
    pub const VY: u16 = 16;
    /// Ignore vz.
    pub const VZ: u16 = 32;
    /// Ignore afx.
    pub const AX: u16 = 64;
    /// Ignore afy.
    pub const AY: u16 = 128;
    /// Ignore afz.
    pub const AZ: u16 = 256;
    /// Acceleration fields are forces.
    pub const FORCE: u16 = 512;
    /// Ignore yaw.
    pub const YAW: u16 = 1024;
    /// Ignore yaw rate.
    pub const YAW_RATE: u16 = 2048;
    /// Position + yaw (0x9F8 = 2552).
    pub const POSITION: u16 = VX | VY | VZ | AX | AY | AZ | YAW_RATE;
    /// Velocity + yaw rate (0x5C7 = 1479).
    pub const VELOCITY: u16 = X | Y | Z | AX | AY | AZ | YAW;
    /// Horizontal velocity + z position + yaw rate (0x5E3 = 1507).
    pub const VELOCITY_HORIZONTAL: u16 = X | Y | VZ | AX | AY | AZ | YAW;
    /// Acceleration + yaw rate (0x43F = 1087).
    pub const ACCELERATION: u16 = X | Y | Z | VX | VY | VZ | YAW;
    /// Position + velocity + acceleration + yaw + yaw rate (nothing ignored).
    pub const FULL_STATE: u16 = 0;
    /// ATTITUDE_TARGET_TYPEMASK: ignore body roll and pitch rates (use quaternion, yaw rate, thrust).
    pub const ATTITUDE_USE_YAW_RATE: u8 = 1 | 2;
}

/// `MAV_CMD_COMPONENT_ARM_DISARM` param2 that forces a disarm in flight (PX4 magic).
pub const FORCE_DISARM_MAGIC: f32 = 21196.0;

/// A local-frame setpoint in PX4's NED, as SET_POSITION_TARGET_LOCAL_NED carries it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LocalSetpoint {
    /// POSITION_TARGET_TYPEMASK (see [`mask`]).
    pub type_mask: u16,
    /// Local NED position, m.
    pub position_ned_m: [f32; 3],
    /// NED velocity, m/s.
    pub velocity_ned_mps: [f32; 3],
    /// NED acceleration, m/s².
    pub acceleration_ned_mps2: [f32; 3],
    /// NED yaw, rad.
    pub yaw_ned_rad: f32,
    /// NED yaw rate (about down), rad/s.
    pub yaw_rate_ned_radps: f32,
}

/// An attitude setpoint as SET_ATTITUDE_TARGET carries it (FRD body in NED).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AttitudeSetpoint {
    /// ATTITUDE_TARGET_TYPEMASK.
    pub type_mask: u8,
    /// Attitude quaternion `[w, x, y, z]`.
    pub q: [f32; 4],
    /// Body yaw rate (FRD z), rad/s.
    pub body_yaw_rate_radps: f32,
    /// Collective thrust, 0..1.
    pub thrust_frac: f32,
}

/// What PX4 should be streamed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setpoint {
    /// SET_POSITION_TARGET_LOCAL_NED.
    Local(LocalSetpoint),
    /// SET_ATTITUDE_TARGET.
    Attitude(AttitudeSetpoint),
}

/// A one-shot MAVLink command (COMMAND_LONG with acks and retries).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OneShot {
    /// MAV_CMD_COMPONENT_ARM_DISARM param1 = 1.
    Arm,
    /// MAV_CMD_NAV_LAND (PX4 AUTO.LAND at the current position).
    Land,
    /// MAV_CMD_COMPONENT_ARM_DISARM param1 = 0, param2 = 21196 (motors off now).
    ForceDisarm,
}

/// The outcome of one command for the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// Nothing new: keep streaming the current setpoint.
    Keep,
    /// Stream this setpoint from now on.
    Stream(Setpoint),
    /// Send this command (the stream keeps its last setpoint).
    Command(OneShot),
}

/// What the mapper needs to know about the vehicle: its newest measured pose.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleView {
    /// World ENU position, m.
    pub position_m: [f64; 3],
    /// ENU yaw, rad.
    pub yaw_rad: f64,
}

/// Stateful command → setpoint mapping for one vehicle (it latches hover and takeoff targets on
/// the command's edge).
#[derive(Clone, Debug)]
pub struct SetpointMapper {
    /// The vehicle's place in the world frame.
    pub spawn: SpawnOffset,
    /// Takeoff height when the command gives none (≤ 0), world z, m.
    pub default_takeoff_height_m: f64,
    previous: Option<CommandKind>,
    latched: Option<Setpoint>,
}

impl SetpointMapper {
    /// A mapper for a vehicle at `spawn` that takes off to `default_takeoff_height_m` when told
    /// no height.
    pub fn new(spawn: SpawnOffset, default_takeoff_height_m: f64) -> Self {
        Self {
            spawn,
            default_takeoff_height_m,
            previous: None,
            latched: None,
        }
    }

    /// A position + yaw setpoint at world ENU `p_m`, ENU yaw `yaw_rad`.
    pub fn position(&self, p_m: [f64; 3], yaw_rad: f64) -> Setpoint {
        Setpoint::Local(LocalSetpoint {
            type_mask: mask::POSITION,
            position_ned_m: f32x3(self.spawn.world_enu_to_local_ned(p_m)),
            yaw_ned_rad: yaw_enu_to_ned(yaw_rad) as f32,
            ..LocalSetpoint::default()
        })
    }

    /// Maps one command given the vehicle's newest pose. Invalid commands (unknown kind,
    /// non-finite payload) give [`Action::Keep`].
    pub fn apply(&mut self, cmd: &DroneCommand, view: &VehicleView) -> Action {
        if !cmd.is_valid() {
            return Action::Keep;
        }
        let edge = self.previous != Some(cmd.kind);
        self.previous = Some(cmd.kind);
        let v = &cmd.values;
        match cmd.kind {
            CommandKind::NONE => Action::Keep,
            CommandKind::ARM => {
                if edge {
                    Action::Command(OneShot::Arm)
                } else {
                    Action::Keep
                }
            }
            CommandKind::TAKEOFF | CommandKind::HOVER => {
                if edge || self.latched.is_none() {
                    let p = view.position_m;
                    let z = if cmd.kind == CommandKind::TAKEOFF {
                        if v[0] > 0.0 {
                            self.spawn.offset_m[2] + v[0]
                        } else {
                            self.spawn.offset_m[2] + self.default_takeoff_height_m
                        }
                    } else {
                        p[2]
                    };
                    self.latched = Some(self.position([p[0], p[1], z], view.yaw_rad));
                }
                self.latched.map_or(Action::Keep, Action::Stream)
            }
            CommandKind::LAND => {
                if v[0] > 0.0 {
                    // Descend to a height and hold there (no disarm).
                    if edge || self.latched.is_none() {
                        let p = view.position_m;
                        self.latched =
                            Some(self.position(
                                [p[0], p[1], self.spawn.offset_m[2] + v[0]],
                                view.yaw_rad,
                            ));
                    }
                    self.latched.map_or(Action::Keep, Action::Stream)
                } else if edge {
                    self.latched = None;
                    Action::Command(OneShot::Land)
                } else {
                    Action::Keep
                }
            }
            CommandKind::POSITION => {
                self.latched = None;
                Action::Stream(self.position([v[0], v[1], v[2]], v[3]))
            }
            CommandKind::VELOCITY => {
                self.latched = None;
                Action::Stream(Setpoint::Local(LocalSetpoint {
                    type_mask: mask::VELOCITY,
                    velocity_ned_mps: f32x3(enu_to_ned([v[0], v[1], v[2]])),
                    yaw_rate_ned_radps: yaw_rate_enu_to_ned(v[3]) as f32,
                    ..LocalSetpoint::default()
                }))
            }
            CommandKind::VELOCITY_HORIZONTAL => {
                self.latched = None;
                Action::Stream(Setpoint::Local(LocalSetpoint {
                    type_mask: mask::VELOCITY_HORIZONTAL,
                    position_ned_m: [0.0, 0.0, self.spawn.world_height_to_local_down(v[2]) as f32],
                    velocity_ned_mps: f32x3(enu_to_ned([v[0], v[1], 0.0])),
                    yaw_rate_ned_radps: yaw_rate_enu_to_ned(v[3]) as f32,
                    ..LocalSetpoint::default()
                }))
            }
            CommandKind::ACCELERATION => {
                self.latched = None;
                Action::Stream(Setpoint::Local(LocalSetpoint {
                    type_mask: mask::ACCELERATION,
                    acceleration_ned_mps2: f32x3(enu_to_ned([v[0], v[1], v[2]])),
                    yaw_rate_ned_radps: yaw_rate_enu_to_ned(v[3]) as f32,
                    ..LocalSetpoint::default()
                }))
            }
            CommandKind::ATTITUDE => {
                self.latched = None;
                let [r, p, y] = euler_enu_to_ned(v[1], v[2], view.yaw_rad);
                let q = quat_from_euler(r, p, y);
                Action::Stream(Setpoint::Attitude(AttitudeSetpoint {
                    type_mask: mask::ATTITUDE_USE_YAW_RATE,
                    q: q.map(|x| x as f32),
                    body_yaw_rate_radps: yaw_rate_enu_to_ned(v[0]) as f32,
                    thrust_frac: v[3].clamp(0.0, 1.0) as f32,
                }))
            }
            CommandKind::FULL_STATE => {
                self.latched = None;
                let yaw_enu = euler_from_quat([v[9], v[10], v[11], v[12]])[2];
                Action::Stream(Setpoint::Local(LocalSetpoint {
                    type_mask: mask::FULL_STATE,
                    position_ned_m: f32x3(self.spawn.world_enu_to_local_ned([v[0], v[1], v[2]])),
                    velocity_ned_mps: f32x3(enu_to_ned([v[3], v[4], v[5]])),
                    acceleration_ned_mps2: f32x3(enu_to_ned([v[6], v[7], v[8]])),
                    yaw_ned_rad: yaw_enu_to_ned(yaw_enu) as f32,
                    yaw_rate_ned_radps: yaw_rate_enu_to_ned(v[15]) as f32,
                }))
            }
            CommandKind::EMERGENCY => {
                if edge {
                    Action::Command(OneShot::ForceDisarm)
                } else {
                    Action::Keep
                }
            }
            _ => Action::Keep,
        }
    }
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// The MAVLink message that streams `sp` to `target_system` (component 1).
pub fn to_message(sp: &Setpoint, target_system: u8, time_boot_ms: u32) -> mav::MavMessage {
    match sp {
        Setpoint::Local(l) => mav::MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            mav::SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms,
                target_system,
                target_component: 1,
                coordinate_frame: mav::MavFrame::MAV_FRAME_LOCAL_NED,
                type_mask: mav::PositionTargetTypemask::from_bits_truncate(l.type_mask),
                x: l.position_ned_m[0],
                y: l.position_ned_m[1],
                z: l.position_ned_m[2],
                vx: l.velocity_ned_mps[0],
                vy: l.velocity_ned_mps[1],
                vz: l.velocity_ned_mps[2],
                afx: l.acceleration_ned_mps2[0],
                afy: l.acceleration_ned_mps2[1],
                afz: l.acceleration_ned_mps2[2],
                yaw: l.yaw_ned_rad,
                yaw_rate: l.yaw_rate_ned_radps,
            },
        ),
        Setpoint::Attitude(a) => {
            mav::MavMessage::SET_ATTITUDE_TARGET(mav::SET_ATTITUDE_TARGET_DATA {
                time_boot_ms,
                target_system,
                target_component: 1,
                type_mask: mav::AttitudeTargetTypemask::from_bits_truncate(a.type_mask),
                q: a.q,
                body_roll_rate: 0.0,
                body_pitch_rate: 0.0,
                body_yaw_rate: a.body_yaw_rate_radps,
                thrust: a.thrust_frac,
                // MAVLink 2 extension; zero is trimmed from the frame (the same bytes as without it).
                thrust_body: [0.0; 3],
            })
        }
    }
}

/// COMMAND_LONG for a one-shot command.
pub fn command_for(cmd: OneShot, target_system: u8, confirmation: u8) -> mav::MavMessage {
    let (command, p1, p2) = match cmd {
        OneShot::Arm => (mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
        OneShot::ForceDisarm => (
            mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            0.0,
            FORCE_DISARM_MAGIC,
        ),
        OneShot::Land => (mav::MavCmd::MAV_CMD_NAV_LAND, 0.0, 0.0),
    };
    // NAV_LAND: param4 yaw NaN = keep, params 5..7 NaN = here.
    let nan = f32::NAN;
    let (p4, p5, p6, p7) = if matches!(cmd, OneShot::Land) {
        (nan, nan, nan, nan)
    } else {
        (0.0, 0.0, 0.0, 0.0)
    };
    command_long(
        command,
        target_system,
        confirmation,
        [p1, p2, 0.0, p4, p5, p6, p7],
    )
}

/// A COMMAND_LONG to component 1 of `target_system`.
pub fn command_long(
    command: mav::MavCmd,
    target_system: u8,
    confirmation: u8,
    p: [f32; 7],
) -> mav::MavMessage {
    mav::MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
        target_system,
        target_component: 1,
        command,
        confirmation,
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(kind: CommandKind, vals: &[f64]) -> DroneCommand {
        let mut c = DroneCommand {
            kind,
            ..Default::default()
        };
        c.values[..vals.len()].copy_from_slice(vals);
        c
    }

    fn local(a: Action) -> LocalSetpoint {
        match a {
            Action::Stream(Setpoint::Local(l)) => l,
            other => panic!("expected a local setpoint, got {other:?}"),
        }
    }

    fn close(a: f32, b: f64) -> bool {
        (f64::from(a) - b).abs() < 1e-5
    }

    #[test]
    fn masks_have_the_documented_values() {
        assert_eq!(mask::POSITION, 2552);
        assert_eq!(mask::VELOCITY_HORIZONTAL, 1507);
        assert_eq!(mask::ACCELERATION, 1087);
        assert_eq!(mask::VELOCITY, 1479);
        assert_eq!(mask::ATTITUDE_USE_YAW_RATE, 3);
    }

    #[test]
    fn position_subtracts_the_spawn_offset_and_converts_yaw() {
        let mut m = SetpointMapper::new(SpawnOffset::new([-28.0, -4.84, 0.0]), 2.0);
        let l = local(m.apply(
            &cmd(CommandKind::POSITION, &[-27.0, -2.84, 3.0, 0.0]),
            &VehicleView::default(),
        ));
        assert_eq!(l.type_mask, mask::POSITION);
        // 2 m north, 1 m east, 3 m up of the origin.
        assert!(close(l.position_ned_m[0], 2.0));
        assert!(close(l.position_ned_m[1], 1.0));
        assert!(close(l.position_ned_m[2], -3.0));
        assert!(close(l.yaw_ned_rad, std::f64::consts::FRAC_PI_2));
    }

    #[test]
    fn velocity_kinds_are_flown_not_landed() {
        let mut m = SetpointMapper::new(SpawnOffset::new([0.0, 0.0, 0.0]), 2.0);
        let view = VehicleView::default();
        let l = local(m.apply(&cmd(CommandKind::VELOCITY, &[1.0, 2.0, 0.5, 0.3]), &view));
        assert_eq!(l.type_mask, mask::VELOCITY);
        assert_eq!(l.velocity_ned_mps, [2.0, 1.0, -0.5]);
        assert!(close(l.yaw_rate_ned_radps, -0.3));
        let l = local(m.apply(
            &cmd(CommandKind::VELOCITY_HORIZONTAL, &[1.0, 2.0, 1.5, 0.3]),
            &view,
        ));
        assert_eq!(l.type_mask, 1507);
        assert_eq!(l.velocity_ned_mps[..2], [2.0, 1.0]);
        assert!(close(l.position_ned_m[2], -1.5));
        let l = local(m.apply(
            &cmd(CommandKind::ACCELERATION, &[0.1, 0.2, 0.3, 0.0]),
            &view,
        ));
        assert_eq!(l.type_mask, 1087);
        assert!(close(l.acceleration_ned_mps2[0], 0.2) && close(l.acceleration_ned_mps2[2], -0.3));
    }

    #[test]
    fn full_state_combines_position_velocity_acceleration() {
        let mut m = SetpointMapper::new(SpawnOffset::new([1.0, 0.0, 0.0]), 2.0);
        // Identity quaternion: facing east (ENU yaw 0) → NED yaw π/2.
        let vals = [
            2.0, 3.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2,
        ];
        let l = local(m.apply(
            &cmd(CommandKind::FULL_STATE, &vals),
            &VehicleView::default(),
        ));
        assert_eq!(l.type_mask, mask::FULL_STATE);
        assert!(close(l.position_ned_m[0], 3.0) && close(l.position_ned_m[1], 1.0));
        assert!(close(l.position_ned_m[2], -1.0));
        assert!(close(l.velocity_ned_mps[1], 0.5));
        assert!(close(l.acceleration_ned_mps2[2], -0.1));
        assert!(close(l.yaw_ned_rad, std::f64::consts::FRAC_PI_2));
        assert!(close(l.yaw_rate_ned_radps, -0.2));
    }

    #[test]
    fn takeoff_and_hover_latch_on_the_edge() {
        let mut m = SetpointMapper::new(SpawnOffset::new([10.0, 0.0, 0.0]), 2.0);
        let mut view = VehicleView {
            position_m: [11.0, 1.0, 0.0],
            yaw_rad: 0.0,
        };
        // Takeoff without a height uses the configured one, at the current x, y.
        let l = local(m.apply(&cmd(CommandKind::TAKEOFF, &[0.0]), &view));
        assert!(close(l.position_ned_m[0], 1.0) && close(l.position_ned_m[1], 1.0));
        assert!(close(l.position_ned_m[2], -2.0));
        // Moving while the same command repeats does not move the target.
        view.position_m = [12.0, 1.0, 1.0];
        let again = local(m.apply(&cmd(CommandKind::TAKEOFF, &[0.0]), &view));
        assert_eq!(again, l);
        // A commanded height wins on a new edge.
        m.apply(&cmd(CommandKind::NONE, &[]), &view);
        let l = local(m.apply(&cmd(CommandKind::TAKEOFF, &[3.5]), &view));
        assert!(close(l.position_ned_m[1], 2.0) && close(l.position_ned_m[2], -3.5));
        // Hover latches the current position.
        let h = local(m.apply(&cmd(CommandKind::HOVER, &[]), &view));
        assert!(close(h.position_ned_m[2], -1.0) && close(h.position_ned_m[1], 2.0));
        view.position_m = [20.0, 5.0, 4.0];
        assert_eq!(local(m.apply(&cmd(CommandKind::HOVER, &[]), &view)), h);
    }

    #[test]
    fn attitude_uses_current_yaw_and_clamps_thrust() {
        let mut m = SetpointMapper::new(SpawnOffset::default(), 2.0);
        let view = VehicleView {
            position_m: [0.0; 3],
            yaw_rad: std::f64::consts::FRAC_PI_2, // facing north → NED yaw 0
        };
        let a = match m.apply(&cmd(CommandKind::ATTITUDE, &[0.4, 0.1, 0.0, 1.7]), &view) {
            Action::Stream(Setpoint::Attitude(a)) => a,
            other => panic!("{other:?}"),
        };
        assert_eq!(a.type_mask, 3);
        assert!(close(a.thrust_frac, 1.0));
        assert!(close(a.body_yaw_rate_radps, -0.4));
        let e = euler_from_quat(a.q.map(f64::from));
        assert!((e[0] - 0.1).abs() < 1e-6 && e[1].abs() < 1e-6 && e[2].abs() < 1e-6);
    }

    #[test]
    fn land_emergency_arm_are_one_shots_on_the_edge() {
        let mut m = SetpointMapper::new(SpawnOffset::default(), 2.0);
        let v = VehicleView::default();
        assert_eq!(
            m.apply(&cmd(CommandKind::ARM, &[0.0]), &v),
            Action::Command(OneShot::Arm)
        );
        assert_eq!(m.apply(&cmd(CommandKind::ARM, &[0.0]), &v), Action::Keep);
        assert_eq!(
            m.apply(&cmd(CommandKind::LAND, &[0.0]), &v),
            Action::Command(OneShot::Land)
        );
        assert_eq!(m.apply(&cmd(CommandKind::LAND, &[0.0]), &v), Action::Keep);
        assert_eq!(
            m.apply(&cmd(CommandKind::EMERGENCY, &[]), &v),
            Action::Command(OneShot::ForceDisarm)
        );
        match command_for(OneShot::ForceDisarm, 3, 0) {
            mav::MavMessage::COMMAND_LONG(c) => {
                assert_eq!(c.command, mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
                assert_eq!((c.param1, c.param2, c.target_system), (0.0, 21196.0, 3));
            }
            other => panic!("{other:?}"),
        }
        match command_for(OneShot::Land, 3, 0) {
            mav::MavMessage::COMMAND_LONG(c) => {
                assert_eq!(c.command, mav::MavCmd::MAV_CMD_NAV_LAND)
            }
            other => panic!("{other:?}"),
        }
        // Invalid payloads are ignored.
        assert_eq!(
            m.apply(&cmd(CommandKind::POSITION, &[f64::NAN, 0.0, 0.0, 0.0]), &v),
            Action::Keep
        );
        assert_eq!(m.apply(&cmd(CommandKind(99), &[]), &v), Action::Keep);
    }

    #[test]
    fn messages_carry_the_mask_and_frame() {
        let m = SetpointMapper::new(SpawnOffset::default(), 2.0);
        let sp = m.position([1.0, 2.0, 3.0], 0.0);
        match to_message(&sp, 7, 42) {
            mav::MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                assert_eq!(d.type_mask.bits(), 2552);
                assert_eq!(d.coordinate_frame, mav::MavFrame::MAV_FRAME_LOCAL_NED);
                assert_eq!((d.x, d.y, d.z, d.target_system), (2.0, 1.0, -3.0, 7));
            }
            other => panic!("{other:?}"),
        }
    }
}
