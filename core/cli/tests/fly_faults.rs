//! The commander's failure behaviour end to end, with real processes: hot-swap in flight
//! without a missed deadline, a panicking / NaN plugin (a real `dlopen`ed library) → fallback
//! and revert, a killed bridge → only its drones lost, forged / replayed / garbage datagrams
//! counted and never acted on, a SIGKILLed commander → the log still replays, and a whole
//! takeoff → algorithm → landing mission.

mod flight;

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use coflyers_commander::control::api::{Drones, FlightCommand, PluginRequest, Status};
use coflyers_commander::log::{FlightLogReader, Frame};
use flight::{Flight, Link, ports, repo};

fn replay_ok(f: &Flight) -> String {
    replay_ok_with(f, &[])
}

/// `coflyers replay LOG ARGS`, asserting 0 mismatches.
fn replay_ok_with(f: &Flight, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(repo())
        .arg("replay")
        .arg(&f.log)
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success() && stdout.contains(" 0 mismatches"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn flying(s: &Status) -> bool {
    flight::alive(s) == s.drones.len() && s.drones.iter().all(|d| d.mode == "algorithm")
}

/// `libfaulty.so`, built beside the test binaries by the workspace build.
fn faulty_library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let name = format!(
        "{}faulty{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    for cand in [dir.join(&name), dir.join("deps").join(&name)] {
        if cand.exists() {
            return cand;
        }
    }
    panic!(
        "{name} not found next to {} (build the workspace: cargo build -p faulty)",
        dir.display()
    );
}

#[test]
fn hot_swap_in_flight_misses_no_deadline_and_replays() {
    let mut f = Flight::new("swap", &[("v", "0-15", Link::Shm)]);
    f.start_bridge("v", &["--airborne"]);
    f.start_commander(&["--airborne", "--rate-hz", "50"]);
    f.wait_status("flying", Duration::from_secs(20), flying);
    let out = f.ctl(&["swap", "template"]);
    assert!(out.contains("generation 2"), "{out}");
    let s = f.wait_status("template flying", Duration::from_secs(10), |s| {
        s.plugin_generation == 2 && s.plugin.contains("template")
    });
    assert!(flying(&s), "{s:#?}");
    std::thread::sleep(Duration::from_secs(1));
    let out = f.ctl(&["swap", "vasarhelyi", "--set", "v_flock=0.3"]);
    assert!(out.contains("generation 3"), "{out}");
    f.wait_status("vasarhelyi again", Duration::from_secs(10), |s| {
        s.plugin_generation == 3 && s.plugin.contains("vasarhelyi") && flying(s)
    });
    std::thread::sleep(Duration::from_secs(1));
    let status = f.ctl(&["status"]);
    assert!(status.contains("generation 3"), "{status}");
    let report = f.shutdown();
    assert_eq!(report["overruns"], 0, "{report}");
    assert_eq!(report["missed_periods"], 0, "{report}");
    assert_eq!(report["faults"], 0, "{report}");
    // The swaps are in the log and replay reproduces every command across them.
    let (_, events) = FlightLogReader::read_events(&f.log).unwrap();
    let swaps = events
        .iter()
        .filter(|e| {
            matches!(
                e,
                coflyers_commander::log::event::LogEvent::PluginSwap { .. }
            )
        })
        .count();
    assert_eq!(swaps, 2, "{events:?}");
    replay_ok(&f);
}

fn fault_then_revert(kind: u32) {
    let mut f = Flight::new(&format!("fault{kind}"), &[("v", "0-15", Link::Shm)]);
    f.start_bridge("v", &["--airborne"]);
    f.start_commander(&["--airborne", "--rate-hz", "20"]);
    f.wait_status("flying", Duration::from_secs(20), flying);
    let mut client = f.client();
    let generation = client
        .swap(&PluginRequest {
            plugin: faulty_library().display().to_string(),
            params: vec![
                ("fault_after".into(), 20.0),
                ("fault_kind".into(), kind as f64),
            ],
            handover: false,
        })
        .unwrap();
    assert_eq!(generation, 2);
    let s = f.wait_status("fault and revert", Duration::from_secs(15), |s| {
        s.faults >= 1 && s.plugin_generation == 3
    });
    assert!(s.plugin.contains("vasarhelyi"), "reverted to {}", s.plugin);
    let fallback: Vec<u32> = s
        .drones
        .iter()
        .filter(|d| d.mode == "fallback")
        .map(|d| d.id)
        .collect();
    if kind == 2 {
        // NaN for agent 0 only: drone 0 hovers, the others fly on with the reverted plugin.
        assert_eq!(fallback, [0], "{s:#?}");
    } else {
        assert_eq!(fallback.len(), 16, "{s:#?}");
    }
    assert!(s.drones.iter().all(|d| !d.lost), "{s:#?}");
    // Hovering, not falling: the fallback drones hold their height.
    for d in s.drones.iter().filter(|d| d.mode == "fallback") {
        assert!(
            d.position_m[2] > 0.3,
            "drone {} at {:?}",
            d.id,
            d.position_m
        );
    }
    // The operator hands them back to the (reverted) algorithm.
    client
        .flight(FlightCommand::Algorithm, &Drones::All)
        .unwrap();
    f.wait_status("flying again", Duration::from_secs(10), flying);
    let report = f.shutdown();
    assert!(report["faults"].as_u64().unwrap() >= 1, "{report}");
    assert_eq!(report["reverts"], 1, "{report}");
    // Replay never loads the library the log names (issue 16 item 2): without it on the
    // command line replay refuses, naming the library and its recorded hash; with it, it
    // reproduces every command.
    let out = Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(repo())
        .arg("replay")
        .arg(&f.log)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("pass that file with --plugin"), "{err}");
    assert!(err.contains("sha256"), "{err}");
    let lib = faulty_library();
    replay_ok_with(&f, &["--plugin", lib.to_str().unwrap()]);
}

#[test]
fn a_panicking_plugin_falls_back_and_reverts() {
    fault_then_revert(1);
}

#[test]
fn a_nan_from_the_plugin_falls_back_that_drone_and_reverts() {
    fault_then_revert(2);
}

#[test]
fn a_killed_bridge_loses_only_its_drones_in_a_mixed_fleet() {
    // Drones 0-7 over iceoryx2, 8-15 over the original CoFlyers package: two transports in one
    // swarm, as a mixed real + virtual flight would be.
    let base = flight::coflyers_base(16);
    let mut f = Flight::new(
        "kill",
        &[("a", "0-7", Link::Shm), ("b", "8-15", Link::Coflyers(base))],
    );
    f.start_bridge("a", &["--airborne"]);
    f.start_bridge("b", &["--airborne"]);
    f.start_commander(&["--airborne", "--rate-hz", "20"]);
    f.wait_status("flying", Duration::from_secs(20), flying);
    f.bridges[1].kill9();
    let s = f.wait_status("fleet b lost", Duration::from_secs(10), |s| {
        s.drones.iter().filter(|d| d.id >= 8).all(|d| d.lost)
            && s.fleets
                .iter()
                .any(|fl| fl.name.ends_with("-b") && fl.peer == "lost")
    });
    let a: Vec<_> = s.drones.iter().filter(|d| d.id < 8).collect();
    assert!(a.iter().all(|d| !d.lost && d.mode == "algorithm"), "{s:#?}");
    assert!(
        s.fleets
            .iter()
            .any(|fl| fl.name.ends_with("-a") && fl.peer == "alive"),
        "{s:#?}"
    );
    // The others fly on: ticks continue, their poses stay fresh and keep moving.
    let before: Vec<[f64; 3]> = a.iter().map(|d| d.position_m).collect();
    let ticks = s.ticks;
    std::thread::sleep(Duration::from_secs(2));
    let s2 = f.wait_status("still flying", Duration::from_secs(5), |s2| {
        s2.ticks > ticks + 20
    });
    let a2: Vec<_> = s2.drones.iter().filter(|d| d.id < 8).collect();
    assert!(
        a2.iter()
            .all(|d| !d.lost && d.mode == "algorithm" && d.pose_age_s.unwrap() < 0.25)
    );
    let moved = a2
        .iter()
        .zip(&before)
        .filter(|(d, p)| (d.position_m[0] - p[0]).hypot(d.position_m[1] - p[1]) > 0.05)
        .count();
    assert!(moved >= 6, "only {moved} of 8 drones moved: {s2:#?}");
    let report = f.shutdown();
    assert_eq!(report["faults"], 0, "{report}");
}

/// A man in the middle between the commander and its UDP bridge: forwards every datagram and,
/// after every tenth from the bridge, also injects a replayed copy, a forged (bit-flipped) one,
/// a truncated one and 2000 bytes of garbage.
struct Relay {
    stop: Arc<AtomicBool>,
    injected: Arc<AtomicU64>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Relay {
    fn start(to_commander: UdpSocket, commander: u16, to_bridge: UdpSocket, bridge: u16) -> Relay {
        let stop = Arc::new(AtomicBool::new(false));
        let injected = Arc::new(AtomicU64::new(0));
        for s in [&to_commander, &to_bridge] {
            s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        }
        let c_addr = format!("127.0.0.1:{commander}");
        let b_addr = format!("127.0.0.1:{bridge}");
        let (c_in, b_in) = (
            to_commander.try_clone().unwrap(),
            to_bridge.try_clone().unwrap(),
        );
        let t1 = {
            let (stop, injected) = (stop.clone(), injected.clone());
            // bridge → commander
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                let mut n_seen = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    let Ok(n) = b_in.recv(&mut buf) else { continue };
                    let d = &buf[..n];
                    let _ = to_commander.send_to(d, &c_addr);
                    n_seen += 1;
                    if n_seen.is_multiple_of(10) {
                        let _ = to_commander.send_to(d, &c_addr);
                        let mut forged = d.to_vec();
                        let mid = forged.len() / 2;
                        forged[mid] ^= 0x40;
                        let _ = to_commander.send_to(&forged, &c_addr);
                        let _ = to_commander.send_to(&d[..d.len() / 3], &c_addr);
                        let garbage: Vec<u8> = (0..2000u32)
                            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                            .collect();
                        let _ = to_commander.send_to(&garbage, &c_addr);
                        injected.fetch_add(4, Ordering::Relaxed);
                    }
                }
            })
        };
        let t2 = {
            let stop = stop.clone();
            // commander → bridge
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while !stop.load(Ordering::Relaxed) {
                    let Ok(n) = c_in.recv(&mut buf) else { continue };
                    let _ = to_bridge.send_to(&buf[..n], &b_addr);
                }
            })
        };
        Relay {
            stop,
            injected,
            threads: vec![t1, t2],
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn forged_replayed_and_garbage_datagrams_are_counted_and_never_acted_on() {
    let (c_port, relay_c) = ports(5); // commander; relay side the commander talks to
    let (relay_b, b_port) = ports(6); // relay side the bridge talks to; bridge
    let mut f = Flight::new("mitm", &[("v", "0-15", Link::Udp(c_port, relay_c))]);
    let bridge_file = f.write_file(
        "bridge.toml",
        &format!(
            "[[fleet]]\nname = \"TAG-v\"\nbridge = \"sim\"\ndrones = \"0-15\"\nlink = \"udp\"\n\
             commander_addr = \"127.0.0.1:{relay_b}\"\nbridge_addr = \"127.0.0.1:{b_port}\"\n\
             key_file = \"test.key\"\n"
        ),
    );
    let to_commander = UdpSocket::bind(("127.0.0.1", relay_c)).unwrap();
    let to_bridge = UdpSocket::bind(("127.0.0.1", relay_b)).unwrap();
    let relay = Relay::start(to_commander, c_port, to_bridge, b_port);
    f.start_bridge_from(&bridge_file, "v", &["--airborne"]);
    f.start_commander(&["--airborne", "--rate-hz", "20"]);
    f.wait_status("flying through the relay", Duration::from_secs(20), flying);
    let s = f.wait_status("attacks counted", Duration::from_secs(20), |s| {
        let l = &s.fleets[0];
        l.replayed >= 10 && l.forged >= 10 && l.malformed >= 20
    });
    assert!(flying(&s), "{s:#?}");
    assert!(relay.injected.load(Ordering::Relaxed) >= 40);
    let report = f.shutdown();
    assert_eq!(report["faults"], 0, "{report}");
    drop(relay);
    // Never acted on: every pose the commander used is a genuine one, so the flight is smooth:
    // no observed position jumps more than a drone can fly in one tick.
    let (_, mut reader) = FlightLogReader::open(&f.log).unwrap();
    let mut last: Vec<Option<[f64; 3]>> = vec![None; 16];
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        for (i, r) in rec.drones().iter().enumerate() {
            let p = r.observation.position_m;
            assert!(p.iter().all(|x| x.is_finite()));
            if let Some(q) = last[i] {
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(d < 0.5, "tick {}: drone {i} jumped {d} m", rec.tick);
            }
            last[i] = Some(p);
        }
    }
}

#[test]
fn a_sigkilled_commander_leaves_a_log_that_replays() {
    let mut f = Flight::new("kill9", &[("v", "0-3", Link::Shm)]);
    f.start_bridge("v", &["--airborne"]);
    f.start_commander(&["--airborne", "--rate-hz", "50"]);
    f.wait_status("flying", Duration::from_secs(20), |s| {
        flying(s) && s.ticks >= 100
    });
    f.commander.as_mut().unwrap().kill9();
    let (_, mut reader) = FlightLogReader::open(&f.log).unwrap();
    while reader.next_frame().unwrap().is_some() {}
    assert!(
        reader.ticks_read() >= 100,
        "{} ticks readable",
        reader.ticks_read()
    );
    replay_ok(&f);
}

#[test]
fn a_mission_takes_off_flies_and_lands_over_udp() {
    let (c, b) = ports(8);
    let mut f = Flight::new("mission", &[("v", "0-15", Link::Udp(c, b))]);
    f.start_bridge("v", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "6"]);
    f.wait_status("algorithm after takeoff", Duration::from_secs(60), flying);
    // Unattended: the commander ends by itself, exit 0, once every drone has landed.
    let report = f.finish(Duration::from_secs(90));
    f.assert_landed();
    assert_eq!(report["faults"], 0, "{report}");
    // In the log: everyone was airborne under the algorithm, then on the ground.
    let (_, mut reader) = FlightLogReader::open(&f.log).unwrap();
    let (mut max_z, mut algo_ticks) = (0.0f64, 0);
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        for r in rec.drones() {
            max_z = max_z.max(r.observation.position_m[2]);
            if r.mode == 3 {
                algo_ticks += 1;
            }
        }
    }
    assert!(max_z > 0.5, "never took off: max z {max_z}");
    assert!(
        algo_ticks >= 16 * 100,
        "{algo_ticks} drone-ticks under the algorithm"
    );
}

/// A mission file (configs/mission_demo.toml: two groups take off to different heights, fly,
/// a parameter change, a plugin swap, landing group by group) flown by `coflyers fly --mission`:
/// the commander exits 0 by itself once every drone has landed, every step is a `mission`
/// event of the flight log, the groups flew at their heights, and the log replays.
#[test]
fn a_mission_file_flies_swaps_and_lands_then_the_commander_exits() {
    use coflyers_commander::log::event::LogEvent;
    let mission = repo().join("configs/mission_demo.toml");
    let mut f = Flight::new("mission-file", &[("v", "0-15", Link::Shm)]);
    f.start_bridge("v", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission", mission.to_str().unwrap()]);
    let report = f.finish(Duration::from_secs(120));
    assert_eq!(report["faults"], 0, "{report}");
    let (_, events) = FlightLogReader::read_events(&f.log).unwrap();
    let done: Vec<(u32, String)> = events
        .iter()
        .filter_map(|e| match e {
            LogEvent::Mission {
                step,
                action,
                status,
                ..
            } if status == "done" => Some((*step, action.clone())),
            _ => None,
        })
        .collect();
    let actions: Vec<&str> = done.iter().map(|(_, a)| a.as_str()).collect();
    assert_eq!(
        actions,
        [
            "takeoff",
            "takeoff",
            "wait",
            "fly",
            "set_params",
            "fly",
            "swap",
            "fly",
            "hover",
            "land",
            "land"
        ],
        "{events:#?}"
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e, LogEvent::PluginSwap { plugin, .. } if plugin == "template")),
        "the swap is logged"
    );
    // The back group took off to 1.5 m, the front group to 1.0 m.
    let (_, mut reader) = FlightLogReader::open(&f.log).unwrap();
    // (Hovering before its first algorithm tick, each drone is at its takeoff height.)
    let (mut max_z, mut flown) = ([0.0f64; 16], [false; 16]);
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        for r in rec.drones() {
            let i = r.observation.id as usize;
            flown[i] |= r.mode == 3;
            if r.mode == 2 && !flown[i] {
                max_z[i] = max_z[i].max(r.observation.position_m[2]);
            }
        }
    }
    assert!(
        max_z[..8].iter().all(|&z| (z - 1.0).abs() < 0.25),
        "{max_z:?}"
    );
    assert!(
        max_z[8..].iter().all(|&z| (z - 1.5).abs() < 0.25),
        "{max_z:?}"
    );
    replay_ok(&f);
}

/// A mission whose step fails (a swap to a plugin that does not exist) lands everyone and
/// makes the commander exit non-zero, naming the file, the line and the step.
#[test]
fn a_failing_mission_step_lands_everyone_and_exits_non_zero() {
    let mut f = Flight::new("mission-bad", &[("v", "0-3", Link::Shm)]);
    let mission = f.write_file(
        "bad.toml",
        "timeout_s = 30\n[[step]]\ndo = \"takeoff\"\n\n[[step]]\ndo = \"swap\"\nplugin = \"no_such_plugin\"\n",
    );
    f.scenario_set = vec!["--set".into(), "number=4".into()];
    f.start_bridge("v", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission", mission.to_str().unwrap()]);
    let c = f.commander.as_mut().unwrap();
    let status = c.wait(Duration::from_secs(90));
    assert!(!status.success(), "{}", c.log());
    let log = c.log();
    assert!(
        log.contains("bad.toml:5: step 2 (`swap`)") && log.contains("no_such_plugin"),
        "{log}"
    );
    assert!(log.contains("all 4 drones landed"), "{log}");
}
