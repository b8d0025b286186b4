//! Tello flights end to end, through real processes: the commander (`coflyers fly`), the Tello
//! bridge (`coflyers bridge tello`), the Python Tello emulator (bridges/tello/tests/peers, one
//! process for all Tellos, each on its own 127.x.y.z address) streaming the emulated drones'
//! poses over NatNet, and for the mixed swarm a `coflyers bridge sim`. Checked on what the
//! emulated Tellos did (their status feed: positions, modes, the commands they received).

mod flight;

use std::io::{BufRead, BufReader};
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use coflyers_commander::log::{FlightLogReader, Frame};
use flight::{Flight, Proc, repo};
use serde_json::Value;

/// The Python that runs the (standard-library only) emulators.
fn python() -> String {
    coflyers_testkit::python::stdlib_python()
}

/// The addresses of one test: `127.<200 + test>.<pid>.0/24` (distinct tests never share a
/// network; the same test in two processes only if their pids agree modulo 250; the bridge's
/// own tests use `127.100-199.*`).
struct Net {
    prefix: String,
}

impl Net {
    fn new(test: u8) -> Net {
        Net {
            prefix: format!("127.{}.{}", 200 + test, std::process::id() % 250 + 1),
        }
    }

    /// Host `k` of the test's network.
    fn ip(&self, k: u8) -> Ipv4Addr {
        format!("{}.{k}", self.prefix).parse().unwrap()
    }

    /// The bridge's address (Tello sockets, NatNet client).
    fn bridge(&self) -> Ipv4Addr {
        self.ip(1)
    }

    /// Tello `i`'s address.
    fn tello(&self, i: usize) -> Ipv4Addr {
        self.ip(10 + i as u8)
    }

    /// The NatNet server's (mocap emulator's) address.
    fn mocap(&self) -> Ipv4Addr {
        self.ip(200)
    }

    /// A UDP port free on `ip` just now (kernel-chosen).
    fn port(ip: Ipv4Addr) -> u16 {
        UdpSocket::bind((ip, 0))
            .and_then(|s| s.local_addr())
            .map(|a| a.port())
            .unwrap_or_else(|e| panic!("no free UDP port on {ip}: {e}"))
    }
}

/// The Tello emulator process: its stdout (JSON lines) collected by a thread, its control port
/// driven over UDP; killed on drop.
struct Emulator {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    control: UdpSocket,
    control_addr: SocketAddr,
    stderr: std::path::PathBuf,
    ips: Vec<Ipv4Addr>,
}

/// What the emulator is told at start.
struct EmulatorSetup<'a> {
    net: &'a Net,
    /// ENU start pose per Tello: x, y, z (m), yaw (deg).
    starts: Vec<[f64; 4]>,
    state_port: u16,
    natnet_data: SocketAddr,
    natnet_command: SocketAddr,
    extra: Vec<String>,
}

impl Emulator {
    fn start(dir: &Path, setup: EmulatorSetup) -> Emulator {
        let ips: Vec<Ipv4Addr> = (0..setup.starts.len())
            .map(|i| setup.net.tello(i))
            .collect();
        let mut cmd = Command::new(python());
        cmd.arg(repo().join("bridges/tello/tests/peers/tello_emulator.py"));
        for (ip, s) in ips.iter().zip(&setup.starts) {
            cmd.args(["--tello", &ip.to_string()]);
            cmd.args(["--start", &format!("{},{},{},{}", s[0], s[1], s[2], s[3])]);
        }
        cmd.args(["--state-port", &setup.state_port.to_string()])
            .args(["--natnet-dest", &setup.natnet_data.to_string()])
            .args(["--natnet-command-bind", &setup.natnet_command.to_string()])
            .args(["--natnet-version", "4.1", "--up-axis", "y"])
            .args(["--control-port", "0", "--duration", "600"])
            .args(&setup.extra);
        let stderr = dir.join("tello-emulator.stderr");
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .expect("spawning the Tello emulator");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let out = child.stdout.take().unwrap();
        let sink = Arc::clone(&lines);
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                sink.lock().unwrap().push(line);
            }
        });
        let control = UdpSocket::bind("127.0.0.1:0").unwrap();
        control
            .set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let mut emu = Emulator {
            child,
            lines,
            control,
            control_addr: "127.0.0.1:1".parse().unwrap(),
            stderr,
            ips,
        };
        let ready = emu.wait_line("the emulator's ready line", Duration::from_secs(20), |v| {
            v["event"] == "ready"
        });
        let port = ready["control_port"].as_u64().expect("control port") as u16;
        emu.control_addr = SocketAddr::from(([127, 0, 0, 1], port));
        emu
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Every stdout line so far, parsed.
    fn values(&self) -> Vec<Value> {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    }

    /// Waits (at most `timeout`) for a stdout line that satisfies `ok`.
    fn wait_line(&mut self, what: &str, timeout: Duration, ok: impl Fn(&Value) -> bool) -> Value {
        let end = Instant::now() + timeout;
        loop {
            if let Some(v) = self.values().into_iter().find(|v| ok(v)) {
                return v;
            }
            if let Ok(Some(s)) = self.child.try_wait() {
                panic!(
                    "the Tello emulator exited ({s}) before {what}:\n{}",
                    self.log()
                );
            }
            if Instant::now() > end {
                panic!(
                    "timed out waiting for {what}; emulator stderr:\n{}",
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Sends one control op and returns its answer (retried: UDP).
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
        panic!("the emulator does not answer op {text}:\n{}", self.log());
    }

    /// The current status of every Tello (in `--tello` order).
    fn status(&self) -> Vec<Value> {
        let v = self.op(serde_json::json!({"op": "status"}));
        v["tellos"].as_array().cloned().unwrap_or_default()
    }

    /// Waits for a status (all Tellos) that satisfies `ok`, at most `timeout`.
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
            if Instant::now() > end {
                panic!(
                    "timed out waiting for the Tellos: {what}\nlast status: {:#?}\nemulator stderr:\n{}",
                    s,
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Tello `i`'s address as the emulator names it.
    fn ip(&self, i: usize) -> String {
        self.ips[i].to_string()
    }
}

impl Drop for Emulator {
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

fn mode(v: &Value) -> &str {
    v["mode"].as_str().unwrap_or("")
}

fn events(v: &Value) -> Vec<String> {
    v["events"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|e| e.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// One Tello fleet's network plan: the emulator's and the bridge's addresses and ports.
struct TelloPlan {
    net: Net,
    n: usize,
    state_port: u16,
    natnet_data: SocketAddr,
    natnet_command: SocketAddr,
}

impl TelloPlan {
    fn new(test: u8, n: usize) -> TelloPlan {
        let net = Net::new(test);
        let state_port = Net::port(net.bridge());
        let natnet_data = SocketAddr::from((net.bridge(), Net::port(net.bridge())));
        let natnet_command = SocketAddr::from((net.mocap(), Net::port(net.mocap())));
        TelloPlan {
            net,
            n,
            state_port,
            natnet_data,
            natnet_command,
        }
    }

    /// The `[[fleet]]` table of a `tello` fleet for drones `first..first + n` over `link`
    /// (the fleet file's link lines), with `extra` bridge options.
    fn fleet_toml(&self, name: &str, first: usize, link: &str, extra: &str) -> String {
        let ips: Vec<String> = (0..self.n)
            .map(|i| format!("\"{}\"", self.net.tello(i)))
            .collect();
        format!(
            "\n[[fleet]]\nname = \"TAG-{name}\"\nbridge = \"tello\"\n{link}\ndrones = \"{}-{}\"\n\n\
             [fleet.bridge_options]\ntello_ips = [{}]\nlocal_ip = \"{}\"\nstate_port = {}\n\
             tello_port = 8889\n{extra}\n\
             [fleet.bridge_options.mocap]\nkind = \"natnet\"\nserver = \"{}\"\nlocal = \"{}\"\n\
             connection = \"unicast\"\ndata_port = {}\ncommand_port = {}\nup_axis = \"y\"\n",
            first,
            first + self.n - 1,
            ips.join(", "),
            self.net.bridge(),
            self.state_port,
            self.net.mocap(),
            self.net.bridge(),
            self.natnet_data.port(),
            self.natnet_command.port(),
        )
    }

    /// Starts the emulator for this plan.
    fn emulator(&self, dir: &Path, starts: Vec<[f64; 4]>, extra: &[&str]) -> Emulator {
        assert_eq!(starts.len(), self.n);
        Emulator::start(
            dir,
            EmulatorSetup {
                net: &self.net,
                starts,
                state_port: self.state_port,
                natnet_data: self.natnet_data,
                natnet_command: self.natnet_command,
                extra: extra.iter().map(|s| s.to_string()).collect(),
            },
        )
    }
}

/// Starts `coflyers bridge tello FILE --fleet TAG-name` with extra flags.
fn start_tello_bridge(f: &mut Flight, file: &Path, name: &str, extra: &[&str]) {
    let mut args: Vec<String> = vec![
        "bridge".into(),
        "tello".into(),
        file.display().to_string(),
        "--fleet".into(),
        f.fleet_name(name),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let p = Proc::spawn_args(&format!("bridge-{name}"), f.dir.path(), &args);
    f.bridges.push(p);
}

/// Four Tellos in a square of side `side_m` around (cx, cy), on the ground, facing north.
fn square(cx: f64, cy: f64, side_m: f64) -> Vec<[f64; 4]> {
    let h = side_m / 2.0;
    vec![
        [cx - h, cy - h, 0.0, 90.0],
        [cx + h, cy - h, 0.0, 90.0],
        [cx - h, cy + h, 0.0, 90.0],
        [cx + h, cy + h, 0.0, 90.0],
    ]
}

/// Writes a fleet file holding `fleets_toml` (TAG replaced) and returns its path.
fn fleet_file(f: &mut Flight, fleets_toml: &str) -> std::path::PathBuf {
    let path = f.write_file(
        "tello.toml",
        &format!("[commander]\nname = \"TAG\"\n{fleets_toml}"),
    );
    f.fleet_file = path.clone();
    path
}

const SHM: &str = "link = \"iceoryx2\"";

#[test]
fn four_tellos_take_off_flock_and_land() {
    let plan = TelloPlan::new(0, 4);
    let mut f = Flight::new("tello4", &[]);
    let file = fleet_file(&mut f, &plan.fleet_toml("tello", 0, SHM, ""));
    let emu = plan.emulator(f.dir.path(), square(-1.0, -1.0, 1.5), &[]);
    start_tello_bridge(&mut f, &file, "tello", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "12"]);
    f.wait_status("flocking after takeoff", Duration::from_secs(60), |s| {
        s.drones.len() == 4 && s.drones.iter().all(|d| d.mode == "algorithm" && !d.lost)
    });
    let algo_start = emu.values().len();
    let up = emu.status();
    for (i, s) in up.iter().enumerate() {
        assert_eq!(mode(s), "flying", "Tello {i} under the algorithm: {s}");
        assert!(pos(s)[2] > 0.4, "Tello {i} is not up: {s}");
    }
    // The mission ends the commander (exit 0) once every drone has landed.
    let report = f.finish(Duration::from_secs(90));
    f.assert_landed();
    let down = emu.wait_status("all landed", Duration::from_secs(30), |t| {
        t.iter().all(|s| mode(s) == "landed")
    });
    assert_eq!(report["faults"], 0, "{report}");

    // What the emulated Tellos did: SDK mode, takeoff, land, nothing refused; every one moved
    // under the algorithm, and they moved together (velocities aligned: a flock).
    for (i, s) in down.iter().enumerate() {
        let ev = events(s);
        for e in ["command", "takeoff", "airborne", "land", "landed"] {
            assert!(ev.iter().any(|x| x == e), "Tello {i} never saw {e}: {s}");
        }
        assert_eq!(s["counts"]["error"], 0, "Tello {i} refused commands: {s}");
        assert!(pos(s)[2].abs() < 1e-6, "Tello {i} not on the ground: {s}");
    }
    let values = emu.values();
    let flight: Vec<&Value> = values[algo_start..].iter().collect();
    let mut path: Vec<Vec<[f64; 3]>> = vec![Vec::new(); 4];
    let mut vel: Vec<Vec<[f64; 3]>> = vec![Vec::new(); 4];
    for v in &flight {
        if v.get("pos").is_none() || mode(v) != "flying" {
            continue;
        }
        let Some(i) = (0..4).find(|&i| v["tello"] == emu.ip(i).as_str()) else {
            continue;
        };
        path[i].push(pos(v));
        let a = v["vel"].as_array().unwrap();
        vel[i].push([
            a[0].as_f64().unwrap(),
            a[1].as_f64().unwrap(),
            a[2].as_f64().unwrap(),
        ]);
    }
    let mut last_v = Vec::new();
    for i in 0..4 {
        assert!(
            path[i].len() >= 30,
            "Tello {i}: {} flying samples",
            path[i].len()
        );
        let (a, b) = (path[i][0], path[i][path[i].len() - 1]);
        let moved = (b[0] - a[0]).hypot(b[1] - a[1]);
        assert!(moved > 0.3, "Tello {i} moved {moved} m while flocking");
        // The velocity late in the algorithm phase (before the landing started).
        last_v.push(vel[i][vel[i].len() * 3 / 4]);
    }
    let unit: Vec<[f64; 2]> = last_v
        .iter()
        .map(|v| {
            let n = v[0].hypot(v[1]).max(1e-9);
            [v[0] / n, v[1] / n]
        })
        .collect();
    let mean = [
        unit.iter().map(|u| u[0]).sum::<f64>() / 4.0,
        unit.iter().map(|u| u[1]).sum::<f64>() / 4.0,
    ];
    let order = mean[0].hypot(mean[1]);
    eprintln!("velocities late in the flock: {last_v:?}, order {order}");
    assert!(
        order > 0.7,
        "not a flock: order {order}, velocities {last_v:?}"
    );
}

fn under_algorithm(s: &coflyers_commander::control::api::Status, n: usize) -> bool {
    s.drones.len() == n && s.drones.iter().all(|d| d.mode == "algorithm" && !d.lost)
}

#[test]
fn a_mixed_swarm_of_two_tellos_and_three_virtual_drones_flies_one_mission() {
    let plan = TelloPlan::new(1, 2);
    let mut f = Flight::new("mixed", &[]);
    // The scenario's spawn grid (16 agents, 1.8 m apart from x = -13.2, y = -2.7): the Tellos
    // stand where agents 0 and 1 would, the virtual drones are agents 2-4.
    let virtual_fleet = "\n[[fleet]]\nname = \"TAG-virtual\"\nbridge = \"sim\"\nlink = \"iceoryx2\"\ndrones = \"2-4\"\n";
    let file = fleet_file(
        &mut f,
        &format!("{}{virtual_fleet}", plan.fleet_toml("tello", 0, SHM, "")),
    );
    let emu = plan.emulator(
        f.dir.path(),
        vec![[-13.2, -2.7, 0.0, 0.0], [-11.4, -2.7, 0.0, 0.0]],
        &[],
    );
    start_tello_bridge(&mut f, &file, "tello", &[]);
    f.start_bridge_from(&file, "virtual", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "10"]);
    let s = f.wait_status(
        "all five under the algorithm",
        Duration::from_secs(60),
        |s| under_algorithm(s, 5),
    );
    let fleets: Vec<&str> = s.drones.iter().map(|d| d.fleet.as_str()).collect();
    assert_eq!(
        fleets,
        [
            f.fleet_name("tello"),
            f.fleet_name("tello"),
            f.fleet_name("virtual"),
            f.fleet_name("virtual"),
            f.fleet_name("virtual")
        ],
        "{s:#?}"
    );
    let start: Vec<[f64; 3]> = s.drones.iter().map(|d| d.position_m).collect();
    let tellos_up = emu.status();
    assert!(
        tellos_up.iter().all(|t| mode(t) == "flying"),
        "{tellos_up:#?}"
    );
    // Halfway through: everyone has moved under the one algorithm.
    let mid = f.wait_status("everyone moving", Duration::from_secs(30), |s| {
        s.drones
            .iter()
            .zip(&start)
            .all(|(d, p0)| (d.position_m[0] - p0[0]).hypot(d.position_m[1] - p0[1]) > 0.3)
    });
    assert!(mid.drones.iter().all(|d| d.mode == "algorithm"), "{mid:#?}");
    // The mission ends the commander (exit 0) once every drone has landed.
    let report = f.finish(Duration::from_secs(90));
    let rows = f.assert_landed();
    let tellos = emu.wait_status("both Tellos landed", Duration::from_secs(30), |t| {
        t.iter().all(|s| mode(s) == "landed")
    });
    for (i, t) in tellos.iter().enumerate() {
        let ev = events(t);
        assert!(
            ev.iter().any(|e| e == "airborne") && ev.iter().any(|e| e == "landed"),
            "Tello {i}: {t}"
        );
        // What the commander saw of the Tello is what the emulator flew (through NatNet).
        let p = pos(t);
        let c = rows[i].observation.position_m;
        assert!(
            (p[0] - c[0]).abs() < 0.05 && (p[1] - c[1]).abs() < 0.05,
            "Tello {i}: emulator {p:?}, commander {c:?}"
        );
    }
    assert_eq!(report["faults"], 0, "{report}");
}

/// Whether a status line shows centred sticks while flying (the bridge's hover).
fn hovering(v: &Value) -> bool {
    mode(v) == "flying"
        && v["last"].as_str().is_some_and(|l| l.starts_with("rc"))
        && v["rc"]
            .as_array()
            .is_some_and(|a| a.iter().all(|x| x.as_f64() == Some(0.0)))
}

#[test]
fn a_killed_commander_makes_every_tello_hover_then_land() {
    let plan = TelloPlan::new(2, 2);
    let mut f = Flight::new("tkill", &[]);
    let file = fleet_file(&mut f, &plan.fleet_toml("tello", 0, SHM, ""));
    let emu = plan.emulator(
        f.dir.path(),
        vec![[0.0, 0.0, 0.0, 90.0], [1.5, 0.0, 0.0, 90.0]],
        &[],
    );
    start_tello_bridge(&mut f, &file, "tello", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "300"]);
    f.wait_status("flocking", Duration::from_secs(60), |s| {
        under_algorithm(s, 2)
    });
    // Let the algorithm fly a little, then SIGKILL the commander.
    std::thread::sleep(Duration::from_secs(2));
    let killed_at = emu.values().len();
    f.commander.as_mut().unwrap().kill9();
    emu.wait_status("both landed", Duration::from_secs(30), |t| {
        t.iter().all(|s| mode(s) == "landed")
    });
    // In between, each Tello hovered (rc 0 0 0 0 while flying) before it landed.
    let after = &emu.values()[killed_at..];
    for i in 0..2 {
        let ip = emu.ip(i);
        let mine: Vec<&Value> = after.iter().filter(|v| v["tello"] == ip.as_str()).collect();
        let hover = mine
            .iter()
            .position(|v| v.get("pos").is_some() && hovering(v));
        let land = mine.iter().position(|v| v["event"] == "land");
        let (Some(h), Some(l)) = (hover, land) else {
            panic!("Tello {i}: hover {hover:?}, land {land:?} after the kill: {mine:#?}");
        };
        assert!(h < l, "Tello {i} landed before it hovered");
        assert!(
            mine.iter().all(|v| v["event"] != "autoland"),
            "Tello {i}: the bridge left it to the Tello's own 15 s auto-land"
        );
    }
    assert!(f.bridges[0].running(), "the bridge died with the commander");
}

#[test]
fn mocap_loss_low_battery_a_silent_tello_and_an_emergency_under_the_commander() {
    let plan = TelloPlan::new(3, 4);
    let mut f = Flight::new("tfail", &[]);
    let file = fleet_file(&mut f, &plan.fleet_toml("tello", 0, SHM, ""));
    let emu = plan.emulator(f.dir.path(), square(0.0, 0.0, 1.6), &[]);
    start_tello_bridge(&mut f, &file, "tello", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "300"]);
    f.wait_status("flocking", Duration::from_secs(60), |s| {
        under_algorithm(s, 4)
    });

    // Mocap lost for Tello 1: it lands; the others fly on under the algorithm.
    emu.op(serde_json::json!({"op": "mocap", "tello": emu.ip(1), "on": false}));
    let t = emu.wait_status("Tello 1 landed", Duration::from_secs(30), |t| {
        mode(&t[1]) == "landed"
    });
    for i in [0, 2, 3] {
        assert_eq!(mode(&t[i]), "flying", "Tello {i}: {}", t[i]);
    }
    let s = f.client().status().unwrap();
    for i in [0, 2, 3] {
        assert_eq!(s.drones[i].mode, "algorithm", "{s:#?}");
    }

    // Battery low on Tello 2: it lands, the commander sees the battery; 0 and 3 fly on.
    emu.op(serde_json::json!({"op": "battery", "tello": emu.ip(2), "pct": 5}));
    let t = emu.wait_status("Tello 2 landed", Duration::from_secs(30), |t| {
        mode(&t[2]) == "landed"
    });
    assert_eq!(mode(&t[0]), "flying", "{}", t[0]);
    assert_eq!(mode(&t[3]), "flying", "{}", t[3]);
    let s = f.wait_status("drone 2's battery", Duration::from_secs(10), |s| {
        s.drones[2].battery_frac.is_some_and(|b| b < 0.06)
    });
    assert!(
        s.drones[2].bridge_flags.iter().any(|f| f == "battery_low"),
        "{s:#?}"
    );
    assert!(
        !s.drones[0].bridge_flags.iter().any(|f| f == "battery_low"),
        "{s:#?}"
    );
    assert_eq!(s.drones[0].mode, "algorithm", "{s:#?}");

    // Tello 3 stops answering: the commander reports it lost (and only it).
    emu.op(serde_json::json!({"op": "silence", "tello": emu.ip(3)}));
    let s = f.wait_status("drone 3 lost", Duration::from_secs(15), |s| {
        s.drones[3].lost
    });
    assert!(!s.drones[0].lost, "{s:#?}");
    emu.op(serde_json::json!({"op": "resume", "tello": emu.ip(3)}));
    f.wait_status("drone 3 back", Duration::from_secs(15), |s| {
        !s.drones[3].lost
    });

    // `coflyers ctl emergency`: every Tello gets `emergency`, flying or not.
    f.ctl(&["emergency"]);
    let t = emu.wait_status("every Tello got emergency", Duration::from_secs(10), |t| {
        t.iter()
            .all(|s| s["counts"]["emergency"].as_u64().unwrap_or(0) >= 1)
    });
    for (i, s) in t.iter().enumerate() {
        assert!(events(s).iter().any(|e| e == "emergency"), "Tello {i}: {s}");
        assert_ne!(mode(s), "flying", "Tello {i} still flying: {s}");
    }
}

/// Sprays garbage at `targets` from `sources` until dropped.
struct Sprayer {
    stop: Arc<std::sync::atomic::AtomicBool>,
    sent: Arc<std::sync::atomic::AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Sprayer {
    fn start(sources: Vec<UdpSocket>, targets: Vec<SocketAddr>) -> Sprayer {
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let (s2, n2) = (Arc::clone(&stop), Arc::clone(&sent));
        let thread = std::thread::spawn(move || {
            let junk: [&[u8]; 7] = [
                b"\xff\xfe\x00garbage",
                b"ok",
                b"error",
                b"pitch:1;roll:;yaw:x",
                b"mid:-2;x:-200;bat:0;h:9999;",
                &[0u8; 200],
                b"\x07\x00\xff\xff\x01\x00\x00\x00",
            ];
            let mut k = 0usize;
            while !s2.load(Ordering::Relaxed) {
                for src in &sources {
                    for t in &targets {
                        let _ = src.send_to(junk[k % junk.len()], t);
                        n2.fetch_add(1, Ordering::Relaxed);
                    }
                }
                k += 1;
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Sprayer {
            stop,
            sent,
            thread: Some(thread),
        }
    }

    fn sent(&self) -> u64 {
        self.sent.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl Drop for Sprayer {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn garbage_on_every_socket_is_counted_and_the_flight_goes_on() {
    let plan = TelloPlan::new(4, 2);
    let (c, b) = flight::ports(0);
    let mut f = Flight::new("tjunk", &[]);
    let link = format!(
        "link = \"udp\"\ncommander_addr = \"127.0.0.1:{c}\"\nbridge_addr = \"127.0.0.1:{b}\"\nkey_file = \"test.key\""
    );
    let file = fleet_file(&mut f, &plan.fleet_toml("tello", 0, &link, ""));
    let emu = plan.emulator(
        f.dir.path(),
        vec![[0.0, 0.0, 0.0, 90.0], [1.5, 0.0, 0.0, 90.0]],
        &[],
    );
    start_tello_bridge(&mut f, &file, "tello", &[]);
    f.start_commander(&["--rate-hz", "20", "--mission-s", "10"]);
    f.wait_status("flocking", Duration::from_secs(60), |s| {
        under_algorithm(s, 2)
    });
    // From anywhere, and from the addresses the sockets trust (a Tello's, the mocap
    // server's), at the bridge's Tello/state socket, its NatNet socket, the commander's and
    // the bridge's link sockets.
    let bind = |ip: Ipv4Addr| UdpSocket::bind((ip, 0)).unwrap();
    let sprayer = Sprayer::start(
        vec![
            bind(Ipv4Addr::LOCALHOST),
            bind(plan.net.tello(0)),
            bind(plan.net.mocap()),
        ],
        vec![
            SocketAddr::from((plan.net.bridge(), plan.state_port)),
            plan.natnet_data,
            SocketAddr::from(([127, 0, 0, 1], c)),
            SocketAddr::from(([127, 0, 0, 1], b)),
        ],
    );
    // The commander counts what reaches its socket from addresses that are not the bridge's.
    let s = f.wait_status("garbage counted", Duration::from_secs(90), |s| {
        let fl = &s.fleets[0];
        fl.rejected + fl.malformed + fl.forged > 0
    });
    // The mission ends the commander (exit 0) once every drone has landed.
    let report = f.finish(Duration::from_secs(90));
    f.assert_landed();
    let sent = sprayer.sent();
    drop(sprayer);
    assert!(sent > 100, "only {sent} garbage datagrams");
    // The commander counted what reached its socket (from addresses that are not the
    // bridge's: `rejected`) and acted on none of it.
    let fl = &s.fleets[0];
    assert!(
        fl.rejected + fl.malformed + fl.forged > 0,
        "garbage not counted: {fl:#?}"
    );
    let t = emu.wait_status("both landed", Duration::from_secs(30), |t| {
        t.iter().all(|s| mode(s) == "landed")
    });
    for (i, s) in t.iter().enumerate() {
        assert_eq!(s["counts"]["error"], 0, "Tello {i} got bad commands: {s}");
        assert!(
            events(s).iter().any(|e| e == "airborne"),
            "Tello {i} never flew: {s}"
        );
    }
    assert_eq!(report["faults"], 0, "{report}");
    // Never acted on: every pose the commander used is a genuine one, so no observed
    // position jumps more than a Tello can fly in one tick.
    let (_, mut reader) = FlightLogReader::open(&f.log).unwrap();
    let mut last: Vec<Option<[f64; 3]>> = vec![None; 2];
    let mut ticks = 0;
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        ticks += 1;
        for (i, r) in rec.drones().iter().enumerate() {
            let p = r.observation.position_m;
            assert!(p.iter().all(|x| x.is_finite()), "tick {}: {p:?}", rec.tick);
            if let Some(q) = last[i] {
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(d < 0.3, "tick {}: drone {i} jumped {d} m", rec.tick);
            }
            last[i] = Some(p);
        }
    }
    assert!(ticks > 100, "{ticks} ticks logged");
    // The bridge counted what reached its sockets: its counters are printed on stop.
    let bridge = &mut f.bridges[0];
    bridge.term();
    assert!(bridge.wait(Duration::from_secs(30)).success());
    let log = bridge.log();
    let line = log
        .lines()
        .find(|l| l.contains("stopped;"))
        .unwrap_or_else(|| panic!("no counters on stop:\n{log}"));
    let count = |name: &str, after: &str| -> u64 {
        let part = &line[line
            .find(after)
            .unwrap_or_else(|| panic!("{after}: {line}"))..];
        let at = part
            .find(&format!("{name} "))
            .unwrap_or_else(|| panic!("{name}: {line}"));
        part[at + name.len() + 1..]
            .split([',', ';'])
            .next()
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("{name}: {line}"))
    };
    assert!(count("foreign", "tello:") > 0, "{line}");
    assert!(count("garbled", "tello:") > 0, "{line}");
    assert!(count("malformed", "mocap:") > 0, "{line}");
    assert!(count("foreign", "mocap:") > 0, "{line}");
    assert!(count("frames", "mocap:") > 100, "{line}");
}
