//! Sessions against the emulator over real UDP sockets: connection, TOC cache, parameters,
//! state from log blocks, setpoints, the high-level commander, extpos and emergency stop.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use coflyers_bridge_crazyflie::commands;
use coflyers_bridge_crazyflie::session::{Phase, Session, SessionConfig, SessionError};
use coflyers_bridge_crazyflie::transport::UdpTransport;
use serde_json::json;

use crate::common::emu::{Emulator, vec3};

const LIMIT: Duration = Duration::from_secs(10);

fn session(addr: SocketAddr, cfg: SessionConfig) -> Session<UdpTransport> {
    Session::new(
        UdpTransport::open(addr).expect("socket"),
        cfg,
        Instant::now(),
    )
}

/// Polls until the session is ready or failed (at most LIMIT).
fn connect(s: &mut Session<UdpTransport>) -> Phase {
    let end = Instant::now() + LIMIT;
    loop {
        let p = s.poll(Instant::now());
        if matches!(p, Phase::Ready | Phase::Failed) || Instant::now() > end {
            return p;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Polls the session (keeping its state fresh) while `f` is false, at most LIMIT.
fn pump_until(
    s: &mut Session<UdpTransport>,
    mut f: impl FnMut(&mut Session<UdpTransport>) -> bool,
) {
    let end = Instant::now() + LIMIT;
    while !f(s) && Instant::now() < end {
        s.poll(Instant::now());
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn config(cache: &std::path::Path) -> SessionConfig {
    SessionConfig {
        cache_dir: Some(cache.to_path_buf()),
        params: vec![
            ("stabilizer.estimator".into(), 2.0),
            ("stabilizer.controller".into(), 2.0),
            ("locSrv.extPosStdDev".into(), 0.005),
        ],
        ..SessionConfig::default()
    }
}

#[test]
fn connects_writes_params_caches_tocs_and_streams_state() {
    let emu = Emulator::start(1, &["--start=0.5,-0.25,0,0"]);
    let cache = tempfile::tempdir().unwrap();
    let mut s = session(emu.cfs[0], config(cache.path()));
    assert_eq!(connect(&mut s), Phase::Ready, "{:?}", s.error());
    assert_eq!(s.protocol(), 12);
    let (log, param) = s.tocs();
    let (log, param) = (log.unwrap().clone(), param.unwrap().clone());
    assert!(
        log.find("stateEstimate.vz").is_some() && param.find("stabilizer.controller").is_some()
    );
    assert_eq!(
        s.counters().toc_fetched as usize,
        log.items.len() + param.items.len()
    );
    assert_eq!(s.counters().toc_cached, 0);
    assert_eq!(
        std::fs::read_dir(cache.path()).unwrap().count(),
        2,
        "both TOCs cached"
    );

    let st = emu.status(0);
    assert_eq!(
        (
            st["params"]["stabilizer.estimator"].as_u64(),
            st["params"]["stabilizer.controller"].as_u64()
        ),
        (Some(2), Some(2))
    );
    assert!((st["params"]["locSrv.extPosStdDev"].as_f64().unwrap() - 0.005).abs() < 1e-7);
    assert_eq!(st["blocks"], 2);

    pump_until(&mut s, |s| {
        s.state().pose_updates >= 3 && s.state().status_updates >= 3
    });
    let state = *s.state();
    assert!(
        state.pose_updates >= 3 && state.status_updates >= 3,
        "{state:?}"
    );
    assert_eq!(state.pos_m, [0.5, -0.25, 0.0]);
    assert!((state.vbat_v - 4.1).abs() < 1e-6, "{state:?}");
    assert_eq!(state.supervisor & 0x8, 0x8, "can fly");

    // A second session to the same firmware takes both TOCs from the cache.
    let mut again = session(emu.cfs[0], config(cache.path()));
    assert_eq!(connect(&mut again), Phase::Ready, "{:?}", again.error());
    assert_eq!(
        (again.counters().toc_cached, again.counters().toc_fetched),
        (2, 0)
    );
    assert_eq!(again.tocs().0.unwrap(), &log);
}

#[test]
fn setpoints_and_the_high_level_commander_move_the_drone() {
    let emu = Emulator::start(1, &[]);
    let cache = tempfile::tempdir().unwrap();
    let mut s = session(emu.cfs[0], config(cache.path()));
    assert_eq!(connect(&mut s), Phase::Ready, "{:?}", s.error());

    s.send(&commands::takeoff(0.6, 1.0)).unwrap();
    let st = emu.wait_for(0, LIMIT, |st| {
        (vec3(&st["pos"])[2] - 0.6).abs() < 0.03 && vec3(&st["vel"])[2].abs() < 0.05
    });
    assert!(
        (vec3(&st["pos"])[2] - 0.6).abs() < 0.05 && st["mode"] == "hl",
        "{st}"
    );
    s.send(&commands::go_to([0.5, 0.5, 0.8], 0.0, 1.0)).unwrap();
    let st = emu.wait_for(0, LIMIT, |st| {
        (vec3(&st["pos"])[0] - 0.5).abs() < 0.03 && vec3(&st["vel"])[0].abs() < 0.05
    });
    assert!(
        (vec3(&st["pos"])[1] - 0.5).abs() < 0.05 && (vec3(&st["pos"])[2] - 0.8).abs() < 0.05,
        "{st}"
    );
    pump_until(&mut s, |s| (s.state().pos_m[0] - 0.5).abs() < 0.05);
    assert!(
        (s.state().pos_m[0] - 0.5).abs() < 0.05,
        "the logged estimate follows: {:?}",
        s.state()
    );

    // Low-level setpoints take over from the high-level commander.
    let target = [0.0f32, 0.5, 0.4];
    let end = Instant::now() + LIMIT;
    let mut st = emu.status(0);
    while Instant::now() < end
        && !(near(vec3(&st["pos"]), target, 0.03)
            && vec3(&st["vel"]).iter().all(|v| v.abs() < 0.05))
    {
        s.send(&commands::position(target, 0.0)).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        st = emu.status(0);
    }
    assert!(
        near(vec3(&st["pos"]), target, 0.05) && st["last"] == "position",
        "{st}"
    );

    let x0 = vec3(&st["pos"])[1];
    for _ in 0..40 {
        s.send(&commands::velocity_world([0.0, -0.5, 0.0], 0.0))
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = emu.status(0);
    assert!(
        vec3(&st["pos"])[1] < x0 - 0.2 && (vec3(&st["vel"])[1] + 0.5).abs() < 0.05,
        "{st}"
    );

    // extpos sets the estimate
    let truth = vec3(&st["pos"]);
    s.send(&commands::extpos([
        truth[0] as f32 + 1.0,
        truth[1] as f32,
        truth[2] as f32,
    ]))
    .unwrap();
    s.send(&commands::velocity_world([0.0, 0.0, 0.0], 0.0))
        .unwrap();
    let st = emu.wait_for(0, LIMIT, |st| st["counts"]["extpos"] == 1);
    assert!(
        (vec3(&st["est"])[0] - vec3(&st["pos"])[0] - 1.0).abs() < 1e-3,
        "{st}"
    );
    s.send(&commands::extpose([0.0, 0.0, 0.4], [0.0, 0.0, 0.0, 1.0]))
        .unwrap();
    let st = emu.wait_for(0, LIMIT, |st| st["counts"]["extpos"] == 2);
    assert!(near(vec3(&st["est"]), [0.0, 0.0, 0.4], 0.02), "{st}");

    // emergency stop in the same call: motors off, locked
    s.send(&commands::emergency_stop(s.protocol())).unwrap();
    let st = emu.wait_for(0, LIMIT, |st| st["locked"] == true);
    assert!(st["locked"] == true && st["motors"] == false, "{st}");
    pump_until(&mut s, |s| s.state().supervisor & 0x40 != 0);
    assert_ne!(
        s.state().supervisor & 0x40,
        0,
        "the locked bit reaches the state"
    );
}

fn near(a: [f64; 3], b: [f32; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y as f64).abs() <= tol)
}

#[test]
fn bad_parameters_and_absent_crazyflies_fail_with_the_reason() {
    let emu = Emulator::start(1, &[]);
    let cfg = SessionConfig {
        params: vec![("stabilizer.nosuch".into(), 1.0)],
        ..SessionConfig::default()
    };
    let mut s = session(emu.cfs[0], cfg);
    assert_eq!(connect(&mut s), Phase::Failed);
    let msg = s.error().unwrap().to_string();
    assert!(
        msg.contains("stabilizer.nosuch") && msg.contains("not in the Crazyflie's param TOC"),
        "{msg}"
    );

    let cfg = SessionConfig {
        params: vec![("firmware.revision0".into(), 1.0)],
        ..SessionConfig::default()
    };
    let mut s = session(emu.cfs[0], cfg);
    assert_eq!(connect(&mut s), Phase::Failed);
    assert!(
        matches!(
            s.error(),
            Some(SessionError::Param {
                reason: "read-only",
                ..
            })
        ),
        "{:?}",
        s.error()
    );

    let cfg = SessionConfig {
        params: vec![("stabilizer.estimator".into(), 300.0)],
        ..SessionConfig::default()
    };
    let mut s = session(emu.cfs[0], cfg);
    assert_eq!(connect(&mut s), Phase::Failed);
    assert!(
        s.error().unwrap().to_string().contains("does not fit"),
        "{:?}",
        s.error()
    );

    // Nobody at this address: the phase that got no answer is named.
    let dead = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg = SessionConfig {
        phase_timeout: Duration::from_millis(300),
        ..SessionConfig::default()
    };
    let mut s = session(dead.local_addr().unwrap(), cfg);
    assert_eq!(connect(&mut s), Phase::Failed);
    let msg = s.error().unwrap().to_string();
    assert!(
        msg.contains("no answer while asking for the protocol version"),
        "{msg}"
    );
}

#[test]
fn garbage_truncated_and_foreign_datagrams_are_dropped_and_counted() {
    let emu = Emulator::start(1, &[]);
    let mut s = session(emu.cfs[0], SessionConfig::default());
    assert_eq!(connect(&mut s), Phase::Ready, "{:?}", s.error());
    pump_until(&mut s, |s| s.state().pose_updates >= 1);
    let before = *s.counters();
    let pos = s.state().pos_m;
    let cf = emu.cfs[0].to_string();
    // empty, too long, a truncated log packet, a log packet of the wrong size, a garbled TOC item
    for hex in ["", &"ab".repeat(40), "5e01", "5e010000000000", "5c020000"] {
        emu.op(json!({"op": "raw", "cf": cf, "hex": hex}));
    }
    let foreign = UdpSocket::bind("127.0.0.1:0").unwrap();
    let local = s.link().local_addr().unwrap();
    foreign
        .send_to(&[0x5E, 1, 0, 0, 0], ("127.0.0.1", local.port()))
        .unwrap();
    pump_until(&mut s, |s| {
        let c = s.counters();
        c.garbage >= before.garbage + 2
            && c.foreign > before.foreign
            && c.bad_log > before.bad_log
            && c.malformed > before.malformed
    });
    let c = s.counters();
    assert_eq!(c.garbage - before.garbage, 2, "{c:?}");
    assert_eq!(c.foreign - before.foreign, 1, "{c:?}");
    assert!(
        c.malformed - before.malformed >= 1 && c.bad_log - before.bad_log >= 1,
        "{c:?}"
    );
    assert_eq!(s.phase(), Phase::Ready);
    assert_eq!(s.state().pos_m, pos, "nothing garbled reached the state");
}
