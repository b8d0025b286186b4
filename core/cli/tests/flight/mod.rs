//! Multi-process flights for the end-to-end tests: `coflyers bridge sim` processes and a
//! `coflyers fly` commander on loopback / shared memory, controlled through the real control
//! socket, with every process killed when the test ends.
#![allow(dead_code)]

use std::io::Write;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use coflyers_commander::control::ControlClient;
use coflyers_commander::control::api::Status;

/// The repository root (tests run from there so relative config paths work).
pub fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// The default scenario, cut to 16 drones.
pub fn scenario() -> PathBuf {
    repo().join("configs/vasarhelyi.toml")
}

/// Overrides shared by the bridges and the commander.
pub const SCENARIO_SET: [&str; 2] = ["--set", "number=16"];

/// A child process killed (SIGKILL) and reaped on drop; its stderr goes to a file.
pub struct Proc {
    pub name: String,
    pub child: Child,
    pub stderr: PathBuf,
    pub stdout: PathBuf,
}

impl Proc {
    /// Runs `coflyers ARGS` from the repository root (stdout and stderr to files in `dir`).
    pub fn spawn_args(name: &str, dir: &Path, args: &[String]) -> Proc {
        Self::spawn(name, dir, args)
    }

    fn spawn(name: &str, dir: &Path, args: &[String]) -> Proc {
        let stderr = dir.join(format!("{name}.stderr"));
        let stdout = dir.join(format!("{name}.stdout"));
        let child = Command::new(env!("CARGO_BIN_EXE_coflyers"))
            .current_dir(repo())
            .args(args)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).unwrap())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {name}: {e}"));
        Proc {
            name: name.to_string(),
            child,
            stderr,
            stdout,
        }
    }

    /// Its stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Its stdout so far.
    pub fn output(&self) -> String {
        std::fs::read_to_string(&self.stdout).unwrap_or_default()
    }

    /// SIGKILL.
    pub fn kill9(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM (a clean stop).
    pub fn term(&mut self) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
    }

    /// Waits for the exit, at most `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let end = Instant::now() + timeout;
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            if Instant::now() > end {
                panic!(
                    "{} did not exit in {timeout:?}; stderr:\n{}",
                    self.name,
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// True while it runs.
    pub fn running(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill9();
    }
}

/// How a test fleet reaches its bridge.
#[derive(Clone, Copy, Debug)]
pub enum Link {
    Shm,
    /// Our framing on loopback: commander port, bridge port.
    Udp(u16, u16),
    /// The original CoFlyers package on loopback with this state base port.
    Coflyers(u16),
}

/// Two loopback UDP ports that were free just now (the kernel picks them, so parallel test
/// processes do not collide); `slot` is kept for readability at the call sites.
pub fn ports(slot: u16) -> (u16, u16) {
    let _ = slot;
    let a = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let b = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    (
        a.local_addr().unwrap().port(),
        b.local_addr().unwrap().port(),
    )
}

/// A CoFlyers-package state base port whose whole plan for drones `0..n` is free just now:
/// state `base + 2i`, bridge `base + 2i + 1`, battery `base + 1000 + 2i`.
pub fn coflyers_base(n: u16) -> u16 {
    let start = 33000 + (std::process::id() % 2000) as u16 * 11;
    for k in 0..400u16 {
        let base = 33000 + (start - 33000 + k * 97) % 20000;
        let needed = (0..n).flat_map(|i| [base + 2 * i, base + 2 * i + 1, base + 1000 + 2 * i]);
        let held: Vec<_> = needed
            .map(|p| std::net::UdpSocket::bind(("127.0.0.1", p)))
            .collect();
        if held.iter().all(|s| s.is_ok()) {
            return base;
        }
    }
    panic!("no free CoFlyers port plan for {n} drones");
}

/// One flight: a temporary directory with the fleet file, the key, the log and the socket.
pub struct Flight {
    pub dir: tempfile::TempDir,
    pub fleet_file: PathBuf,
    pub socket: PathBuf,
    pub log: PathBuf,
    pub bridges: Vec<Proc>,
    pub commander: Option<Proc>,
    /// The scenario both sides fly and its `--set` arguments (default: [`scenario`] with
    /// [`SCENARIO_SET`]).
    pub scenario: PathBuf,
    pub scenario_set: Vec<String>,
    tag: String,
}

impl Flight {
    /// Writes a fleet file with `fleets` = (name, drones, link); iceoryx2 service names are
    /// made unique per test process and test.
    pub fn new(test: &str, fleets: &[(&str, &str, Link)]) -> Flight {
        let dir = tempfile::tempdir().unwrap();
        let tag = format!("{test}-{}", std::process::id());
        let key = dir.path().join("test.key");
        std::fs::write(&key, format!("{}\n", "5a".repeat(32))).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
        let mut text = format!("[commander]\nname = \"{tag}\"\n");
        for (name, drones, link) in fleets {
            text += &format!(
                "\n[[fleet]]\nname = \"{tag}-{name}\"\nbridge = \"sim\"\ndrones = \"{drones}\"\n"
            );
            match link {
                Link::Shm => text += "link = \"iceoryx2\"\n",
                Link::Udp(c, b) => {
                    text += &format!(
                        "link = \"udp\"\ncommander_addr = \"127.0.0.1:{c}\"\nbridge_addr = \"127.0.0.1:{b}\"\nkey_file = \"test.key\"\n"
                    )
                }
                Link::Coflyers(base) => {
                    text += &format!(
                        "link = \"coflyers-udp\"\nlocal_ip = \"127.0.0.1\"\npeer_ips = [\"127.0.0.1\"]\nstate_base_port = {base}\nbattery_base_port = {}\nangles = \"radians\"\nbattery = \"percent\"\n",
                        base + 1000
                    )
                }
            }
        }
        let fleet_file = dir.path().join("fleet.toml");
        std::fs::File::create(&fleet_file)
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
        Flight {
            socket: dir.path().join("ctl.sock"),
            log: dir.path().join("flight.cflog"),
            fleet_file,
            dir,
            bridges: Vec::new(),
            commander: None,
            scenario: scenario(),
            scenario_set: SCENARIO_SET.iter().map(|s| s.to_string()).collect(),
            tag,
        }
    }

    /// The fleet file's name of test fleet `name`.
    pub fn fleet_name(&self, name: &str) -> String {
        format!("{}-{name}", self.tag)
    }

    /// Starts `coflyers bridge sim` for fleet `name` with extra arguments.
    pub fn start_bridge(&mut self, name: &str, extra: &[&str]) {
        let file = self.fleet_file.clone();
        self.start_bridge_from(&file, name, extra);
    }

    /// Writes another fleet file `file_name` (for a bridge that sees other addresses).
    pub fn write_file(&self, file_name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(file_name);
        std::fs::write(&p, text.replace("TAG", &self.tag)).unwrap();
        p
    }

    /// Starts `coflyers bridge sim` for fleet `name` of the fleet file `file`.
    pub fn start_bridge_from(&mut self, file: &Path, name: &str, extra: &[&str]) {
        let mut args: Vec<String> = vec![
            "bridge".into(),
            "sim".into(),
            file.display().to_string(),
            "--fleet".into(),
            self.fleet_name(name),
            "--scenario".into(),
            self.scenario.display().to_string(),
            "--quiet".into(),
        ];
        args.extend(self.scenario_set.iter().cloned());
        args.extend(extra.iter().map(|s| s.to_string()));
        let p = Proc::spawn(&format!("bridge-{name}"), self.dir.path(), &args);
        self.bridges.push(p);
    }

    /// Starts `coflyers fly` with extra arguments.
    pub fn start_commander(&mut self, extra: &[&str]) {
        let mut args: Vec<String> = vec![
            "fly".into(),
            self.fleet_file.display().to_string(),
            self.scenario.display().to_string(),
            "--socket".into(),
            self.socket.display().to_string(),
            "--log".into(),
            self.log.display().to_string(),
            "--realtime".into(),
            "off".into(),
            "--quiet".into(),
        ];
        args.extend(self.scenario_set.iter().cloned());
        args.extend(extra.iter().map(|s| s.to_string()));
        self.commander = Some(Proc::spawn("commander", self.dir.path(), &args));
    }

    /// A control client, once the commander's socket accepts (at most 30 s).
    pub fn client(&mut self) -> ControlClient {
        let end = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok(mut c) = ControlClient::connect(&self.socket) {
                c.set_timeout(Some(Duration::from_secs(10))).unwrap();
                return c;
            }
            let c = self.commander.as_mut().expect("no commander");
            if !c.running() {
                panic!("the commander exited:\n{}", c.log());
            }
            if Instant::now() > end {
                panic!("no control socket after 30 s:\n{}", c.log());
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Polls the status until `ok` holds (at most `timeout`), and returns it.
    pub fn wait_status(
        &mut self,
        what: &str,
        timeout: Duration,
        ok: impl Fn(&Status) -> bool,
    ) -> Status {
        let end = Instant::now() + timeout;
        let mut client = self.client();
        loop {
            let s = client.status().unwrap();
            if ok(&s) {
                return s;
            }
            if Instant::now() > end {
                panic!(
                    "timed out waiting for: {what}\nlast status: {s:#?}\ncommander:\n{}\nbridges:\n{}",
                    self.commander.as_ref().map(|c| c.log()).unwrap_or_default(),
                    self.bridges
                        .iter()
                        .map(|b| b.log())
                        .collect::<Vec<_>>()
                        .join("\n---\n")
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// `coflyers ctl --socket S ARGS` as the operator types it, asserting success; its output.
    pub fn ctl(&self, args: &[&str]) -> String {
        let out = Command::new(env!("CARGO_BIN_EXE_coflyers"))
            .current_dir(repo())
            .arg("ctl")
            .arg("--socket")
            .arg(&self.socket)
            .args(args)
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.status.success(), "coflyers ctl {args:?}: {text}");
        text
    }

    /// The drones' rows of the flight log's last tick (what the commander last saw: after a
    /// mission, the process has exited and its socket is gone).
    pub fn final_rows(&self) -> Vec<coflyers_commander::log::record::DroneTick> {
        let (_, mut reader) = coflyers_commander::log::FlightLogReader::open(&self.log).unwrap();
        let mut last = Vec::new();
        while let Some(f) = reader.next_frame().unwrap() {
            if let coflyers_commander::log::Frame::Tick(rec) = f {
                last = rec.drones().to_vec();
            }
        }
        last
    }

    /// Every row of [`Flight::final_rows`] is idle, on the ground, with a fresh pose.
    pub fn assert_landed(&self) -> Vec<coflyers_commander::log::record::DroneTick> {
        let rows = self.final_rows();
        assert!(!rows.is_empty(), "no tick logged");
        for r in &rows {
            assert!(
                r.mode == 0 && r.observation.position_m[2] < 0.15 && r.pose_age_s < 1.0,
                "drone {} not landed: mode {}, z {}, pose age {} s",
                r.observation.id,
                r.mode,
                r.observation.position_m[2],
                r.pose_age_s
            );
        }
        rows
    }

    /// Asks the commander to stop through the control socket, waits for it and returns the
    /// run report it printed (JSON).
    /// A commander that already ended by itself (a mission that landed) is just waited for.
    pub fn shutdown(&mut self) -> serde_json::Value {
        if self.commander.as_mut().unwrap().running() {
            let mut client = self.client();
            // It may end by itself in between (a mission): its exit is checked below.
            let _ = client.shutdown();
        }
        self.finish(Duration::from_secs(30))
    }

    /// Waits (at most `timeout`) for the commander to exit by itself, asserts exit 0 and returns
    /// the run report it printed (JSON).
    pub fn finish(&mut self, timeout: Duration) -> serde_json::Value {
        let c = self.commander.as_mut().unwrap();
        let status = c.wait(timeout);
        assert!(status.success(), "commander failed: {status}\n{}", c.log());
        let out = c.output();
        let line = out
            .lines()
            .last()
            .unwrap_or_else(|| panic!("no report:\n{}", c.log()));
        serde_json::from_str(line).unwrap_or_else(|e| panic!("report `{line}`: {e}"))
    }
}

/// Seconds of a status' drones that are not lost.
pub fn alive(s: &Status) -> usize {
    s.drones
        .iter()
        .filter(|d| !d.lost && d.pose_age_s.is_some())
        .count()
}
