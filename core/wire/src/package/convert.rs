//! Mapping between our records ([`DroneCommand`], [`DroneState`]) and CoFlyers packages, with
//! the per-link unit options the original bridges need (spec §1.4, §7.7).
//!
//! * Command ids are the [`CommandKind`] numbers (0..=10). [`CommandKind::EMERGENCY`] has no
//!   CoFlyers id: it goes out as LAND with height 0, the closest the original bridges can do
//!   (none of them can stop the motors from a package).
//! * Angles: [`AngleUnit`] applies to the absolute angles only (STATE_12 yaw, roll, pitch and
//!   the POSITION yaw). Rates and attitude payloads go through unchanged: the original bridges
//!   read them in device units (Tello rc sticks, Crazyflie raw), spec §7.7.
//! * Stamps: the original timestamp has no defined unit (§1.3), so a received record is stamped
//!   with the receive time, and we send epoch seconds as the Linux original does.

use super::codec::{Component, MAX_FLOATS, MessageType, Package};
use crate::message::{CommandKind, DroneCommand, DroneState};

/// Unit of the absolute angles a peer uses on the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngleUnit {
    /// PX4 and Crazyswarm bridges.
    #[default]
    Radians,
    /// The Tello bridge.
    Degrees,
}

impl AngleUnit {
    /// Wire value to radians.
    pub fn to_rad(self, wire: f64) -> f64 {
        match self {
            Self::Radians => wire,
            Self::Degrees => wire.to_radians(),
        }
    }

    /// Radians to the wire value.
    pub fn from_rad(self, rad: f64) -> f64 {
        match self {
            Self::Radians => rad,
            Self::Degrees => rad.to_degrees(),
        }
    }
}

/// Unit of the BATTERY package's single float.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BatteryUnit {
    /// Already a fraction 0..1.
    Fraction,
    /// Percent 0..100 (the Tello bridge).
    #[default]
    Percent,
    /// Volts, mapped linearly from `empty_v` (0) to `full_v` (1) (the PX4 bridge).
    Volts {
        /// Voltage of an empty pack, V.
        empty_v: f64,
        /// Voltage of a full pack, V.
        full_v: f64,
    },
    /// The value means nothing (Crazyswarm's constant 1.0): battery stays unknown (NaN), and
    /// no BATTERY package is sent.
    Ignore,
}

impl BatteryUnit {
    /// The unit's name, for errors.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fraction => "fraction",
            Self::Percent => "percent",
            Self::Volts { .. } => "volts",
            Self::Ignore => "ignored",
        }
    }

    /// Wire value to a fraction (NaN for [`BatteryUnit::Ignore`]), or `None` if it cannot be
    /// a battery reading: a fraction or percentage outside 0..=100 %, a voltage more than
    /// half the empty–full span outside it (within that a voltage is clamped: a charged pack
    /// reads above "full", a loaded one below "empty").
    pub fn to_frac(self, wire: f64) -> Option<f64> {
        let frac = match self {
            Self::Fraction => wire,
            Self::Percent => wire / 100.0,
            Self::Volts { empty_v, full_v } => {
                let span = full_v - empty_v;
                if span.abs() < f64::EPSILON {
                    return Some(f64::NAN);
                }
                let frac = (wire - empty_v) / span;
                return (-0.5..=1.5).contains(&frac).then(|| frac.clamp(0.0, 1.0));
            }
            Self::Ignore => return Some(f64::NAN),
        };
        (0.0..=1.0).contains(&frac).then_some(frac)
    }

    /// A fraction to the wire value, or `None` if nothing should be sent (unknown battery or
    /// [`BatteryUnit::Ignore`]).
    pub fn from_frac(self, frac: f64) -> Option<f64> {
        if !frac.is_finite() {
            return None;
        }
        match self {
            Self::Fraction => Some(frac),
            Self::Percent => Some(frac * 100.0),
            Self::Volts { empty_v, full_v } => Some(empty_v + frac * (full_v - empty_v)),
            Self::Ignore => None,
        }
    }
}

/// Unit options of one CoFlyers link.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Units {
    /// Unit of absolute angles on the wire.
    pub angles: AngleUnit,
    /// Unit of the battery value on the wire.
    pub battery: BatteryUnit,
}

/// Why a record cannot become a package or a package a record.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ConvertError {
    #[error("drone {drone}: command kind {kind} has no CoFlyers message")]
    UnknownKind { drone: u32, kind: u32 },
    #[error("drone {drone}: command {kind} value {index} is not finite as f32")]
    NonFiniteCommand {
        drone: u32,
        kind: &'static str,
        index: usize,
    },
    #[error("drone {drone}: state field {index} is not finite as f32")]
    NonFiniteState { drone: u32, index: usize },
    #[error("drone {drone} does not fit the u8 system id")]
    DroneIdTooLarge { drone: u32 },
    #[error("battery value {value} ({unit}) cannot be a battery reading")]
    BatteryOutOfRange { value: f64, unit: &'static str },
    #[error("{ty} is not a {expected} package")]
    WrongType {
        ty: &'static str,
        expected: &'static str,
    },
}

/// Epoch seconds for the package timestamp, from UNIX nanoseconds.
pub fn epoch_seconds(unix_ns: u64) -> f64 {
    (unix_ns / 1_000_000_000) as f64 + (unix_ns % 1_000_000_000) as f64 * 1e-9
}

fn system_id(drone: u32) -> Result<u8, ConvertError> {
    u8::try_from(drone).map_err(|_| ConvertError::DroneIdTooLarge { drone })
}

/// A command as a COMMAND package: message id = kind, payload = the catalogue's n floats;
/// EMERGENCY becomes LAND with height 0. The system id is the drone id.
pub fn command_to_package(
    command: &DroneCommand,
    units: &Units,
    seq: u8,
    timestamp: f64,
) -> Result<Package, ConvertError> {
    let drone = command.drone;
    let sys = system_id(drone)?;
    let (ty, n) = if command.kind == CommandKind::EMERGENCY {
        (MessageType::LAND, 0)
    } else {
        let ty = u8::try_from(command.kind.0)
            .ok()
            .and_then(|id| MessageType::new(Component::Command, id))
            .ok_or(ConvertError::UnknownKind {
                drone,
                kind: command.kind.0,
            })?;
        (ty, ty.float_count())
    };
    let mut values = [0.0f32; MAX_FLOATS];
    for (index, (slot, &v)) in values.iter_mut().zip(&command.values[..n]).enumerate() {
        let v = if ty == MessageType::POSITION && index == 3 {
            units.angles.from_rad(v)
        } else {
            v
        };
        let f = v as f32;
        if !f.is_finite() {
            return Err(ConvertError::NonFiniteCommand {
                drone,
                kind: command.kind.name(),
                index,
            });
        }
        *slot = f;
    }
    let mut package = Package {
        seq,
        system_id: sys,
        component: Component::Command,
        message_id: ty.id(),
        payload: values,
        len: ty.float_count() as u8,
        timestamp,
    };
    // EMERGENCY: LAND to height 0 (payload already zero).
    package.payload[ty.float_count()..].fill(0.0);
    Ok(package)
}

/// A COMMAND package as a command for `drone`, stamped `now_ns` (tick 0: the package carries
/// no tick).
pub fn package_to_command(
    package: &Package,
    drone: u32,
    units: &Units,
    now_ns: u64,
) -> Result<DroneCommand, ConvertError> {
    let ty = package
        .message_type()
        .filter(|t| t.component() == Component::Command)
        .ok_or(ConvertError::WrongType {
            ty: package.message_type().map_or("UNKNOWN", |t| t.name()),
            expected: "COMMAND",
        })?;
    let mut command = DroneCommand {
        drone,
        kind: CommandKind(ty.id() as u32),
        tick: 0,
        stamp_ns: now_ns,
        values: [0.0; 16],
    };
    for (index, (slot, &v)) in command.values.iter_mut().zip(package.values()).enumerate() {
        let v = v as f64;
        *slot = if ty == MessageType::POSITION && index == 3 {
            units.angles.to_rad(v)
        } else {
            v
        };
    }
    Ok(command)
}

/// A STATE_12 package as the state of `drone`, stamped `now_ns` (receive time), flags 0,
/// battery unknown (NaN; the link merges the newest BATTERY in).
pub fn state12_to_state(
    package: &Package,
    drone: u32,
    units: &Units,
    now_ns: u64,
) -> Result<DroneState, ConvertError> {
    if package.message_type() != Some(MessageType::STATE_12) {
        return Err(ConvertError::WrongType {
            ty: package.message_type().map_or("UNKNOWN", |t| t.name()),
            expected: "STATE_12",
        });
    }
    let v = |i: usize| package.payload[i] as f64;
    let a = |i: usize| units.angles.to_rad(v(i));
    Ok(DroneState {
        drone,
        flags: 0,
        stamp_ns: now_ns,
        position_m: [v(0), v(1), v(2)],
        velocity_mps: [v(3), v(4), v(5)],
        acceleration_mps2: [v(6), v(7), v(8)],
        attitude_rad: [a(9), a(10), a(11)],
        battery_frac: f64::NAN,
    })
}

/// A BATTERY package's value as a fraction (NaN if the link ignores battery).
pub fn battery_to_frac(package: &Package, units: &Units) -> Result<f64, ConvertError> {
    if package.message_type() != Some(MessageType::BATTERY) {
        return Err(ConvertError::WrongType {
            ty: package.message_type().map_or("UNKNOWN", |t| t.name()),
            expected: "BATTERY",
        });
    }
    let value = package.payload[0] as f64;
    units
        .battery
        .to_frac(value)
        .ok_or(ConvertError::BatteryOutOfRange {
            value,
            unit: units.battery.name(),
        })
}

/// A state as a STATE_12 package (system id = drone id).
pub fn state_to_state12(
    state: &DroneState,
    units: &Units,
    seq: u8,
    timestamp: f64,
) -> Result<Package, ConvertError> {
    let sys = system_id(state.drone)?;
    let mut payload = [0.0f32; MAX_FLOATS];
    let fields = state
        .position_m
        .iter()
        .chain(&state.velocity_mps)
        .chain(&state.acceleration_mps2)
        .copied()
        .chain(state.attitude_rad.iter().map(|&r| units.angles.from_rad(r)));
    for (index, (slot, v)) in payload.iter_mut().zip(fields).enumerate() {
        let f = v as f32;
        if !f.is_finite() {
            return Err(ConvertError::NonFiniteState {
                drone: state.drone,
                index,
            });
        }
        *slot = f;
    }
    Ok(Package {
        seq,
        system_id: sys,
        component: Component::State,
        message_id: MessageType::STATE_12.id(),
        payload,
        len: 12,
        timestamp,
    })
}

/// A state's battery as a BATTERY package, or `None` when there is nothing to send (battery
/// unknown, or the link ignores battery).
pub fn state_to_battery(
    state: &DroneState,
    units: &Units,
    seq: u8,
    timestamp: f64,
) -> Result<Option<Package>, ConvertError> {
    let sys = system_id(state.drone)?;
    let Some(wire) = units.battery.from_frac(state.battery_frac) else {
        return Ok(None);
    };
    let f = wire as f32;
    if !f.is_finite() {
        return Ok(None);
    }
    let mut payload = [0.0f32; MAX_FLOATS];
    payload[0] = f;
    Ok(Some(Package {
        seq,
        system_id: sys,
        component: Component::State,
        message_id: MessageType::BATTERY.id(),
        payload,
        len: 1,
        timestamp,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::package::codec::{decode, encode};

    fn cmd(kind: CommandKind, values: &[f64]) -> DroneCommand {
        let mut c = DroneCommand {
            drone: 3,
            kind,
            tick: 9,
            stamp_ns: 1,
            values: [0.0; 16],
        };
        c.values[..values.len()].copy_from_slice(values);
        c
    }

    #[test]
    fn every_kind_maps_to_its_id_and_length() {
        let units = Units::default();
        for k in 0..=10u32 {
            let c = cmd(CommandKind(k), &[0.5; 16]);
            let p = command_to_package(&c, &units, 4, 1.0).unwrap();
            assert_eq!(p.message_id as u32, k);
            assert_eq!(p.system_id, 3);
            assert_eq!(Some(p.len as usize), CommandKind(k).payload_len());
            let back = package_to_command(&p, 3, &units, 77).unwrap();
            assert_eq!(back.kind, CommandKind(k));
            assert_eq!(back.stamp_ns, 77);
            assert_eq!(&back.values[..p.len as usize], &c.values[..p.len as usize]);
            assert!(back.values[p.len as usize..].iter().all(|&v| v == 0.0));
        }
        let takeoff =
            command_to_package(&cmd(CommandKind::TAKEOFF, &[0.7]), &units, 0, 0.0).unwrap();
        let mut out = [0u8; 80];
        assert_eq!(encode(&takeoff, &mut out), Ok(20));
    }

    #[test]
    fn emergency_is_land_to_zero() {
        let p = command_to_package(
            &cmd(CommandKind::EMERGENCY, &[5.0, 6.0]),
            &Units::default(),
            0,
            0.0,
        )
        .unwrap();
        assert_eq!(p.message_type(), Some(MessageType::LAND));
        assert_eq!(p.values(), &[0.0]);
    }

    #[test]
    fn rejects_unknown_and_non_finite_commands() {
        let u = Units::default();
        assert!(matches!(
            command_to_package(&cmd(CommandKind(12), &[]), &u, 0, 0.0),
            Err(ConvertError::UnknownKind { drone: 3, kind: 12 })
        ));
        assert!(matches!(
            command_to_package(&cmd(CommandKind::POSITION, &[0.0, f64::NAN]), &u, 0, 0.0),
            Err(ConvertError::NonFiniteCommand { index: 1, .. })
        ));
        // Finite as f64, infinite as f32.
        assert!(command_to_package(&cmd(CommandKind::TAKEOFF, &[1e300]), &u, 0, 0.0).is_err());
        let mut c = cmd(CommandKind::HOVER, &[]);
        c.drone = 256;
        assert!(matches!(
            command_to_package(&c, &u, 0, 0.0),
            Err(ConvertError::DroneIdTooLarge { drone: 256 })
        ));
    }

    #[test]
    fn degrees_apply_to_state_angles_and_position_yaw() {
        let units = Units {
            angles: AngleUnit::Degrees,
            battery: BatteryUnit::Percent,
        };
        let values: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let mut p = Package::new(MessageType::STATE_12, 0, 1, &values, 0.0).unwrap();
        p.payload[9] = 90.0;
        let s = state12_to_state(&p, 1, &units, 5).unwrap();
        assert_eq!(s.position_m, [0.0, 1.0, 2.0]);
        assert_eq!(s.acceleration_mps2, [6.0, 7.0, 8.0]);
        assert!((s.attitude_rad[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(s.stamp_ns, 5);
        assert!(s.battery_frac.is_nan());

        let c = cmd(
            CommandKind::POSITION,
            &[1.0, 2.0, 3.0, std::f64::consts::PI],
        );
        let p = command_to_package(&c, &units, 0, 0.0).unwrap();
        assert!((p.payload[3] - 180.0).abs() < 1e-4);
        let c = cmd(CommandKind::VELOCITY, &[1.0, 2.0, 3.0, 0.5]);
        let p = command_to_package(&c, &units, 0, 0.0).unwrap();
        assert_eq!(p.payload[3], 0.5);
    }

    #[test]
    fn state_round_trip_and_battery_units() {
        let units = Units {
            angles: AngleUnit::Radians,
            battery: BatteryUnit::Volts {
                empty_v: 14.0,
                full_v: 16.8,
            },
        };
        let s = DroneState {
            drone: 2,
            flags: 0,
            stamp_ns: 0,
            position_m: [1.0, 2.0, 3.0],
            velocity_mps: [0.5, 0.25, -0.5],
            acceleration_mps2: [0.0, 0.0, 9.75],
            attitude_rad: [0.5, -0.25, 0.125],
            battery_frac: 0.5,
        };
        let p = state_to_state12(&s, &units, 1, 2.0).unwrap();
        let mut out = [0u8; 80];
        let n = encode(&p, &mut out).unwrap();
        let back = state12_to_state(&decode(&out[..n]).unwrap(), 2, &units, 0).unwrap();
        assert_eq!(back.position_m, s.position_m);
        assert_eq!(back.attitude_rad, s.attitude_rad);
        let b = state_to_battery(&s, &units, 1, 2.0).unwrap().unwrap();
        assert!((b.payload[0] - 15.4).abs() < 1e-5);
        assert!((battery_to_frac(&b, &units).unwrap() - 0.5).abs() < 1e-6);

        let percent = Units::default();
        let b = Package::new(MessageType::BATTERY, 0, 0, &[87.0], 0.0).unwrap();
        assert_eq!(battery_to_frac(&b, &percent).unwrap(), 0.87);
        // Issue 16 item 12: 150 %, −50 % and 1e30 % used to be clamped; they are refused.
        for bad in [150.0, -50.0, 1e30] {
            let b = Package::new(MessageType::BATTERY, 0, 0, &[bad], 0.0).unwrap();
            let e = battery_to_frac(&b, &percent).expect_err("out of range");
            assert!(matches!(e, ConvertError::BatteryOutOfRange { .. }), "{e}");
        }
        let b = Package::new(MessageType::BATTERY, 0, 0, &[100.0], 0.0).unwrap();
        assert_eq!(battery_to_frac(&b, &percent).unwrap(), 1.0);
        // A voltage a little above full is clamped, an impossible one refused.
        let b = Package::new(MessageType::BATTERY, 0, 0, &[16.9], 0.0).unwrap();
        assert_eq!(battery_to_frac(&b, &units).unwrap(), 1.0);
        let b = Package::new(MessageType::BATTERY, 0, 0, &[1e30], 0.0).unwrap();
        assert!(battery_to_frac(&b, &units).is_err());
        let ignore = Units {
            battery: BatteryUnit::Ignore,
            ..Units::default()
        };
        assert!(battery_to_frac(&b, &ignore).unwrap().is_nan());
        assert_eq!(state_to_battery(&s, &ignore, 0, 0.0).unwrap(), None);
        let unknown = DroneState {
            battery_frac: f64::NAN,
            ..s
        };
        assert_eq!(state_to_battery(&unknown, &percent, 0, 0.0).unwrap(), None);
        assert!(state12_to_state(&b, 0, &percent, 0).is_err());
    }

    #[test]
    fn epoch_seconds_from_ns() {
        assert_eq!(epoch_seconds(1_700_000_000_250_000_000), 1_700_000_000.25);
    }
}
