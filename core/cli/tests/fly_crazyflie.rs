//! Crazyflie flights end to end, through real processes: the commander (`coflyers fly`), the
//! Crazyflie bridge (`coflyers bridge crazyflie`), and the Python Crazyflie emulator
//! (bridges/crazyflie/tests/peers: CRTP over UDP, one loopback port per Crazyflie) streaming
//! the emulated drones' true poses over NatNet to the bridge, which forwards them as extpos.
//! Checked on what the emulated Crazyflies did (their status: positions, modes, counters).

mod flight;

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flight::{Flight, Proc, repo};
use serde_json::{Value, json};

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The Crazyflie emulator process; killed on drop.
struct CfEmu {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    control: UdpSocket,
    control_addr: SocketAddr,
    stderr: std::path::PathBuf,
    cfs: Vec<String>,
    natnet_data: u16,
    natnet_command: u16,
}

impl CfEmu {
    fn start(dir: &Path, starts: &[[f64; 4]], extra: &[&str]) -> CfEmu {
        let natnet_data = free_port();
        let natnet_command = free_port();
        let mut cmd = Command::new(coflyers_testkit::python::stdlib_python());
        cmd.arg(repo().join("bridges/crazyflie/tests/peers/crazyflie_emulator.py"));
        for s in starts {
            cmd.args(["--cf", "127.0.0.1:0"])
                .arg(format!("--start={},{},{},{}", s[0], s[1], s[2], s[3]));
        }
        cmd.args(["--natnet-dest", &format!("127.0.0.1:{natnet_data}")])
            .args([
                "--natnet-command-bind",
                &format!("127.0.0.1:{natnet_command}"),
            ])
            .args([
                "--natnet-version",
                "4.1",
                "--up-axis",
                "y",
                "--control-port",
                "0",
            ])
            .args(["--status-period-s", "0", "--duration", "600"])
            .args(extra);
        let stderr = dir.join("cf-emulator.stderr");
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .expect("spawning the Crazyflie emulator");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let out = child.stdout.take().unwrap();
        let sink = Arc::clone(&lines);
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                sink.lock().unwrap().push(line);
            }
        });
        let end = Instant::now() + Duration::from_secs(20);
        let ready = loop {
            let found = lines
                .lock()
                .unwrap()
                .iter()
                .filter_map(|l| serde_json::from_str::<Value>(l).ok())
                .find(|v| v["event"] == "ready");
            if let Some(v) = found {
                break v;
            }
            assert!(
                Instant::now() < end,
                "no ready line: {}",
                std::fs::read_to_string(&stderr).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        let cfs = ready["cfs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["addr"].as_str().unwrap().to_string())
            .collect();
        let control = UdpSocket::bind("127.0.0.1:0").unwrap();
        control
            .set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let port = ready["control_port"].as_u64().unwrap() as u16;
        CfEmu {
            child,
            lines,
            control,
            control_addr: SocketAddr::from(([127, 0, 0, 1], port)),
            stderr,
            cfs,
            natnet_data,
            natnet_command,
        }
    }

    fn op(&self, op: Value) -> Value {
        let text = op.to_string();
        let mut buf = vec![0u8; 1 << 20];
        for _ in 0..20 {
            self.control
                .send_to(text.as_bytes(), self.control_addr)
                .unwrap();
            if let Ok((n, _)) = self.control.recv_from(&mut buf) {
                let v: Value = serde_json::from_slice(&buf[..n]).unwrap();
                assert_eq!(v["ok"], true, "emulator op {text}: {v}");
                return v;
            }
        }
        panic!(
            "the emulator does not answer {text}: {}",
            std::fs::read_to_string(&self.stderr).unwrap_or_default()
        );
    }

    fn status(&self) -> Vec<Value> {
        self.op(json!({"op": "status"}))["cfs"]
            .as_array()
            .cloned()
            .unwrap_or_default()
    }

    fn wait_status(
        &self,
        what: &str,
        timeout: Duration,
        ok: impl Fn(&[Value]) -> bool,
    ) -> Vec<Value> {
        let end = Instant::now() + timeout;
        loop {
            let s = self.status();
            if ok(&s) {
                return s;
            }
            assert!(
                Instant::now() < end,
                "timed out waiting for the Crazyflies: {what}\n{s:#?}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Every event line so far.
    fn events(&self) -> Vec<Value> {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .filter(|v| v.get("event").is_some())
            .collect()
    }

    /// The `[[fleet]]` table for drones `first..` (the emulator's Crazyflies, then `extra_uris`).
    fn fleet_toml(&self, first: usize, extra_uris: &[String], extra_opts: &str) -> String {
        let mut uris: Vec<String> = self.cfs.iter().map(|a| format!("\"udp://{a}\"")).collect();
        uris.extend(extra_uris.iter().map(|u| format!("\"{u}\"")));
        let n = uris.len();
        let bodies: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
        format!(
            "\n[[fleet]]\nname = \"TAG-cf\"\nbridge = \"crazyflie\"\nlink = \"iceoryx2\"\ndrones = \"{first}-{}\"\n\n\
             [fleet.bridge_options]\nuris = [{}]\ntoc_cache = \"toc-cache\"\n{extra_opts}\n\
             [fleet.bridge_options.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\nlocal = \"127.0.0.1\"\n\
             connection = \"unicast\"\ndata_port = {}\ncommand_port = {}\nup_axis = \"y\"\nbody_ids = [{}]\n",
            first + n - 1,
            uris.join(", "),
            self.natnet_data,
            self.natnet_command,
            bodies.join(", ")
        )
    }
}

impl Drop for CfEmu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn pos(v: &Value) -> [f64; 3] {
    let a = v["pos"].as_array().expect("pos");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn events_of<'a>(all: &'a [Value], cf: &str) -> Vec<&'a str> {
    all.iter()
        .filter(|v| v["cf"] == cf)
        .filter_map(|v| v["event"].as_str())
        .collect()
}

fn square(cx: f64, cy: f64, side_m: f64) -> Vec<[f64; 4]> {
    let h = side_m / 2.0;
    vec![
        [cx - h, cy - h, 0.0, 90.0],
        [cx + h, cy - h, 0.0, 90.0],
        [cx - h, cy + h, 0.0, 90.0],
        [cx + h, cy + h, 0.0, 90.0],
    ]
}

fn fleet_file(f: &mut Flight, fleets_toml: &str) -> std::path::PathBuf {
    let path = f.write_file(
        "crazyflie.toml",
        &format!("[commander]\nname = \"TAG\"\n{fleets_toml}"),
    );
    f.fleet_file = path.clone();
    path
}

fn start_cf_bridge(f: &mut Flight, file: &Path, extra: &[&str]) {
    let mut args: Vec<String> = vec![
        "bridge".into(),
        "crazyflie".into(),
        file.display().to_string(),
        "--fleet".into(),
        f.fleet_name("cf"),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let p = Proc::spawn_args("bridge-cf", f.dir.path(), &args);
    f.bridges.push(p);
}

fn under_algorithm(s: &coflyers_commander::control::api::Status, ids: &[usize]) -> bool {
    ids.iter().all(|&i| {
        s.drones
            .get(i)
            .is_some_and(|d| d.mode == "algorithm" && !d.lost)
    })
}

#[test]
fn four_crazyflies_fly_an_unattended_mission_under_natnet() {
    let mut f = Flight::new("cf4", &[]);
    let emu = CfEmu::start(f.dir.path(), &square(-1.0, -1.0, 1.5), &[]);
    let file = fleet_file(&mut f, &emu.fleet_toml(0, &[], ""));
    start_cf_bridge(&mut f, &file, &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "12"]);
    f.wait_status("flocking after takeoff", Duration::from_secs(60), |s| {
        s.drones.len() == 4 && under_algorithm(s, &[0, 1, 2, 3])
    });
    let up = emu.status();
    for (i, s) in up.iter().enumerate() {
        assert!(
            s["flying"] == true && pos(s)[2] > 0.3,
            "Crazyflie {i} is not up: {s}"
        );
    }
    let s = f.wait_status("landed", Duration::from_secs(90), |s| {
        s.drones
            .iter()
            .all(|d| d.mode == "idle" && d.position_m[2] < 0.15)
    });
    assert!(s.drones.iter().all(|d| !d.lost), "{s:#?}");
    let down = emu.wait_status("motors off", Duration::from_secs(30), |t| {
        t.iter().all(|s| s["motors"] == false)
    });
    let report = f.shutdown();
    assert_eq!(report["faults"], 0, "{report}");
    let all = emu.events();
    for (i, s) in down.iter().enumerate() {
        let ev = events_of(&all, s["cf"].as_str().unwrap());
        for e in ["takeoff", "land"] {
            assert!(ev.contains(&e), "Crazyflie {i} never saw {e}: {ev:?}");
        }
        let c = &s["counts"];
        assert_eq!(
            (c["malformed"].as_u64(), c["unsupported"].as_u64()),
            (Some(0), Some(0)),
            "Crazyflie {i}: {s}"
        );
        assert!(
            c["extpos"].as_u64().unwrap() > 200 && c["setpoint"].as_u64().unwrap() > 50,
            "Crazyflie {i}: {s}"
        );
        assert!(pos(s)[2] < 0.02, "Crazyflie {i} not on the ground: {s}");
        assert_eq!(
            s["params"]["stabilizer.estimator"], 2,
            "the bridge selects the Kalman estimator"
        );
        let moved = (pos(s)[0] - pos(&up[i])[0]).hypot(pos(s)[1] - pos(&up[i])[1]);
        assert!(
            moved > 0.05,
            "Crazyflie {i} did not move under the algorithm: {s}"
        );
    }
    assert!(
        std::fs::read_dir(f.dir.path().join("toc-cache"))
            .unwrap()
            .count()
            >= 2,
        "TOCs cached"
    );
}

#[test]
fn failsafes_under_the_commander_and_sigint_lands_all() {
    let mut f = Flight::new("cffail", &[]);
    let emu = CfEmu::start(f.dir.path(), &square(0.0, 0.0, 1.6), &[]);
    // drone 4 is a Crazyflie that never answers
    let dead = UdpSocket::bind("127.0.0.1:0").unwrap();
    let dead_uri = format!("udp://{}", dead.local_addr().unwrap());
    let file = fleet_file(
        &mut f,
        &emu.fleet_toml(
            0,
            &[dead_uri],
            "battery_land_v = 3.3\nbattery_samples = 3\n",
        ),
    );
    start_cf_bridge(&mut f, &file, &[]);
    // The unattended mission waits for a pose of every drone, so the operator starts this one.
    f.start_commander(&["--rate-hz", "20"]);
    f.wait_status("drone 4 given up", Duration::from_secs(60), |s| {
        s.drones.len() == 5
            && s.drones[4].bridge_flags.iter().any(|f| f == "failsafe")
            && s.drones[..4].iter().all(|d| !d.lost)
    });
    f.ctl(&["takeoff"]);
    f.wait_status("4 hovering", Duration::from_secs(60), |s| {
        s.drones[..4].iter().all(|d| d.mode == "hover")
    });
    f.ctl(&["algorithm"]);
    let s = f.wait_status("4 flying, 1 lost", Duration::from_secs(60), |s| {
        under_algorithm(s, &[0, 1, 2, 3])
    });
    assert!(
        s.drones[4].lost,
        "the never-connecting drone is reported lost: {s:#?}"
    );
    assert!(
        s.drones[4].bridge_flags.iter().any(|f| f == "failsafe"),
        "{s:#?}"
    );
    let cf = &emu.cfs;

    // mocap lost for Crazyflie 1: it lands on the bridge's failsafe; the others fly on
    emu.op(json!({"op": "mocap", "cf": cf[1], "on": false, "mode": "drop"}));
    let t = emu.wait_status("Crazyflie 1 landed", Duration::from_secs(30), |t| {
        t[1]["motors"] == false
    });
    for i in [0, 2, 3] {
        assert_eq!(t[i]["flying"], true, "Crazyflie {i}: {}", t[i]);
    }
    let s = f.wait_status("drone 1's failsafe", Duration::from_secs(10), |s| {
        s.drones[1].bridge_flags.iter().any(|f| f == "failsafe")
    });
    assert!(under_algorithm(&s, &[0, 2, 3]), "{s:#?}");

    // battery low on Crazyflie 2: it lands, FLAG_BATTERY_LOW
    emu.op(json!({"op": "battery", "cf": cf[2], "v": 3.1}));
    emu.wait_status("Crazyflie 2 landed", Duration::from_secs(30), |t| {
        t[2]["motors"] == false
    });
    let s = f.wait_status("drone 2's battery", Duration::from_secs(10), |s| {
        s.drones[2].bridge_flags.iter().any(|f| f == "battery_low")
    });
    assert!(s.drones[2].battery_frac.is_some_and(|b| b < 0.05), "{s:#?}");
    assert!(
        !s.drones[0].bridge_flags.iter().any(|f| f == "battery_low"),
        "{s:#?}"
    );

    // Crazyflie 3's link goes silent: reported lost (only it); it comes back
    emu.op(json!({"op": "silence", "cf": cf[3]}));
    let s = f.wait_status("drone 3 lost", Duration::from_secs(15), |s| {
        s.drones[3].lost
    });
    assert!(!s.drones[0].lost, "{s:#?}");
    emu.op(json!({"op": "resume", "cf": cf[3]}));
    f.wait_status("drone 3 back", Duration::from_secs(15), |s| {
        !s.drones[3].lost
    });

    // SIGINT to the bridge: every drone still flying lands, then the bridge exits
    let flying: Vec<usize> = emu
        .status()
        .iter()
        .enumerate()
        .filter(|(_, s)| s["flying"] == true)
        .map(|(i, _)| i)
        .collect();
    assert!(flying.contains(&0), "{flying:?}");
    f.bridges[0].term();
    let t = emu.wait_status("all landed", Duration::from_secs(30), |t| {
        t.iter().all(|s| s["motors"] == false)
    });
    for i in flying {
        assert!(pos(&t[i])[2] < 0.02, "Crazyflie {i}: {}", t[i]);
        assert!(
            events_of(&emu.events(), &cf[i]).contains(&"land"),
            "Crazyflie {i} landed (not dropped)"
        );
    }
    let status = f.bridges[0].wait(Duration::from_secs(30));
    assert!(
        status.success(),
        "bridge exit {status}: {}",
        f.bridges[0].log()
    );
}

#[test]
fn a_killed_commander_makes_every_crazyflie_hover_then_land() {
    let mut f = Flight::new("cfkill", &[]);
    let emu = CfEmu::start(
        f.dir.path(),
        &[[0.0, 0.0, 0.0, 90.0], [1.5, 0.0, 0.0, 90.0]],
        &[],
    );
    let file = fleet_file(&mut f, &emu.fleet_toml(0, &[], ""));
    start_cf_bridge(&mut f, &file, &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "300"]);
    f.wait_status("flocking", Duration::from_secs(60), |s| {
        under_algorithm(s, &[0, 1])
    });
    std::thread::sleep(Duration::from_secs(2));
    let before = emu.events().len();
    f.commander.as_mut().unwrap().kill9();
    let t = emu.wait_status("both landed", Duration::from_secs(30), |t| {
        t.iter().all(|s| s["motors"] == false)
    });
    let after = &emu.events()[before..];
    for (i, s) in t.iter().enumerate() {
        let ev = events_of(after, s["cf"].as_str().unwrap());
        assert!(
            ev.contains(&"notify_setpoint_stop") && ev.contains(&"land"),
            "Crazyflie {i}: hover (position setpoints) handed to a land: {ev:?}"
        );
        assert!(
            !ev.contains(&"watchdog_shutdown"),
            "Crazyflie {i} was left to the firmware's watchdog: {ev:?}"
        );
        assert!(pos(s)[2] < 0.02, "{s}");
    }
    assert!(f.bridges[0].running(), "the bridge died with the commander");
}

#[test]
fn garbage_on_every_crazyflie_socket_is_dropped_and_counted() {
    let mut f = Flight::new("cfjunk", &[]);
    let emu = CfEmu::start(f.dir.path(), &[[0.0, 0.0, 0.0, 0.0]], &[]);
    let file = fleet_file(&mut f, &emu.fleet_toml(0, &[], ""));
    start_cf_bridge(&mut f, &file, &[]);
    // Operator-driven (a mission that is shut down mid-way ends the commander with an error).
    f.start_commander(&["--rate-hz", "20"]);
    f.wait_status("pose", Duration::from_secs(60), |s| {
        s.drones.len() == 1 && s.drones[0].pose_age_s.is_some()
    });
    f.ctl(&["takeoff"]);
    f.wait_status("hovering", Duration::from_secs(60), |s| {
        s.drones[0].mode == "hover"
    });
    f.ctl(&["algorithm"]);
    f.wait_status("flying", Duration::from_secs(60), |s| {
        under_algorithm(s, &[0])
    });
    // from the Crazyflie's own address: empty, oversized, truncated log data, a wrong-size block
    for hex in ["", &"ab".repeat(40), "5e01", "5e0100000000000000", "2d"] {
        emu.op(json!({"op": "raw", "cf": emu.cfs[0], "hex": hex}));
    }
    // and at the bridge's NatNet port from a foreign socket
    let junk = UdpSocket::bind("127.0.0.1:0").unwrap();
    for _ in 0..5 {
        junk.send_to(b"\x07\x00\xff\xff\x01", ("127.0.0.1", emu.natnet_data))
            .unwrap();
    }
    std::thread::sleep(Duration::from_secs(2));
    let s = f.wait_status("still flying", Duration::from_secs(5), |s| {
        under_algorithm(s, &[0])
    });
    assert!(!s.drones[0].lost, "{s:#?}");
    let report = f.shutdown();
    assert_eq!(report["faults"], 0, "{report}");
    f.bridges[0].term();
    f.bridges[0].wait(Duration::from_secs(30));
    let log = f.bridges[0].log();
    let count = |key: &str| -> u64 {
        log.lines()
            .rev()
            .find_map(|l| {
                l.split(key)
                    .nth(1)
                    .and_then(|r| r.split_whitespace().next())
                    .and_then(|n| n.parse().ok())
            })
            .unwrap_or(0)
    };
    assert!(count("garbage ") >= 2, "garbage counted: {log}");
    assert!(count("bad_log ") >= 1 && count("malformed ") >= 1, "{log}");
}
