//! Four PX4-like vehicles (the pymavlink emulator of bridges/px4/tests/peers) flown by the
//! commander through `coflyers bridge px4`: takeoff, Vásárhelyi flocking, landing — checked on
//! the positions the emulators integrated, as the commander logged them. Then the failures:
//! a vehicle that drops out mid-flight, one whose setpoint stream stalls (PX4's offboard-loss
//! failsafe), one that never acks arming. Those three read their ports, system ids and spawn
//! grid from the fleet file's `[fleet.bridge_options]`.

mod flight;

#[path = "../../../bridges/px4/tests/common/python.rs"]
mod python;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use coflyers_commander::log::{FlightLogReader, Frame};
use flight::{Flight, Proc, repo};

/// A child killed on drop.
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port_run(n: u16) -> u16 {
    'outer: for _ in 0..200 {
        let first = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let p = first.local_addr().unwrap().port();
        if p > u16::MAX - n {
            continue;
        }
        for k in 1..n {
            if std::net::UdpSocket::bind(("127.0.0.1", p + k)).is_err() {
                continue 'outer;
            }
        }
        return p;
    }
    panic!("no {n} consecutive free UDP ports");
}

#[test]
fn four_px4_vehicles_take_off_flock_and_land() {
    let py = python::python();
    let mut f = Flight::new("px4", &[]);
    let fleet = f.write_file(
        "px4.toml",
        "[commander]\nname = \"TAG\"\n\n[[fleet]]\nname = \"TAG-px4\"\nbridge = \"px4\"\nlink = \"iceoryx2\"\ndrones = \"0-3\"\n",
    );
    f.fleet_file = fleet.clone();
    let base = free_port_run(4);
    let script = repo().join("bridges/px4/tests/peers/px4_emulator.py");
    let _emulators: Vec<Killed> = (0..4u16)
        .map(|i| {
            Killed(
                Command::new(&py)
                    .arg(&script)
                    .args(["--port", &(base + i).to_string()])
                    .args(["--sysid", &(1 + i).to_string()])
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .spawn()
                    .unwrap(),
            )
        })
        .collect();
    let bridge_args: Vec<String> = vec![
        "bridge".into(),
        "px4".into(),
        fleet.display().to_string(),
        "--fleet".into(),
        f.fleet_name("px4"),
        "--base-port".into(),
        base.to_string(),
        "--coflyers-grid".into(),
        "--quiet".into(),
    ];
    let bridge = Proc::spawn_args("bridge-px4", f.dir.path(), &bridge_args);
    f.bridges.push(bridge);
    // The spawn grid lies outside the default arena: fly without walls.
    f.start_commander(&[
        "--set",
        "map.activate=false",
        "--rate-hz",
        "10",
        "--mission-s",
        "8",
    ]);
    f.wait_status("flocking after takeoff", Duration::from_secs(60), |s| {
        s.drones.len() == 4 && s.drones.iter().all(|d| d.mode == "algorithm" && !d.lost)
    });
    // The mission ends the commander (exit 0) once every vehicle has landed.
    let report = f.finish(Duration::from_secs(90));
    f.assert_landed();
    assert_eq!(report["faults"], 0, "{report}");

    // What the emulators integrated, as the commander saw it: up, moving under the algorithm,
    // down, and each vehicle where the spawn grid put it at the start.
    let (_, mut reader) = FlightLogReader::open(&f.log).unwrap();
    let mut first: Vec<Option<[f64; 3]>> = vec![None; 4];
    let mut algo: Vec<Vec<[f64; 3]>> = vec![Vec::new(); 4];
    let mut max_z = [0.0f64; 4];
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        for (k, r) in rec.drones().iter().enumerate() {
            let p = r.observation.position_m;
            // The mission takes off once every vehicle has a valid pose: the first taking-off
            // row holds the vehicle's spawn position.
            if r.mode == 1 && first[k].is_none() {
                first[k] = Some(p);
            }
            max_z[k] = max_z[k].max(p[2]);
            if r.mode == 3 {
                algo[k].push(p);
            }
        }
    }
    for k in 0..4 {
        let p0 = first[k].expect("a pose");
        let grid = [(k % 4) as f64 * 2.42 - 28.0, -2.0 * 2.42];
        assert!(
            (p0[0] - grid[0]).abs() < 0.05 && (p0[1] - grid[1]).abs() < 0.05,
            "vehicle {k} started at {p0:?}, spawn grid {grid:?}"
        );
        assert!(max_z[k] > 0.5, "vehicle {k} never climbed: {}", max_z[k]);
        let path = &algo[k];
        assert!(
            path.len() >= 50,
            "vehicle {k}: {} ticks under the algorithm",
            path.len()
        );
        let (a, b) = (path[0], path[path.len() - 1]);
        let moved = (b[0] - a[0]).hypot(b[1] - a[1]);
        assert!(moved > 0.3, "vehicle {k} moved {moved} m while flocking");
    }
}

/// An emulator with its stdin (for "stall S") and its stdout in a file.
struct Vehicle {
    proc: Killed,
    stdout: PathBuf,
}

impl Vehicle {
    fn tell(&mut self, line: &str) {
        let stdin = self.proc.0.stdin.as_mut().expect("emulator stdin");
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
    }

    fn output(&self) -> String {
        std::fs::read_to_string(&self.stdout).unwrap_or_default()
    }
}

/// A flight of four emulated PX4 vehicles (drones 0-3, sysids 1-4 on `base..base+4`, CoFlyers
/// spawn grid) behind one `coflyers bridge px4`, all set in `[fleet.bridge_options]`;
/// `extra(i)` gives vehicle i's extra emulator arguments. The commander flies a mission.
fn px4_flight(
    test: &str,
    mission_s: &str,
    extra: &dyn Fn(u16) -> Vec<&'static str>,
) -> (Flight, Vec<Vehicle>) {
    let py = python::python();
    let mut f = Flight::new(test, &[]);
    let base = free_port_run(4);
    let fleet = f.write_file(
        "px4.toml",
        &format!(
            "[commander]\nname = \"TAG\"\n\n[[fleet]]\nname = \"TAG-px4\"\nbridge = \"px4\"\nlink = \"iceoryx2\"\ndrones = \"0-3\"\n\
             [fleet.bridge_options]\nbase_port = {base}\nsysid_base = 1\nspawn_grid = \"coflyers\"\nsilence_land_s = 5.0\n"
        ),
    );
    f.fleet_file = fleet.clone();
    let script = repo().join("bridges/px4/tests/peers/px4_emulator.py");
    let vehicles: Vec<Vehicle> = (0..4u16)
        .map(|i| {
            let stdout = f.dir.path().join(format!("emulator-{i}.stdout"));
            let child = Command::new(&py)
                .arg(&script)
                .args(["--port", &(base + i).to_string()])
                .args(["--sysid", &(1 + i).to_string()])
                .args(extra(i))
                .stdin(Stdio::piped())
                .stdout(std::fs::File::create(&stdout).unwrap())
                .spawn()
                .unwrap();
            Vehicle {
                proc: Killed(child),
                stdout,
            }
        })
        .collect();
    let bridge_args: Vec<String> = vec![
        "bridge".into(),
        "px4".into(),
        fleet.display().to_string(),
        "--fleet".into(),
        f.fleet_name("px4"),
        "--quiet".into(),
    ];
    let bridge = Proc::spawn_args("bridge-px4", f.dir.path(), &bridge_args);
    f.bridges.push(bridge);
    f.start_commander(&[
        "--set",
        "map.activate=false",
        "--rate-hz",
        "10",
        "--mission-s",
        mission_s,
    ]);
    (f, vehicles)
}

/// Polls `ok` (on a file's text) until it holds, at most 30 s.
fn wait_text(what: &str, path: &dyn Fn() -> String, ok: impl Fn(&str) -> bool) -> String {
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        let t = path();
        if ok(&t) {
            return t;
        }
        assert!(Instant::now() < end, "timed out waiting for {what}:\n{t}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Per drone, the logged (mode, position) rows of the flight log.
fn logged_rows(log: &Path) -> Vec<Vec<(u32, [f64; 3])>> {
    let (_, mut reader) = FlightLogReader::open(log).unwrap();
    let mut rows = vec![Vec::new(); 4];
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        for (k, r) in rec.drones().iter().enumerate().take(4) {
            rows[k].push((r.mode, r.observation.position_m));
        }
    }
    rows
}

fn others_landed(s: &coflyers_commander::control::api::Status, except: u32) -> bool {
    s.drones
        .iter()
        .filter(|d| d.id != except)
        .all(|d| d.mode == "idle" && d.position_m[2] < 0.15 && !d.lost)
}

#[test]
fn a_px4_vehicle_that_drops_out_mid_flight_is_lost_and_the_others_fly_on_and_land() {
    let (mut f, mut vehicles) = px4_flight("px4drop", "12", &|_| vec![]);
    f.wait_status("flocking after takeoff", Duration::from_secs(60), |s| {
        s.drones.len() == 4 && s.drones.iter().all(|d| d.mode == "algorithm" && !d.lost)
    });
    // Vehicle 2 (sysid 3) dies in the air: its emulator is killed.
    vehicles[2].proc.0.kill().unwrap();
    let _ = vehicles[2].proc.0.wait();
    let s = f.wait_status(
        "drone 2 lost, the others flocking",
        Duration::from_secs(30),
        |s| {
            s.drones.iter().any(|d| d.id == 2 && d.lost)
                && s.drones
                    .iter()
                    .filter(|d| d.id != 2)
                    .all(|d| d.mode == "algorithm" && !d.lost)
        },
    );
    assert_ne!(s.drones[2].mode, "algorithm", "{s:#?}");
    f.wait_status("the others landed", Duration::from_secs(60), |s| {
        others_landed(s, 2)
    });
    let s = f.wait_status("drone 2 still lost", Duration::from_secs(5), |s| {
        s.drones[2].lost
    });
    assert!(
        s.drones.iter().filter(|d| d.id != 2).all(|d| !d.lost),
        "{s:#?}"
    );
    // The mission cannot land drone 2: stopped now, the commander exits non-zero naming it.
    let _ = f.client().shutdown();
    let c = f.commander.as_mut().unwrap();
    let status = c.wait(Duration::from_secs(60));
    assert!(!status.success(), "{}", c.log());
    assert!(c.log().contains("not landed: 2 ("), "{}", c.log());
    // The others flew under the algorithm after the loss; drone 2 was left out of it.
    let rows = logged_rows(&f.log);
    let lost_at = rows[2]
        .iter()
        .rposition(|r| r.0 == 3)
        .expect("drone 2 flocked");
    for k in [0usize, 1, 3] {
        let after: Vec<_> = rows[k][lost_at..].iter().filter(|r| r.0 == 3).collect();
        assert!(
            after.len() >= 30,
            "drone {k}: {} algorithm ticks after the loss",
            after.len()
        );
        let (a, b) = (after[0].1, after[after.len() - 1].1);
        assert!(
            (b[0] - a[0]).hypot(b[1] - a[1]) > 0.1,
            "drone {k} stopped flocking"
        );
    }
}

#[test]
fn a_px4_vehicle_whose_setpoint_stream_stalls_holds_in_failsafe_and_is_not_re_engaged() {
    let (mut f, mut vehicles) = px4_flight("px4stall", "10", &|i| {
        if i == 1 {
            vec!["--obl-act", "hold", "--of-loss-s", "1.0"]
        } else {
            vec![]
        }
    });
    f.wait_status("flocking after takeoff", Duration::from_secs(60), |s| {
        s.drones.len() == 4 && s.drones.iter().all(|d| d.mode == "algorithm" && !d.lost)
    });
    // PX4 instance 1 sees no setpoint for 2.5 s (> COM_OF_LOSS_T = 1 s): AUTO.LOITER.
    vehicles[1].tell("stall 2.5");
    wait_text(
        "the emulator's offboard loss",
        &|| vehicles[1].output(),
        |t| t.contains("offboard lost -> AUTO.LOITER"),
    );
    let bridge_log = wait_text("the bridge's report", &|| f.bridges[0].log(), |t| {
        t.contains("vehicle 1 (sysid 2): left OFFBOARD for AUTO.LOITER")
    });
    assert!(bridge_log.contains("reported in failsafe"), "{bridge_log}");
    // The commander's status shows the bridge's flag, for that vehicle only, and the commander
    // took that vehicle from the algorithm into its fallback (it does not fight PX4's hold).
    let s = f.wait_status(
        "vehicle 1 in failsafe and fallback",
        Duration::from_secs(10),
        |s| {
            s.drones[1].bridge_flags.iter().any(|f| f == "failsafe")
                && s.drones[1].mode == "fallback"
        },
    );
    assert!(
        !s.drones[0].bridge_flags.iter().any(|f| f == "failsafe")
            && s.drones[0].mode == "algorithm",
        "{s:#?}"
    );
    // The mission goes on and lands everyone, the held vehicle included (LAND works from hold).
    f.wait_status("all landed", Duration::from_secs(60), |s| {
        s.drones
            .iter()
            .all(|d| d.mode == "idle" && d.position_m[2] < 0.15 && !d.lost)
    });
    let _ = f.shutdown();
    // OFFBOARD was granted exactly once: the bridge never re-engaged it by itself.
    let out = vehicles[1].output();
    assert_eq!(out.matches("mode offboard after").count(), 1, "{out}");
    assert!(out.contains("land"), "{out}");
    // In the log: vehicle 1 held still (PX4 hold) in the commander's fallback (mode 6) until
    // the mission landed it, while the others flew the algorithm.
    let rows = logged_rows(&f.log);
    let held: Vec<[f64; 3]> = rows[1].iter().filter(|r| r.0 == 6).map(|r| r.1).collect();
    assert!(held.len() > 60, "{} fallback ticks", held.len());
    let tail = &held[held.len() - 30..];
    for p in tail {
        let d = (0..3)
            .map(|k| (p[k] - tail[0][k]).abs())
            .fold(0.0, f64::max);
        assert!(d < 0.05, "vehicle 1 moved {d} m while PX4 held it");
    }
}

#[test]
fn a_px4_vehicle_that_never_acks_arming_is_left_out_and_the_flight_goes_on() {
    let (mut f, _vehicles) = px4_flight("px4noarm", "6", &|i| {
        if i == 3 {
            vec!["--never-ack-arm"]
        } else {
            vec![]
        }
    });
    let s = f.wait_status(
        "the others flocking, drone 3 left out",
        Duration::from_secs(60),
        |s| {
            s.drones.len() == 4
                && s.drones[3].lost
                && s.drones[..3]
                    .iter()
                    .all(|d| d.mode == "algorithm" && !d.lost)
        },
    );
    assert!(s.drones[3].position_m[2] < 0.1, "{s:#?}");
    let log = f.bridges[0].log();
    assert!(
        log.contains("vehicle 3 (sysid 4): arming not acknowledged after 3 attempts"),
        "{log}"
    );
    f.wait_status("the others landed", Duration::from_secs(60), |s| {
        others_landed(s, 3)
    });
    let _ = f.shutdown();
}
