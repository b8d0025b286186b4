//! The built `coflyers-bridge-sim` binary: errors exit non-zero naming the fleet and place;
//! a run without a link lands its airborne drones on SIGTERM / SIGINT and exits 0.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_coflyers-bridge-sim");

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/vasarhelyi.toml")
}

/// A temp dir with `fleet.toml` holding `text` (`SCENARIO` replaced by the shipped scenario).
fn fleet_file(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fleet.toml");
    let text = text.replace("SCENARIO", &scenario().display().to_string());
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// Runs the binary to completion (bounded: killed after 10 s).
fn run(args: &[&str]) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("coflyers-bridge-sim {args:?} did not exit within 10 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

const SIM: &str = r#"
[[fleet]]
name = "virtual"
bridge = "sim"
link = "iceoryx2"
drones = "0-3"
[fleet.bridge_options]
scenario = "SCENARIO"
rate_hz = 50
"#;

#[test]
fn a_busy_bridge_port_exits_non_zero_naming_the_fleet_and_address() {
    // Hold the bridge's port so that its bind fails.
    let holder = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let busy = holder.local_addr().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("k.key");
    std::fs::write(&key, "ab".repeat(32)).unwrap();
    std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let text = format!(
        "[[fleet]]\nname = \"virtual\"\nbridge = \"sim\"\nlink = \"udp\"\ndrones = \"0-3\"\n\
         commander_addr = \"127.0.0.1:9\"\nbridge_addr = \"{busy}\"\nkey_file = \"k.key\"\n\
         [fleet.bridge_options]\nscenario = \"{}\"\n",
        scenario().display()
    );
    let path = dir.path().join("fleet.toml");
    std::fs::write(&path, text).unwrap();
    let out = run(&[path.to_str().unwrap(), "--fleet", "virtual"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("fleet `virtual`"), "{stderr}");
    assert!(stderr.contains(&busy.to_string()), "{stderr}");
    drop(holder);
}

#[test]
fn an_unknown_fleet_lists_the_fleets() {
    let (_dir, path) = fleet_file(SIM);
    let out = run(&[path.to_str().unwrap(), "--fleet", "real"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("no fleet `real` (the file has: virtual)"),
        "{stderr}"
    );
}

#[test]
fn config_errors_name_file_line_and_key() {
    // A bad bridge option.
    let (_dir, path) = fleet_file(&SIM.replace("rate_hz = 50", "rate_hz = 50\nspeed = 3"));
    let out = run(&[path.to_str().unwrap(), "--fleet", "virtual", "--no-link"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(&format!(
            "{}:10: fleet[0].bridge_options.speed (fleet `virtual`): unknown bridge option",
            path.display()
        )),
        "{stderr}"
    );
    // A fleet-file error.
    let (_dir, path) = fleet_file(&SIM.replace("\"0-3\"", "\"3-0\""));
    let out = run(&[path.to_str().unwrap(), "--fleet", "virtual", "--no-link"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(&format!(
            "{}:6: fleet[0].drones: reversed range",
            path.display()
        )),
        "{stderr}"
    );
    // A drone without an agent in the scenario, and a bad scenario override.
    let (_dir, path) = fleet_file(&SIM.replace("\"0-3\"", "\"60-64\""));
    let out = run(&[path.to_str().unwrap(), "--fleet", "virtual", "--no-link"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("fleet `virtual`: drone 64 has no agent in the scenario"),
        "{stderr}"
    );
    let (_dir, path) = fleet_file(SIM);
    let out = run(&[
        path.to_str().unwrap(),
        "--fleet",
        "virtual",
        "--no-link",
        "--set",
        "motion_model_type=jet",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("motion_model_type"), "{stderr}");
}

/// Spawns a `--no-link` airborne run, waits for its start-up line, sends `signal`, and checks
/// that it lands the four drones and exits 0.
fn stops_cleanly_on(signal: libc::c_int) {
    let (_dir, path) = fleet_file(SIM);
    let mut child = Command::new(BIN)
        .args([
            path.to_str().unwrap(),
            "--fleet",
            "virtual",
            "--no-link",
            "--airborne",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = Vec::new();
    let startup = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) if line.contains("virtual drones") => break line,
            Ok(line) => seen.push(line),
            Err(_) => {
                child.kill().unwrap();
                panic!("no start-up line within 10 s; stderr so far: {seen:?}");
            }
        }
    };
    assert!(
        startup.contains("fleet `virtual`: 4 virtual drones [0, 1, 2, 3]"),
        "{startup}"
    );
    // SAFETY: signalling our own child by its pid.
    let rc = unsafe { libc::kill(child.id() as libc::pid_t, signal) };
    assert_eq!(rc, 0);
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("did not stop within 60 s of signal {signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    reader.join().unwrap();
    let rest: Vec<String> = rx.try_iter().collect();
    assert!(status.success(), "{status:?}: {rest:?}");
    assert!(
        rest.iter()
            .any(|l| l.contains("stop requested: landing drones [0, 1, 2, 3]")),
        "{rest:?}"
    );
    let stopped = rest
        .iter()
        .find(|l| l.contains("stopped;"))
        .expect("a stop line");
    assert!(
        stopped.contains("flying 0") && stopped.contains("sim landed 4"),
        "{stopped}"
    );
}

#[test]
fn stops_cleanly_on_sigterm() {
    stops_cleanly_on(libc::SIGTERM);
}

#[test]
fn stops_cleanly_on_sigint() {
    stops_cleanly_on(libc::SIGINT);
}
