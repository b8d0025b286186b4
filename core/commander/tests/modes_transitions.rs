//! Flight modes: every transition of one drone's mode machine, the mission, and a whole
//! takeoff → algorithm → land flight through the loop with virtual drones.

#[path = "common/commander_support.rs"]
mod support;

use coflyers_abi::ArenaView;
use coflyers_commander::commander::Environment;
use coflyers_commander::config::{CommanderConfig, FallbackKind};
use coflyers_commander::control::api::{ControlApi, Drones, FlightCommand};
use coflyers_commander::modes::*;
use coflyers_commander::poses::PoseHealth;
use coflyers_commander::rt::RealtimePolicy;
use coflyers_wire::message::{CommandKind, DroneState};
use support::*;

const HOVER_FB: ModeSettings = ModeSettings {
    takeoff_height_m: 1.0,
    fallback: FallbackKind::Hover,
};
const LAND_FB: ModeSettings = ModeSettings {
    takeoff_height_m: 1.0,
    fallback: FallbackKind::Land,
};

fn st(z: f64, flying: bool) -> DroneState {
    DroneState {
        position_m: [1.0, 2.0, z],
        flags: if flying { DroneState::FLAG_FLYING } else { 0 },
        ..Default::default()
    }
}

fn sp(kind: CommandKind) -> Setpoint {
    Setpoint::of(kind)
}

#[test]
fn idle_sends_nothing_until_takeoff() {
    let mut m = DroneMode::new(Mode::Idle);
    let s = st(0.0, false);
    assert_eq!(
        m.update(&HOVER_FB, Some(&s), PoseHealth::Fresh, None),
        sp(CommandKind::NONE)
    );
    assert!(
        !m.apply(FlightCommand::Hover, Some(&s)),
        "idle drones do not hover"
    );
    assert!(!m.apply(FlightCommand::Land, Some(&s)));
    assert!(
        !m.apply(FlightCommand::Algorithm, Some(&s)),
        "not flying: no algorithm"
    );
    assert!(m.apply(FlightCommand::Takeoff, Some(&s)));
    assert_eq!(m.mode(), Mode::TakingOff);
    // An idle drone the bridge reports flying may be handed to the algorithm.
    let mut m = DroneMode::new(Mode::Idle);
    assert!(m.apply(FlightCommand::Algorithm, Some(&st(0.7, true))));
    assert_eq!(m.mode(), Mode::Algorithm);
}

#[test]
fn takeoff_climbs_to_height_then_hovers_latching_the_position() {
    let mut m = DroneMode::new(Mode::TakingOff);
    let out = m.update(&HOVER_FB, Some(&st(0.2, true)), PoseHealth::Fresh, None);
    assert_eq!(out.kind, CommandKind::TAKEOFF);
    assert_eq!(out.values[0], 1.0);
    assert_eq!(m.mode(), Mode::TakingOff);
    m.update(&HOVER_FB, Some(&st(0.85, true)), PoseHealth::Fresh, None);
    assert_eq!(m.mode(), Mode::TakingOff, "0.15 m short is not there yet");
    let out = m.update(&HOVER_FB, Some(&st(0.95, true)), PoseHealth::Fresh, None);
    assert_eq!(m.mode(), Mode::Hover);
    assert_eq!(out, sp(CommandKind::HOVER));
    assert_eq!(m.hover_position_m(), [1.0, 2.0, 0.95]);
    // Without a pose it keeps asking for the takeoff.
    let mut m = DroneMode::new(Mode::TakingOff);
    assert_eq!(
        m.update(&HOVER_FB, None, PoseHealth::NoPose, None).kind,
        CommandKind::TAKEOFF
    );
}

#[test]
fn algorithm_sends_the_plugin_command_and_falls_back_on_a_bad_pose() {
    let mut m = DroneMode::new(Mode::Hover);
    assert!(m.apply(FlightCommand::Algorithm, Some(&st(1.0, true))));
    let cmd = Setpoint {
        kind: CommandKind::VELOCITY_HORIZONTAL,
        values: [0.1, 0.2, 1.0, 0.0],
    };
    let s = st(1.0, true);
    assert_eq!(
        m.update(&HOVER_FB, Some(&s), PoseHealth::Fresh, Some(&cmd)),
        cmd
    );
    // No plugin command this tick (no pose yet): nothing is sent.
    assert_eq!(
        m.update(&HOVER_FB, None, PoseHealth::NoPose, None),
        sp(CommandKind::NONE)
    );
    for bad in [PoseHealth::Stale, PoseHealth::Lost] {
        let mut m = DroneMode::new(Mode::Algorithm);
        let out = m.update(&HOVER_FB, Some(&s), bad, Some(&cmd));
        assert_eq!(m.mode(), Mode::Fallback, "{bad:?}");
        assert_eq!(out, sp(CommandKind::HOVER));
        assert_eq!(m.hover_position_m(), s.position_m);
        // A fresh pose again does not resume the algorithm by itself.
        m.update(&HOVER_FB, Some(&s), PoseHealth::Fresh, Some(&cmd));
        assert_eq!(m.mode(), Mode::Fallback);
    }
    // A fault from the plugin.
    let mut m = DroneMode::new(Mode::Algorithm);
    assert!(m.fall_back(Some(&s)));
    assert_eq!(m.mode(), Mode::Fallback);
    assert!(
        !m.fall_back(Some(&s)),
        "only Algorithm / TakingOff fall back"
    );
}

#[test]
fn a_bridge_failsafe_takes_the_drone_from_the_algorithm_and_stays_after_it_clears() {
    let cmd = Setpoint {
        kind: CommandKind::VELOCITY_HORIZONTAL,
        values: [0.1, 0.2, 1.0, 0.0],
    };
    let mut held = st(1.0, true);
    held.flags |= DroneState::FLAG_FAILSAFE;
    for (from, settings, sends) in [
        (Mode::Algorithm, HOVER_FB, CommandKind::HOVER),
        (Mode::TakingOff, LAND_FB, CommandKind::LAND),
    ] {
        let mut m = DroneMode::new(from);
        let out = m.update(&settings, Some(&held), PoseHealth::Fresh, Some(&cmd));
        assert_eq!(m.mode(), Mode::Fallback, "from {from:?}");
        assert_eq!(out, sp(sends));
        // The failsafe clears: the drone stays in the fallback until an operator says otherwise.
        m.update(
            &settings,
            Some(&st(1.0, true)),
            PoseHealth::Fresh,
            Some(&cmd),
        );
        assert_eq!(m.mode(), Mode::Fallback);
        assert!(m.apply(FlightCommand::Algorithm, Some(&st(1.0, true))));
    }
    // Landing, Hover and Idle drones keep their mode (their commands do not fight the bridge).
    for mode in [Mode::Landing, Mode::Hover, Mode::Idle] {
        let mut m = DroneMode::new(mode);
        m.update(&HOVER_FB, Some(&held), PoseHealth::Fresh, None);
        assert_eq!(m.mode(), mode);
    }
}

#[test]
fn landing_ends_idle_when_the_bridge_says_landed_or_else_when_low() {
    // A bridge that reports its flight state is trusted, whatever the height estimate.
    let mut m = DroneMode::new(Mode::Algorithm);
    assert!(m.apply(FlightCommand::Land, Some(&st(1.0, true))));
    assert_eq!(
        m.update(&HOVER_FB, Some(&st(0.5, true)), PoseHealth::Fresh, None),
        sp(CommandKind::LAND)
    );
    m.update(&HOVER_FB, Some(&st(0.05, true)), PoseHealth::Fresh, None);
    assert_eq!(m.mode(), Mode::Landing, "the bridge still says flying");
    m.update(&HOVER_FB, Some(&st(0.3, false)), PoseHealth::Fresh, None);
    assert_eq!(m.mode(), Mode::Idle, "the bridge says landed");
    // One that never reports flying (the CoFlyers package) lands by height.
    let mut m = DroneMode::new(Mode::Algorithm);
    assert!(m.apply(FlightCommand::Land, Some(&st(1.0, false))));
    m.update(&HOVER_FB, Some(&st(0.3, false)), PoseHealth::Fresh, None);
    assert_eq!(m.mode(), Mode::Landing, "still too high");
    m.update(&HOVER_FB, Some(&st(0.05, false)), PoseHealth::Fresh, None);
    assert_eq!(m.mode(), Mode::Idle);
    // Landing is kept through a lost pose.
    let mut m = DroneMode::new(Mode::Landing);
    m.update(&HOVER_FB, Some(&st(0.5, true)), PoseHealth::Lost, None);
    assert_eq!(m.mode(), Mode::Landing);
}

#[test]
fn the_land_fallback_lands_then_idles() {
    let mut m = DroneMode::new(Mode::Algorithm);
    let out = m.update(&LAND_FB, Some(&st(1.0, true)), PoseHealth::Stale, None);
    assert_eq!((m.mode(), out), (Mode::Fallback, sp(CommandKind::LAND)));
    m.update(&LAND_FB, Some(&st(0.0, false)), PoseHealth::Stale, None);
    assert_eq!(m.mode(), Mode::Idle);
}

#[test]
fn emergency_is_terminal() {
    for from in [
        Mode::Idle,
        Mode::TakingOff,
        Mode::Hover,
        Mode::Algorithm,
        Mode::Landing,
        Mode::Fallback,
    ] {
        let mut m = DroneMode::new(from);
        assert!(m.apply(FlightCommand::Emergency, None));
        for c in [
            FlightCommand::Takeoff,
            FlightCommand::Algorithm,
            FlightCommand::Hover,
            FlightCommand::Land,
        ] {
            assert!(!m.apply(c, Some(&st(1.0, true))));
        }
        assert!(!m.fall_back(None));
        let out = m.update(&HOVER_FB, Some(&st(1.0, true)), PoseHealth::Lost, None);
        assert_eq!(
            (m.mode(), out),
            (Mode::Emergency, sp(CommandKind::EMERGENCY))
        );
    }
}

#[test]
fn hover_and_fallback_accept_the_operator() {
    let s = st(1.0, true);
    let mut m = DroneMode::new(Mode::Fallback);
    assert!(m.apply(FlightCommand::Hover, Some(&s)));
    assert_eq!(m.mode(), Mode::Hover);
    assert!(m.apply(FlightCommand::Land, Some(&s)));
    assert!(
        m.apply(FlightCommand::Takeoff, Some(&s)),
        "a landing drone may take off again"
    );
    let mut m = DroneMode::new(Mode::Fallback);
    assert!(m.apply(FlightCommand::Algorithm, Some(&s)));
    assert!(
        !m.apply(FlightCommand::Algorithm, Some(&s)),
        "no change, no report"
    );
    assert!(
        !m.apply(FlightCommand::Takeoff, Some(&s)),
        "an airborne drone does not take off"
    );
    assert_eq!(Mode::from_u32(Mode::Fallback as u32), Some(Mode::Fallback));
    assert_eq!(Mode::from_u32(7), None);
}

#[test]
fn a_mission_flight_through_the_loop_ends_on_the_ground() {
    let mut config = CommanderConfig {
        rate_hz: 50.0,
        takeoff_height_m: 1.0,
        ..Default::default()
    };
    config.realtime.policy = RealtimePolicy::Off;
    let ids: Vec<u32> = vec![2, 5, 7];
    let (mut c, bridges) = build(
        config,
        &[("virtual", ids.clone())],
        Environment::arena_only(ArenaView {
            min_m: [-20.0, -20.0, 0.0],
            max_m: [20.0, 20.0, 4.0],
            ..Default::default()
        }),
        "faulty", // never faults with kind 0: flies +x at `speed`, holding its height
        &params(&[("speed", 0.3)]),
        null_sink(),
    );
    // The built-in mission of `--mission-s 1`, run beside the loop as `coflyers fly` runs it.
    let control = c.control();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mission = coflyers_commander::mission::Mission::builtin(1.0, false, 30.0);
    let mut fleet = Fleet::line(&ids, 0.0);
    let mut clock = Clock::new(50.0);
    let mut seen = Vec::new();
    let report = std::thread::scope(|scope| {
        let runner = scope.spawn(|| {
            coflyers_commander::mission::MissionRunner::new(&control, None, &stop).run(&mission)
        });
        for _ in 0..20_000 {
            if runner.is_finished() {
                break;
            }
            fleet.advance(&bridges[0], 0.02);
            fleet.publish(&bridges[0], clock.unix_ns());
            c.tick(clock.next());
            let m = c.mode_of(5).unwrap();
            if seen.last() != Some(&m) {
                seen.push(m);
            }
            // The runner waits on loop time; give it the CPU between ticks.
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        stop.store(true, std::sync::atomic::Ordering::Release);
        runner.join().unwrap()
    });
    assert!(report.success(), "{}", report.summary());
    assert_eq!(report.landed, ids);
    // (Idle until the runner's takeoff reaches the loop, however soon that is.)
    let seen: Vec<Mode> = seen.into_iter().skip_while(|&m| m == Mode::Idle).collect();
    assert_eq!(
        seen,
        [
            Mode::TakingOff,
            Mode::Hover,
            Mode::Algorithm,
            Mode::Hover,
            Mode::Landing,
            Mode::Idle
        ],
        "the mission's sequence"
    );
    for s in &fleet.states {
        assert_eq!(s.position_m[2], 0.0);
        assert_eq!(s.flags & DroneState::FLAG_FLYING, 0);
    }
    assert!(
        fleet.states[0].position_m[0] > 0.1,
        "the algorithm moved them"
    );
}

#[test]
fn operator_commands_take_effect_at_the_next_tick() {
    let mut config = CommanderConfig::default();
    config.realtime.policy = RealtimePolicy::Off;
    let (mut c, bridges) = build(
        config,
        &[("a", vec![0, 1]), ("b", vec![4])],
        Environment::empty(),
        "template",
        &[],
        null_sink(),
    );
    let mut clock = Clock::new(100.0);
    c.tick(clock.next());
    assert_eq!(
        bridges[0].command(0).kind,
        CommandKind::NONE,
        "idle at start"
    );
    let control = c.control();
    let id = control
        .request_flight(FlightCommand::Takeoff, &Drones::Ids(vec![1, 4]))
        .unwrap();
    assert_eq!(c.mode_of(1), Some(Mode::Idle), "not before the next tick");
    c.tick(clock.next());
    assert_eq!(control.swap_handle().wait(id), Ok(0));
    assert_eq!(c.mode_of(0), Some(Mode::Idle));
    assert_eq!(c.mode_of(1), Some(Mode::TakingOff));
    assert_eq!(c.mode_of(4), Some(Mode::TakingOff));
    assert_eq!(bridges[1].command(4).kind, CommandKind::TAKEOFF);
    assert_eq!(bridges[1].command(4).values[0], 0.7);
    let e = control
        .flight(FlightCommand::Land, &Drones::Ids(vec![3]))
        .unwrap_err();
    assert!(e.contains("drone 3 is not flown"), "{e}");
    control
        .request_flight(FlightCommand::Emergency, &Drones::All)
        .unwrap();
    c.tick(clock.next());
    for id in [0, 1, 4] {
        assert_eq!(c.mode_of(id), Some(Mode::Emergency));
    }
    assert_eq!(bridges[0].command(0).kind, CommandKind::EMERGENCY);
}

/// The Python client (clients/python/coflyers_client.py, standard library only) drives a whole
/// flight of a real commander through its control socket: version check, takeoff, algorithm,
/// parameters, a swap, landing, status.
#[test]
fn a_python_script_flies_the_commander_through_the_control_socket() {
    let mut config = CommanderConfig {
        rate_hz: 50.0,
        takeoff_height_m: 1.0,
        ..Default::default()
    };
    config.realtime.policy = RealtimePolicy::Off;
    let ids: Vec<u32> = vec![0, 1, 2];
    let (mut c, bridges) = build(
        config,
        &[("virtual", ids.clone())],
        Environment::arena_only(ArenaView {
            min_m: [-20.0, -20.0, 0.0],
            max_m: [20.0, 20.0, 4.0],
            ..Default::default()
        }),
        "template",
        &[],
        null_sink(),
    );
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("ctl.sock");
    let server = coflyers_commander::control::ControlServer::bind(&socket, c.control()).unwrap();
    let clients = concat!(env!("CARGO_MANIFEST_DIR"), "/../../clients/python");
    let script = dir.path().join("fly.py");
    std::fs::write(
        &script,
        r#"
import json, sys
sys.path.insert(0, sys.argv[1])
from coflyers_client import Commander, CommanderError, PROTOCOL_VERSION
out = {}
with Commander(sys.argv[2]) as cf:
    out["version"] = cf.status()["protocol_version"]
    cf.takeoff()
    cf.wait_for_mode("hover", timeout_s=60)
    cf.algorithm([0, 2])
    # A flight command returns once the status shows it.
    out["modes_flying"] = cf.modes()
    cf.set_params({"v_flock": 0.4})
    try:
        cf.set_params({"no_such_param": 1.0})
    except CommanderError as e:
        out["refused"] = str(e)
    out["generation"] = cf.swap("vasarhelyi", {"v_flock": 0.3})
    out["plugin"] = cf.status()["plugin"]
    cf.land()
    s = cf.wait_for_mode("idle", timeout_s=60)
    out["landed"] = sorted(d["id"] for d in s["drones"] if d["mode"] == "idle")
print(json.dumps(out))
"#,
    )
    .unwrap();
    let mut py = std::process::Command::new(coflyers_testkit::python::stdlib_python())
        .arg(&script)
        .arg(clients)
        .arg(&socket)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut fleet = Fleet::line(&ids, 0.0);
    let mut clock = Clock::new(50.0);
    let control = c.control();
    let mut exited = None;
    for _ in 0..60_000 {
        if let Some(s) = py.try_wait().unwrap() {
            exited = Some(s);
            break;
        }
        fleet.advance(&bridges[0], 0.02);
        fleet.publish(&bridges[0], clock.unix_ns());
        c.tick(clock.next());
        control.pump();
        std::thread::sleep(std::time::Duration::from_micros(300));
    }
    let status = exited.unwrap_or_else(|| {
        let _ = py.kill();
        panic!("the script did not finish");
    });
    let out = py.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        status.success(),
        "script failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(r["version"], coflyers_commander::control::PROTOCOL_VERSION);
    assert_eq!(r["modes_flying"]["0"], "algorithm", "{r}");
    assert_eq!(r["modes_flying"]["1"], "hover", "{r}");
    assert_eq!(r["modes_flying"]["2"], "algorithm", "{r}");
    assert!(
        r["refused"].as_str().unwrap().contains("no_such_param"),
        "{r}"
    );
    assert_eq!(r["generation"], 2, "{r}");
    assert_eq!(r["plugin"], "vasarhelyi", "{r}");
    assert_eq!(r["landed"], serde_json::json!([0, 1, 2]), "{r}");
    assert_eq!(c.generation(), 2);
    assert!(ids.iter().all(|&d| c.mode_of(d) == Some(Mode::Idle)));
    drop(server);
}
