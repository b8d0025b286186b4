//! `coflyers studio` as a user runs it: the generated token off loopback, the CLI's own
//! message for a refused value, and the page in real headless Chromium (Selenium from PyPI
//! driving Debian's chromium and chromedriver): a run watched live, a GIF rendered, and a
//! commander flying virtual drones attached and landed from the flight page.

mod flight;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use flight::{Flight, Link, Proc, repo, scenario};

/// `coflyers studio ARGS` from the repository root, killed on drop.
struct StudioProc {
    child: Child,
    url: String,
    /// Kept open so the studio's later output does not hit a closed pipe.
    _stdout: BufReader<std::process::ChildStdout>,
}

impl StudioProc {
    fn start(args: &[&str]) -> StudioProc {
        let mut child = Command::new(env!("CARGO_BIN_EXE_coflyers"))
            .current_dir(repo())
            .arg("studio")
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawning coflyers studio");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let url = line
            .trim()
            .strip_prefix("coflyers studio: open ")
            .unwrap_or_else(|| panic!("first line: {line:?}"))
            .to_string();
        StudioProc {
            child,
            url,
            _stdout: out,
        }
    }

    fn addr(&self) -> SocketAddr {
        let rest = self.url.strip_prefix("http://").unwrap();
        let host = rest.split('/').next().unwrap();
        let port: u16 = host.rsplit(':').next().unwrap().parse().unwrap();
        SocketAddr::from(([127, 0, 0, 1], port))
    }
}

impl Drop for StudioProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP/1.0 request; (status, body).
fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&str>) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut req = format!("{method} {path} HTTP/1.0\r\nHost: localhost\r\n");
    if let Some(b) = body {
        req += &format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{b}",
            b.len()
        );
    } else {
        req += "\r\n";
    }
    s.write_all(req.as_bytes()).unwrap();
    let mut raw = String::new();
    s.read_to_string(&mut raw).unwrap();
    let status = raw.split_whitespace().nth(1).unwrap().parse().unwrap();
    let body = raw
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (status, body)
}

#[test]
fn off_loopback_a_token_is_generated_printed_and_required() {
    let s = StudioProc::start(&["--bind", "0.0.0.0:0"]);
    let token = s
        .url
        .split_once("?token=")
        .expect("the URL carries the token")
        .1
        .to_string();
    assert_eq!(token.len(), 32, "{}", s.url);
    assert!(token.bytes().all(|b| b.is_ascii_hexdigit()));
    assert_eq!(http(s.addr(), "GET", "/", None).0, 401);
    assert_eq!(http(s.addr(), "GET", "/api/scenarios", None).0, 401);
    let (status, page) = http(s.addr(), "GET", &format!("/?token={token}"), None);
    assert_eq!(status, 200);
    assert!(page.contains("coflyers studio"));
    let (status, _) = http(
        s.addr(),
        "GET",
        &format!("/api/scenarios?token={token}"),
        None,
    );
    assert_eq!(status, 200);
}

#[test]
fn a_refused_value_gets_the_message_coflyers_sim_prints() {
    let runs = tempfile::tempdir().unwrap();
    let sim = Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(repo())
        .args([
            "sim",
            "configs/pso.toml",
            "--set",
            "swarm.pso.c_local=1000",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!sim.status.success());
    let cli = String::from_utf8_lossy(&sim.stderr);
    let cli = cli
        .lines()
        .find_map(|l| l.strip_prefix("error: "))
        .expect("an error line")
        .to_string();
    let runs_arg = runs.path().display().to_string();
    let s = StudioProc::start(&[
        "--bind",
        "127.0.0.1:0",
        "--configs",
        "configs",
        "--runs",
        &runs_arg,
    ]);
    let body = r#"{"source":{"kind":"shipped","name":"pso.toml"},"set":[{"key":"swarm.pso.c_local","value":"1000"}]}"#;
    let (status, reply) = http(s.addr(), "POST", "/api/sim/start", Some(body));
    assert_eq!(status, 400, "{reply}");
    let v: serde_json::Value = serde_json::from_str(&reply).unwrap();
    assert_eq!(v["error"].as_str().unwrap(), cli);
}

/// target/studio-screenshots/.
fn screenshots() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target"));
    target.join("studio-screenshots")
}

/// Runs the browser script in `mode` with `args`; panics with its output on failure.
fn browser(mode: &str, url: &str, args: &[&str]) {
    assert!(
        std::path::Path::new("/usr/bin/chromium").exists()
            && std::path::Path::new("/usr/bin/chromedriver").exists(),
        "the browser tests need Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)"
    );
    let py = coflyers_testkit::python::python_with("selenium", "selenium==4.49.0");
    let script = repo().join("core/studio/tests/browser/studio_browser.py");
    let out = Command::new(py)
        .arg(&script)
        .arg(mode)
        .arg(url)
        .arg(screenshots())
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(
        out.status.success() && text.contains("PASS"),
        "browser test `{mode}` failed:\n{text}"
    );
}

#[test]
fn in_chromium_a_run_is_watched_live_and_rendered() {
    let runs = tempfile::tempdir().unwrap();
    let runs_arg = runs.path().display().to_string();
    let s = StudioProc::start(&["--bind", "127.0.0.1:0", "--runs", &runs_arg]);
    browser("simulate", &s.url, &[]);
    let run = std::fs::read_dir(runs.path())
        .unwrap()
        .flatten()
        .next()
        .expect("a run directory")
        .path();
    assert!(
        run.join("animation.gif").is_file(),
        "the studio rendered the GIF into the run directory"
    );
}

#[test]
fn in_chromium_the_flight_page_lands_a_flying_commander() {
    let mut f = Flight::new("studio", &[("v", "0-15", Link::Shm)]);
    f.start_bridge("v", &["--airborne"]);
    // No --socket: the commander listens at its name's default socket, as the page attaches.
    let name = f.fleet_file.clone();
    let args: Vec<String> = [
        "fly",
        &name.display().to_string(),
        &scenario().display().to_string(),
        "--log",
        &f.log.display().to_string(),
        "--realtime",
        "off",
        "--quiet",
        "--airborne",
        "--set",
        "number=16",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let commander = Proc::spawn_args("commander", f.dir.path(), &args);
    let tag = std::fs::read_to_string(&f.fleet_file).unwrap();
    let tag = tag
        .lines()
        .find_map(|l| l.strip_prefix("name = \""))
        .unwrap()
        .trim_end_matches('"')
        .to_string();
    let s = StudioProc::start(&["--bind", "127.0.0.1:0"]);
    browser("flight", &s.url, &[&tag, "16"]);
    drop(commander);
}
