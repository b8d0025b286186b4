//! The vehicle session against an independent MAVLink stack: tests/peers/px4_emulator.py on
//! pymavlink, over real UDP on loopback. The python comes from `tests/common/python.rs`
//! (`COFLYERS_PYTHON`, or one that has pymavlink, or a virtualenv made on first use).

mod common;

use std::io::Write;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::Duration;

use coflyers_bridge_px4::frames::SpawnOffset;
use coflyers_bridge_px4::vehicle::{Signing, Vehicle, VehicleConfig, VehicleError};
use coflyers_wire::clock::monotonic_ns;
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};
use common::python::python;

struct Emulator {
    child: Child,
    stdin: ChildStdin,
}

impl Emulator {
    /// Sends one line to the emulator's stdin ("stall 2.0").
    fn tell(&mut self, line: &str) {
        writeln!(self.stdin, "{line}").expect("write to the emulator");
        self.stdin.flush().expect("flush the emulator's stdin");
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Makes sure the emulator's python (and pymavlink) is there before a test starts timing.
fn require_pymavlink() {
    let _ = python();
}

fn spawn_emulator(port: u16, sysid: u8, extra: &[&str]) -> Emulator {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers/px4_emulator.py");
    let mut child = Command::new(python())
        .arg(script)
        .args(["--port", &port.to_string(), "--sysid", &sysid.to_string()])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn the emulator");
    let stdin = child.stdin.take().expect("emulator stdin");
    Emulator { child, stdin }
}

fn config(drone: u32, sysid: u8, spawn: [f64; 3]) -> VehicleConfig {
    let mut c = VehicleConfig::sitl(drone, 0);
    c.address = "udpin:127.0.0.1:0".into();
    c.target_system = sysid;
    c.spawn = SpawnOffset::new(spawn);
    c.ack_timeout_s = 0.5;
    c.ack_attempts = 3;
    c
}

fn cmd(drone: u32, kind: CommandKind, vals: &[f64]) -> DroneCommand {
    let mut c = DroneCommand {
        drone,
        kind,
        ..Default::default()
    };
    c.values[..vals.len()].copy_from_slice(vals);
    c
}

/// Streams `c` (as a commander at 50 Hz would) until `done(state)` or 20 s.
fn fly_until(
    v: &mut Vehicle,
    c: &DroneCommand,
    what: &str,
    mut done: impl FnMut(&DroneState) -> bool,
) -> DroneState {
    let t0 = monotonic_ns();
    let mut next_cmd = 0;
    loop {
        let now = monotonic_ns();
        if now >= next_cmd {
            v.apply(c, now);
            next_cmd = now + 20_000_000;
        }
        v.poll(now);
        if let Some(Err(e)) = v.take_outcome() {
            panic!("{what}: {e}");
        }
        let s = v.state();
        if done(&s) {
            return s;
        }
        assert!(
            now - t0 < 20_000_000_000,
            "{what}: not reached in 20 s; last state {s:?}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn one_vehicle_arms_takes_off_flies_to_a_position_and_lands() {
    require_pymavlink();
    let spawn = [-28.0, -4.84, 0.0];
    let mut v = Vehicle::open(config(3, 4, spawn), monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 4, &[]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    // Before any position: world = spawn, flags say on the ground.
    let s = fly_until(&mut v, &cmd(3, CommandKind::NONE, &[]), "first pose", |s| {
        s.flags & DroneState::FLAG_POSE_INVALID == 0
    });
    assert!((s.position_m[0] - spawn[0]).abs() < 1e-6 && (s.position_m[1] - spawn[1]).abs() < 1e-6);
    assert_eq!(s.flags & DroneState::FLAG_FLYING, 0);
    assert!((s.battery_frac - 0.87).abs() < 1e-9 || s.battery_frac.is_nan());

    // ARM: stream, OFFBOARD (accepted only after > 1 s of stream), arm.
    v.apply(&cmd(3, CommandKind::ARM, &[0.0]), monotonic_ns());
    v.wait_outcome_blocking(10.0).expect("engage");
    assert!(
        v.armed() && v.in_offboard(),
        "armed {} offboard {}",
        v.armed(),
        v.in_offboard()
    );
    assert_eq!(v.custom_mode(), 6 << 16);

    // TAKEOFF to 1.5 m at the current x, y.
    let s = fly_until(
        &mut v,
        &cmd(3, CommandKind::TAKEOFF, &[1.5]),
        "takeoff",
        |s| (s.position_m[2] - 1.5).abs() < 0.05 && s.flags & DroneState::FLAG_FLYING != 0,
    );
    assert!((s.position_m[0] - spawn[0]).abs() < 0.05, "{s:?}");

    // POSITION in the world frame: the spawn offset must be subtracted on the way out and
    // added back on the way in, so the emulator's integrated pose lands on the world target.
    let target = [-26.0, -3.84, 2.0];
    let s = fly_until(
        &mut v,
        &cmd(
            3,
            CommandKind::POSITION,
            &[target[0], target[1], target[2], 0.0],
        ),
        "position",
        |s| (0..3).all(|k| (s.position_m[k] - target[k]).abs() < 0.05),
    );
    // Yaw 0 (east) in ENU comes back as 0 after the NED round trip.
    assert!(s.attitude_rad[0].abs() < 0.05, "{s:?}");

    // LAND: MAV_CMD_NAV_LAND, acked; the emulator descends and disarms on the ground.
    v.apply(&cmd(3, CommandKind::LAND, &[0.0]), monotonic_ns());
    assert_eq!(v.wait_outcome_blocking(10.0).expect("land"), "land");
    let s = fly_until(
        &mut v,
        &cmd(3, CommandKind::LAND, &[0.0]),
        "touchdown",
        |s| s.position_m[2].abs() < 0.02 && s.flags & DroneState::FLAG_FLYING == 0,
    );
    assert!((s.position_m[0] - target[0]).abs() < 0.1 && (s.position_m[1] - target[1]).abs() < 0.1);
    let t0 = monotonic_ns();
    while v.armed() {
        v.poll(monotonic_ns());
        assert!(
            monotonic_ns() - t0 < 10_000_000_000,
            "still armed after landing"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_vehicle_that_never_acks_arming_is_named_in_the_error() {
    require_pymavlink();
    let mut v = Vehicle::open(config(7, 8, [0.0; 3]), monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 8, &["--never-ack-arm"]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    let e = v.engage_blocking(15.0).expect_err("arming must fail");
    match &e {
        VehicleError::NoAck {
            drone,
            sysid,
            what,
            attempts,
            ..
        } => {
            assert_eq!((*drone, *sysid, *what, *attempts), (7, 8, "arming", 3));
        }
        other => panic!("wrong error: {other}"),
    }
    let text = e.to_string();
    assert!(
        text.contains("vehicle 7") && text.contains("arming"),
        "{text}"
    );
    // OFFBOARD itself was accepted before the arming attempt.
    assert!(v.in_offboard() && !v.armed());
    // The commander is told the vehicle is not available to the swarm.
    v.poll(monotonic_ns());
    let f = v.state().flags;
    assert!(
        f & DroneState::FLAG_LOST != 0 && f & DroneState::FLAG_FAILSAFE != 0,
        "flags {f:#x}"
    );
}

#[test]
fn offboard_without_a_stream_is_rejected_with_px4s_reason() {
    require_pymavlink();
    let mut c = config(2, 3, [0.0; 3]);
    // Ask for OFFBOARD immediately: no proof-of-life stream yet.
    c.prestream_s = 0.0;
    let mut v = Vehicle::open(c, monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 3, &[]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    let e = v
        .engage_blocking(10.0)
        .expect_err("offboard must be refused");
    match &e {
        VehicleError::Rejected {
            drone,
            what,
            reason,
            ..
        } => {
            assert_eq!((*drone, *what), (2, "offboard"));
            assert!(reason.contains("no setpoint stream"), "{reason}");
        }
        other => panic!("wrong error: {other}"),
    }
    assert!(!v.in_offboard() && !v.armed());
    // With the stream running for more than 1 s the same request succeeds.
    std::thread::sleep(Duration::from_millis(1));
    let t0 = monotonic_ns();
    while monotonic_ns() - t0 < 1_300_000_000 {
        v.poll(monotonic_ns());
        std::thread::sleep(Duration::from_millis(2));
    }
    v.engage_blocking(10.0).expect("engage after streaming");
    assert!(v.in_offboard() && v.armed());
}

#[test]
fn a_silent_vehicle_is_reported_lost() {
    require_pymavlink();
    let mut c = config(5, 6, [0.0; 3]);
    c.heartbeat_timeout_s = 1.5;
    let mut v = Vehicle::open(c, monotonic_ns()).expect("open");
    let emu = spawn_emulator(v.local_port(), 6, &[]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    let t0 = monotonic_ns();
    while v.state().flags & DroneState::FLAG_POSE_INVALID != 0 {
        v.poll(monotonic_ns());
        assert!(monotonic_ns() - t0 < 10_000_000_000, "no pose");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(v.state().flags & DroneState::FLAG_LOST, 0);
    drop(emu);
    let t0 = monotonic_ns();
    while v.state().flags & DroneState::FLAG_LOST == 0 {
        v.poll(monotonic_ns());
        assert!(monotonic_ns() - t0 < 10_000_000_000, "never lost");
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = std::io::stdout().flush();
}

#[test]
fn the_runtimes_silence_hold_then_land_hold_in_the_air_and_land() {
    require_pymavlink();
    let mut v = Vehicle::open(config(1, 2, [5.0, 5.0, 0.0]), monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 2, &[]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    v.engage_blocking(10.0).expect("engage");
    fly_until(
        &mut v,
        &cmd(1, CommandKind::TAKEOFF, &[1.0]),
        "takeoff",
        |s| (s.position_m[2] - 1.0).abs() < 0.05 && s.flags & DroneState::FLAG_FLYING != 0,
    );
    // The commander goes silent: the runtime's watchdog holds (the vehicle stays up), then lands.
    v.hold(monotonic_ns());
    let t0 = monotonic_ns();
    while monotonic_ns() - t0 < 1_000_000_000 {
        v.poll(monotonic_ns());
        std::thread::sleep(Duration::from_millis(2));
    }
    let s = v.state();
    assert!(
        s.position_m[2] > 0.9 && s.flags & DroneState::FLAG_FLYING != 0,
        "{s:?}"
    );
    v.land(monotonic_ns());
    loop {
        let now = monotonic_ns();
        v.poll(now);
        let s = v.state();
        if s.position_m[2].abs() < 0.02 && s.flags & DroneState::FLAG_FLYING == 0 {
            break;
        }
        assert!(now - t0 < 30_000_000_000, "no landing: {s:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(matches!(v.take_outcome(), Some(Ok("land")) | None));
}

#[test]
fn a_chunked_arm_rejection_reason_that_follows_the_ack_is_reported_whole() {
    require_pymavlink();
    let reason = "Arming denied: Resolve system health failures first";
    let mut v = Vehicle::open(config(4, 5, [0.0; 3]), monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 5, &["--deny-arm", reason]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    let e = v.engage_blocking(15.0).expect_err("arming must be denied");
    match &e {
        VehicleError::Rejected {
            what, reason: got, ..
        } => {
            assert_eq!(*what, "arming");
            assert_eq!(got, reason);
        }
        other => panic!("wrong error: {other}"),
    }
}

#[test]
fn a_vehicle_whose_data_stopped_is_not_flying_and_is_named_once() {
    require_pymavlink();
    let mut v = Vehicle::open(config(3, 4, [0.0; 3]), monotonic_ns()).expect("open");
    let mut emu = spawn_emulator(v.local_port(), 4, &[]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    v.engage_blocking(10.0).expect("engage");
    fly_until(
        &mut v,
        &cmd(3, CommandKind::TAKEOFF, &[1.0]),
        "takeoff",
        |s| s.flags & DroneState::FLAG_FLYING != 0 && s.position_m[2] > 0.5,
    );
    while v.take_note().is_some() {}
    // The vehicle's position stream stops (heartbeats go on).
    emu.tell("mute-position 30");
    let t0 = monotonic_ns();
    let s = loop {
        let now = monotonic_ns();
        v.poll(now);
        let s = v.state_at(now);
        if s.flags & DroneState::FLAG_FLYING == 0 {
            break s;
        }
        assert!(now - t0 < 10_000_000_000, "still flying: {s:?}");
        std::thread::sleep(Duration::from_millis(2));
    };
    assert_ne!(s.flags & DroneState::FLAG_POSE_INVALID, 0, "{s:?}");
    let notes: Vec<_> = std::iter::from_fn(|| v.take_note()).collect();
    assert!(
        notes
            .iter()
            .any(|n| n.to_string().contains("no position data")),
        "{notes:?}"
    );
    v.poll(monotonic_ns());
    assert!(v.take_note().is_none(), "said once");
}

#[test]
fn no_heartbeat_ever_and_a_foreign_sysid_are_each_said_once() {
    require_pymavlink();
    let mut c = config(2, 9, [0.0; 3]);
    c.heartbeat_timeout_s = 0.5;
    let mut v = Vehicle::open(c, monotonic_ns()).expect("open");
    // The vehicle on the port is system 3, not the configured 9.
    let _emu = spawn_emulator(v.local_port(), 3, &[]);
    let t0 = monotonic_ns();
    let mut notes = Vec::new();
    while monotonic_ns() - t0 < 3_000_000_000 {
        v.poll(monotonic_ns());
        notes.extend(std::iter::from_fn(|| v.take_note()));
        std::thread::sleep(Duration::from_millis(5));
    }
    let text: Vec<String> = notes.iter().map(|n| n.to_string()).collect();
    assert_eq!(
        text.iter().filter(|t| t.contains("system id 3")).count(),
        1,
        "{text:?}"
    );
    assert_eq!(
        text.iter().filter(|t| t.contains("no heartbeat")).count(),
        1,
        "{text:?}"
    );
    assert_ne!(v.state().flags & DroneState::FLAG_LOST, 0);
}

/// Streams `c` for `seconds` (as a commander at 50 Hz), returning every state seen and the
/// outcomes taken.
fn fly_for(
    v: &mut Vehicle,
    c: &DroneCommand,
    seconds: f64,
) -> (Vec<DroneState>, Vec<Result<&'static str, VehicleError>>) {
    let t_end = monotonic_ns() + (seconds * 1e9) as u64;
    let mut next_cmd = 0;
    let mut states = Vec::new();
    let mut outcomes = Vec::new();
    while monotonic_ns() < t_end {
        let now = monotonic_ns();
        if now >= next_cmd {
            v.apply(c, now);
            next_cmd = now + 20_000_000;
        }
        v.poll(now);
        if let Some(o) = v.take_outcome() {
            outcomes.push(o);
        }
        states.push(v.state());
        std::thread::sleep(Duration::from_millis(2));
    }
    (states, outcomes)
}

#[test]
fn acceleration_is_measured_from_the_vehicle_velocity_stream() {
    require_pymavlink();
    let mut v = Vehicle::open(config(4, 5, [1.0, 2.0, 0.0]), monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 5, &[]);
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    v.engage_blocking(10.0).expect("engage");
    let takeoff = cmd(4, CommandKind::TAKEOFF, &[1.0]);
    fly_until(&mut v, &takeoff, "takeoff", |s| {
        (s.position_m[2] - 1.0).abs() < 0.05 && s.flags & DroneState::FLAG_FLYING != 0
    });
    // Settled in hover: no acceleration.
    let (states, _) = fly_for(&mut v, &takeoff, 1.5);
    let a = states.last().unwrap().acceleration_mps2;
    assert!(a.iter().all(|x| x.abs() < 0.1), "hover acceleration {a:?}");
    // A constant 0.5 m/s² east (emulator-integrated) comes back as 0.5 m/s² east, in ENU.
    let (states, outcomes) = fly_for(
        &mut v,
        &cmd(4, CommandKind::ACCELERATION, &[0.5, 0.0, 0.0, 0.0]),
        1.5,
    );
    assert!(outcomes.iter().all(|o| o.is_ok()), "{outcomes:?}");
    let a = states.last().unwrap().acceleration_mps2;
    assert!(
        (a[0] - 0.5).abs() < 0.1 && a[1].abs() < 0.1 && a[2].abs() < 0.1,
        "measured {a:?}, commanded [0.5, 0, 0]"
    );
    assert!(states.last().unwrap().velocity_mps[0] > 0.4);
}

#[test]
fn a_stalled_stream_leaves_offboard_and_is_not_re_engaged_without_a_new_command() {
    require_pymavlink();
    let mut v = Vehicle::open(config(6, 7, [0.0; 3]), monotonic_ns()).expect("open");
    let mut emu = spawn_emulator(
        v.local_port(),
        7,
        &["--obl-act", "hold", "--of-loss-s", "1.0"],
    );
    v.wait_heartbeat_blocking(10.0).expect("heartbeat");
    // The commander's takeoff mode: TAKEOFF on every tick, which engages once.
    let takeoff = cmd(6, CommandKind::TAKEOFF, &[1.0]);
    let s = fly_until(&mut v, &takeoff, "takeoff", |s| {
        (s.position_m[2] - 1.0).abs() < 0.05 && s.flags & DroneState::FLAG_FLYING != 0
    });
    assert!(v.in_offboard() && v.armed());
    assert_eq!(s.flags & DroneState::FLAG_FAILSAFE, 0);
    // PX4 sees no setpoint for 2 s (> COM_OF_LOSS_T): it leaves OFFBOARD for AUTO.LOITER.
    emu.tell("stall 2.0");
    let (states, outcomes) = fly_for(&mut v, &takeoff, 2.5);
    assert!(
        states
            .iter()
            .any(|s| s.flags & DroneState::FLAG_FAILSAFE != 0),
        "never reported in failsafe"
    );
    let left: Vec<_> = outcomes.iter().filter_map(|o| o.as_ref().err()).collect();
    assert_eq!(left.len(), 1, "{outcomes:?}");
    assert!(
        matches!(
            left[0],
            VehicleError::LeftOffboard {
                drone: 6,
                sysid: 7,
                mode: "AUTO.LOITER"
            }
        ),
        "{}",
        left[0]
    );
    assert!(left[0].to_string().contains("vehicle 6"), "{}", left[0]);
    // The stream is back and TAKEOFF goes on for longer than the takeoff retry interval: the
    // bridge must not put the vehicle back into OFFBOARD by itself.
    let held = v.state().position_m;
    let (states, outcomes) = fly_for(&mut v, &takeoff, 6.0);
    assert!(outcomes.is_empty(), "{outcomes:?}");
    assert!(!v.in_offboard(), "re-engaged OFFBOARD silently");
    assert_eq!(v.custom_mode(), (4 << 16) | (3 << 24), "not in AUTO.LOITER");
    assert!(
        states
            .iter()
            .all(|s| s.flags & DroneState::FLAG_FAILSAFE != 0)
    );
    let p = v.state().position_m;
    assert!(
        (0..3).all(|k| (p[k] - held[k]).abs() < 0.05),
        "moved from {held:?} to {p:?}"
    );
    // A new TAKEOFF (a change of command, i.e. an operator decision) engages again.
    fly_for(&mut v, &cmd(6, CommandKind::HOVER, &[]), 0.2);
    let (_, outcomes) = fly_for(&mut v, &takeoff, 3.0);
    assert!(
        matches!(outcomes.as_slice(), [Ok("engage")]),
        "{outcomes:?}"
    );
    assert!(v.in_offboard() && v.armed());
    assert_eq!(v.state().flags & DroneState::FLAG_FAILSAFE, 0);
}

fn signing(hex: &str) -> Option<Signing> {
    Some(Signing {
        key: Signing::parse_hex_key(hex).expect("64 hex digits"),
        link_id: 0,
        allow_unsigned: false,
    })
}

#[test]
fn signed_links_fly_and_unsigned_or_wrongly_signed_peers_are_refused() {
    require_pymavlink();
    let key = "2b7e151628aed2a6abf7158809cf4f3c2b7e151628aed2a6abf7158809cf4f3c";
    // Both ends sign with the same key (pymavlink's MAVLink 2 signing on the vehicle side):
    // heartbeat, telemetry, OFFBOARD and arming all go through.
    let mut c = config(11, 12, [0.0; 3]);
    c.signing = signing(key);
    let mut v = Vehicle::open(c, monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 12, &["--signing-key", key]);
    v.wait_heartbeat_blocking(10.0).expect("signed heartbeat");
    v.engage_blocking(10.0).expect("signed engage");
    assert!(v.armed() && v.in_offboard());

    // A bridge with another key hears nothing: every signed message fails the check.
    let mut c = config(13, 14, [0.0; 3]);
    c.signing = signing(&"11".repeat(32));
    let mut v = Vehicle::open(c, monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 14, &["--signing-key", key]);
    match v.wait_heartbeat_blocking(4.0) {
        Err(VehicleError::NoHeartbeat { drone: 13, .. }) => {}
        other => panic!("a wrongly keyed link must hear no heartbeat: {other:?}"),
    }

    // An unsigned bridge hears the vehicle but cannot command it: the vehicle drops our
    // unsigned DO_SET_MODE, so OFFBOARD is never acknowledged.
    let mut v = Vehicle::open(config(15, 16, [0.0; 3]), monotonic_ns()).expect("open");
    let _emu = spawn_emulator(v.local_port(), 16, &["--signing-key", key]);
    v.wait_heartbeat_blocking(10.0)
        .expect("the vehicle's signed heartbeat");
    match v.engage_blocking(15.0) {
        Err(VehicleError::NoAck {
            drone: 15,
            what: "offboard",
            ..
        }) => {}
        other => panic!("an unsigned engage must not be acknowledged: {other:?}"),
    }
    assert!(!v.in_offboard() && !v.armed());
}
