//! The control plane over a real Unix socket: a recording `ControlApi` behind the server, the
//! typed client and raw JSON lines (documented requests, garbage, over-long lines, clients
//! that vanish mid-line), socket permissions, stale and live sockets.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use coflyers_commander::control::api::{
    ControlApi, DroneStatus, Drones, FleetStatus, FlightCommand, PluginRequest, Status,
};
use coflyers_commander::control::{
    ControlClient, ControlError, ControlServer, MAX_LINE_BYTES, Response, default_socket_path,
};

#[derive(Default)]
struct Recorder {
    calls: Mutex<Vec<String>>,
}

impl Recorder {
    fn calls(&self) -> Vec<String> {
        self.calls.lock().unwrap().clone()
    }
    fn push(&self, s: String) {
        self.calls.lock().unwrap().push(s);
    }
}

fn status() -> Status {
    Status {
        protocol_version: coflyers_commander::control::PROTOCOL_VERSION,
        rate_hz: 500.0,
        ticks: 1234,
        overruns: 2,
        realtime: false,
        lateness_us_p50: 10.0,
        lateness_us_p99: 80.0,
        lateness_us_max: 900.0,
        tick_us_p50: 20.0,
        tick_us_p99: 40.0,
        tick_us_max: 95.0,
        plugin: "vasarhelyi".into(),
        plugin_generation: 1,
        faults: 0,
        drones: vec![DroneStatus {
            id: 3,
            fleet: "sim".into(),
            mode: "algorithm".into(),
            pose_age_s: Some(0.004),
            lost: false,
            position_m: [1.0, 2.0, 0.7],
            battery_frac: None,
            bridge_flags: vec!["flying".into()],
            rejected_states: 2,
        }],
        fleets: vec![FleetStatus {
            name: "sim".into(),
            link: "shm".into(),
            peer: "alive".into(),
            sent: 10,
            accepted: 9,
            rejected: 1,
            malformed: 0,
            forged: 0,
            replayed: 0,
            stale: 1,
            invalid: 0,
            foreign: 0,
        }],
    }
}

impl ControlApi for Recorder {
    fn status(&self) -> Status {
        self.push("status".into());
        status()
    }
    fn swap(&self, r: &PluginRequest) -> Result<u32, String> {
        self.push(format!("swap {} {:?} {}", r.plugin, r.params, r.handover));
        if r.plugin == "missing" {
            Err("no plugin named `missing`".into())
        } else {
            Ok(7)
        }
    }
    fn set_params(&self, p: &[(String, f64)]) -> Result<(), String> {
        self.push(format!("set_params {p:?}"));
        Ok(())
    }
    fn flight(&self, c: FlightCommand, d: &Drones) -> Result<(), String> {
        self.push(format!("flight {c:?} {d:?}"));
        Ok(())
    }
    fn shutdown(&self) -> Result<(), String> {
        self.push("shutdown".into());
        Ok(())
    }
}

fn serve(dir: &Path) -> (PathBuf, Arc<Recorder>, ControlServer) {
    let path = dir.join("cmd.sock");
    let api = Arc::new(Recorder::default());
    let server = ControlServer::bind(&path, api.clone()).unwrap();
    (path, api, server)
}

/// A raw line connection.
struct Raw {
    w: UnixStream,
    r: BufReader<UnixStream>,
}

impl Raw {
    fn connect(path: &Path) -> Self {
        let w = UnixStream::connect(path).unwrap();
        w.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let r = BufReader::new(w.try_clone().unwrap());
        Self { w, r }
    }
    fn send(&mut self, bytes: &[u8]) {
        self.w.write_all(bytes).unwrap();
    }
    fn response(&mut self) -> Response {
        let mut line = String::new();
        self.r.read_line(&mut line).unwrap();
        assert!(line.ends_with('\n'), "no full response line: {line:?}");
        serde_json::from_str(&line).unwrap()
    }
    fn ask(&mut self, line: &str) -> Response {
        self.send(format!("{line}\n").as_bytes());
        self.response()
    }
}

#[test]
fn typed_client_calls_reach_the_api() {
    let dir = tempfile::tempdir().unwrap();
    let (path, api, _server) = serve(dir.path());
    let mut c = ControlClient::connect(&path).unwrap();
    assert_eq!(c.status().unwrap(), status());
    let req = PluginRequest {
        plugin: "template".into(),
        params: vec![("v_flock".into(), 1.5)],
        handover: true,
    };
    assert_eq!(c.swap(&req).unwrap(), 7);
    c.set_params(&[("height".into(), 2.0)]).unwrap();
    c.flight(FlightCommand::Land, &Drones::All).unwrap();
    c.flight(FlightCommand::Hover, &Drones::Ids(vec![1, 2]))
        .unwrap();
    let err = c
        .swap(&PluginRequest {
            plugin: "missing".into(),
            params: vec![],
            handover: false,
        })
        .unwrap_err();
    assert!(matches!(err, ControlError::Remote { .. }));
    assert!(
        err.to_string().contains("no plugin named `missing`"),
        "{err}"
    );
    c.shutdown().unwrap();
    assert_eq!(
        api.calls(),
        [
            "status",
            "swap template [(\"v_flock\", 1.5)] true",
            "set_params [(\"height\", 2.0)]",
            "flight Land All",
            "flight Hover Ids([1, 2])",
            "swap missing [] false",
            "shutdown",
        ]
    );
}

#[test]
fn documented_json_lines_get_documented_responses() {
    let dir = tempfile::tempdir().unwrap();
    let (path, api, _server) = serve(dir.path());
    let mut raw = Raw::connect(&path);
    let r = raw.ask(r#"{"op":"status"}"#);
    assert!(r.ok && r.error.is_none());
    let result = r.result.unwrap();
    assert_eq!(result["rate_hz"], 500.0);
    assert_eq!(result["drones"][0]["id"], 3);
    let r = raw.ask(r#"{"op":"swap","plugin":"template","params":[["k",1.0]],"handover":false}"#);
    assert_eq!((r.ok, r.result), (true, Some(serde_json::json!(7))));
    let r = raw.ask(r#"{"op":"set_params","params":[["k",1.0]]}"#);
    assert!(r.ok);
    let r = raw.ask(r#"{"op":"flight","command":"land","drones":"all"}"#);
    assert!(r.ok);
    let r = raw.ask(r#"{"op":"flight","command":"emergency","drones":{"ids":[1,2]}}"#);
    assert!(r.ok);
    let r = raw.ask(r#"{"op":"swap","plugin":"missing"}"#);
    assert!(!r.ok);
    assert_eq!(r.error.as_deref(), Some("swap: no plugin named `missing`"));
    let r = raw.ask(r#"{"op":"shutdown"}"#);
    assert!(r.ok);
    // Several requests in one write are answered in order.
    raw.send(
        b"{\"op\":\"status\"}\n{\"op\":\"flight\",\"command\":\"takeoff\",\"drones\":\"all\"}\n",
    );
    assert!(raw.response().result.unwrap()["ticks"] == 1234);
    let r = raw.response();
    // `"result":null` reads back as no result.
    assert!(r.ok && r.result.is_none() && r.error.is_none());
    assert_eq!(
        api.calls(),
        [
            "status",
            "swap template [(\"k\", 1.0)] false",
            "set_params [(\"k\", 1.0)]",
            "flight Land All",
            "flight Emergency Ids([1, 2])",
            "swap missing [] false",
            "shutdown",
            "status",
            "flight Takeoff All",
        ]
    );
}

#[test]
fn garbage_gets_errors_naming_the_problem_and_the_server_survives() {
    let dir = tempfile::tempdir().unwrap();
    let (path, api, _server) = serve(dir.path());
    let mut raw = Raw::connect(&path);
    let cases: [(&str, &str); 7] = [
        ("hello", "expected value"),
        ("{}", "missing field `op`"),
        (r#"{"op":"fly"}"#, "unknown variant `fly`"),
        (
            r#"{"op":"flight","command":"land"}"#,
            "missing field `drones`",
        ),
        (
            r#"{"op":"flight","command":"loop","drones":"all"}"#,
            "unknown variant `loop`",
        ),
        (
            r#"{"op":"set_params","params":[["k","x"]]}"#,
            "invalid type",
        ),
        (r#"[1,2,3]"#, "malformed request"),
    ];
    for (line, want) in cases {
        let r = raw.ask(line);
        assert!(!r.ok, "{line}");
        let e = r.error.unwrap();
        assert!(e.starts_with("malformed request"), "{line}: {e}");
        assert!(e.contains(want), "{line}: {e}");
    }
    raw.send(b"\xff\xfe{\n");
    let r = raw.response();
    assert!(!r.ok && r.error.unwrap().contains("not UTF-8"));
    // Blank lines are ignored; the connection still works.
    raw.send(b"\n  \n");
    assert!(raw.ask(r#"{"op":"status"}"#).ok);
    assert_eq!(api.calls(), ["status"]);
}

#[test]
fn clients_vanishing_mid_line_or_mid_reply_do_not_hurt_the_server() {
    let dir = tempfile::tempdir().unwrap();
    let (path, api, _server) = serve(dir.path());
    {
        let mut s = UnixStream::connect(&path).unwrap();
        s.write_all(br#"{"op":"swap","plugin":"templ"#).unwrap();
    } // dropped mid-line
    {
        let mut s = UnixStream::connect(&path).unwrap();
        s.write_all(b"{\"op\":\"status\"}\n").unwrap();
        s.shutdown(std::net::Shutdown::Both).unwrap();
    } // gone before reading its reply
    let mut c = ControlClient::connect(&path).unwrap();
    assert_eq!(c.status().unwrap().ticks, 1234);
    // The half line never became a call; the vanished status may or may not have run.
    let calls = api.calls();
    assert!(!calls.iter().any(|c| c.starts_with("swap")), "{calls:?}");
    assert_eq!(calls.last().map(String::as_str), Some("status"));
}

#[test]
fn an_over_long_line_is_refused_and_the_connection_closed() {
    let dir = tempfile::tempdir().unwrap();
    let (path, api, _server) = serve(dir.path());
    let mut raw = Raw::connect(&path);
    let big = vec![b'a'; MAX_LINE_BYTES + 10];
    let w = raw.w.try_clone().unwrap();
    let writer = std::thread::spawn(move || {
        let mut w = w;
        let _ = w.write_all(&big);
    });
    let r = raw.response();
    assert!(!r.ok && r.error.unwrap().contains("longer than"));
    let mut rest = Vec::new();
    raw.r
        .read_to_end(&mut rest)
        .expect("the server closes the connection");
    assert!(rest.is_empty());
    writer.join().unwrap();
    assert!(Raw::connect(&path).ask(r#"{"op":"status"}"#).ok);
    assert_eq!(api.calls(), ["status"]);
}

#[test]
fn many_clients_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let (path, api, _server) = serve(dir.path());
    let threads: Vec<_> = (0..4)
        .map(|k| {
            let path = path.clone();
            std::thread::spawn(move || {
                let mut c = ControlClient::connect(&path).unwrap();
                for _ in 0..25 {
                    c.flight(FlightCommand::Hover, &Drones::Ids(vec![k]))
                        .unwrap();
                }
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    let calls = api.calls();
    assert_eq!(calls.len(), 100);
    for k in 0..4 {
        let want = format!("flight Hover Ids([{k}])");
        assert_eq!(calls.iter().filter(|c| **c == want).count(), 25);
    }
}

#[test]
fn socket_is_private_stale_sockets_are_replaced_live_ones_refused() {
    let dir = tempfile::tempdir().unwrap();
    let nested = dir.path().join("run").join("coflyers");
    let path = nested.join("cmd.sock");
    let api: Arc<dyn ControlApi> = Arc::new(Recorder::default());
    let server = ControlServer::bind(&path, api.clone()).unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let dir_mode = std::fs::metadata(&nested).unwrap().permissions().mode() & 0o777;
    assert_eq!(dir_mode, 0o700);

    // A live server holds the path: refused, naming it.
    let err = ControlServer::bind(&path, api.clone())
        .err()
        .expect("must refuse");
    assert!(matches!(err, ControlError::InUse { .. }));
    assert!(err.to_string().contains(path.to_str().unwrap()), "{err}");
    // The refusal did not disturb the live server.
    let mut client = ControlClient::connect(&path).unwrap();
    assert!(client.status().is_ok());

    // Stopping closes connected clients and removes the socket.
    drop(server);
    assert!(!path.exists());
    assert!(matches!(
        client.status(),
        Err(ControlError::Closed { .. } | ControlError::Io { .. })
    ));

    // A stale socket file (its listener gone, as after a crash) is replaced.
    drop(UnixListener::bind(&path).unwrap());
    assert!(path.exists());
    let server = ControlServer::bind(&path, api.clone()).unwrap();
    assert!(ControlClient::connect(&path).unwrap().status().is_ok());
    drop(server);

    // Something that is not a socket is never deleted.
    std::fs::write(&path, b"precious").unwrap();
    let err = ControlServer::bind(&path, api).err().expect("must refuse");
    assert!(matches!(err, ControlError::NotASocket { .. }));
    assert!(err.to_string().contains(path.to_str().unwrap()));
    assert_eq!(std::fs::read(&path).unwrap(), b"precious");
}

#[test]
fn default_socket_path_follows_xdg_runtime_dir() {
    let p = default_socket_path("lab");
    assert_eq!(p.file_name().unwrap(), "lab.sock");
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => assert_eq!(p, Path::new(&d).join("coflyers").join("lab.sock")),
        _ => {
            let uid = unsafe { libc::getuid() };
            assert_eq!(p, PathBuf::from(format!("/tmp/coflyers-{uid}/lab.sock")));
        }
    }
}

fn chown(path: &Path, uid: u32) {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path; lchown does not follow a symlink.
    assert_eq!(unsafe { libc::lchown(c.as_ptr(), uid, u32::MAX) }, 0);
}

fn is_root() -> bool {
    // SAFETY: no preconditions.
    unsafe { libc::geteuid() == 0 }
}

fn refused(err: ControlError, path: &Path, says: &str) {
    assert!(matches!(err, ControlError::Unsafe { .. }), "{err:?}");
    let text = err.to_string();
    assert!(text.contains(path.to_str().unwrap()), "{text}");
    assert!(text.contains(says), "{text}");
}

/// The hijack of issue 16: another user pre-creates the socket directory world-writable (or
/// owns it) and swaps the socket; both the commander and `ctl` must refuse it.
#[test]
fn a_socket_directory_open_to_others_or_not_ours_is_refused_by_server_and_client() {
    let api: Arc<dyn ControlApi> = Arc::new(Recorder::default());
    let root = tempfile::tempdir().unwrap();

    // World-writable (what the attacker pre-creates as /tmp/coflyers-<uid>).
    let open = root.path().join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let err = ControlServer::bind(&open.join("cmd.sock"), api.clone())
        .err()
        .expect("a world-writable directory must be refused");
    refused(err, &open, "mode 0777");
    assert!(!open.join("cmd.sock").exists());

    // Group-writable is refused too.
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o770)).unwrap();
    let err = ControlServer::bind(&open.join("cmd.sock"), api.clone()).err();
    refused(
        err.expect("group-writable refused"),
        &open,
        "writable by group or others",
    );

    // A symlink in place of the directory.
    let private = root.path().join("private");
    std::fs::create_dir(&private).unwrap();
    let link = root.path().join("link");
    std::os::unix::fs::symlink(&private, &link).unwrap();
    let err = ControlServer::bind(&link.join("cmd.sock"), api.clone()).err();
    refused(err.expect("symlink refused"), &link, "not a directory");

    // The client refuses a socket whose directory became writable by others after binding.
    let served = root.path().join("served");
    let path = served.join("cmd.sock");
    let server = ControlServer::bind(&path, api.clone()).unwrap();
    assert!(ControlClient::connect(&path).unwrap().status().is_ok());
    std::fs::set_permissions(&served, std::fs::Permissions::from_mode(0o777)).unwrap();
    let err = ControlClient::connect(&path)
        .err()
        .expect("client must refuse");
    refused(err, &served, "mode 0777");
    drop(server);

    if !is_root() {
        eprintln!("not root: the ownership cases need chown and are skipped");
        return;
    }
    // A directory owned by another user, even with mode 0700.
    let theirs = root.path().join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o700)).unwrap();
    chown(&theirs, 65534);
    let err = ControlServer::bind(&theirs.join("cmd.sock"), api.clone()).err();
    refused(
        err.expect("foreign dir refused"),
        &theirs,
        "owned by uid 65534",
    );

    // A socket file owned by another user inside our directory is neither used nor removed.
    let ours = root.path().join("ours");
    std::fs::create_dir(&ours).unwrap();
    std::fs::set_permissions(&ours, std::fs::Permissions::from_mode(0o700)).unwrap();
    let sock = ours.join("cmd.sock");
    let planted = UnixListener::bind(&sock).unwrap();
    chown(&sock, 65534);
    let err = ControlServer::bind(&sock, api.clone()).err();
    refused(
        err.expect("foreign socket refused"),
        &sock,
        "owned by uid 65534",
    );
    let err = ControlClient::connect(&sock)
        .err()
        .expect("client refuses it");
    refused(err, &sock, "owned by uid 65534");
    assert!(sock.exists());
    drop(planted);
}

#[test]
fn a_missing_socket_directory_is_created_0700() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("a").join("b");
    let api: Arc<dyn ControlApi> = Arc::new(Recorder::default());
    let server = ControlServer::bind(&dir.join("cmd.sock"), api).unwrap();
    for d in [root.path().join("a"), dir.clone()] {
        let mode = std::fs::metadata(&d).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700, "{}", d.display());
    }
    drop(server);
}

/// Issue 16 item 5: with the socket file removed mid-flight, shutdown used to wait for ever
/// on the accept thread (the wake-up connect had nowhere to go).
#[test]
fn shutdown_returns_when_the_socket_file_was_removed() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _api, server) = serve(dir.path());
    let mut c = ControlClient::connect(&path).unwrap();
    assert!(c.status().is_ok());
    std::fs::remove_file(&path).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        server.shutdown();
        tx.send(()).unwrap();
    });
    // A hang guard, not a speed assertion: shutdown must return at all.
    rx.recv_timeout(Duration::from_secs(60))
        .expect("shutdown hung with the socket file gone");
    assert!(c.status().is_err(), "the open connection was closed");
}

fn threads() -> usize {
    std::fs::read_dir("/proc/self/task").unwrap().count()
}

/// Issue 16 item 12: 200 idle connections used to cost 200 threads.
#[test]
fn idle_connections_are_bounded_and_one_more_is_told_why() {
    use coflyers_commander::control::server::MAX_CLIENTS;
    let dir = tempfile::tempdir().unwrap();
    let (path, _api, server) = serve(dir.path());
    let before = threads();
    let mut conns: Vec<Raw> = (0..MAX_CLIENTS).map(|_| Raw::connect(&path)).collect();
    // Each admitted connection answers (so its thread runs).
    for c in &mut conns {
        assert!(c.ask(r#"{"op":"status"}"#).ok);
    }
    let mut refused_n = 0;
    for _ in 0..(200 - MAX_CLIENTS) {
        let mut extra = Raw::connect(&path);
        let r = extra.response();
        assert!(!r.ok);
        assert!(
            r.error
                .as_deref()
                .unwrap()
                .contains("too many control connections"),
            "{r:?}"
        );
        refused_n += 1;
    }
    assert_eq!(refused_n, 200 - MAX_CLIENTS);
    assert_eq!(server.open_connections(), MAX_CLIENTS);
    let grown = threads().saturating_sub(before);
    assert!(
        grown <= MAX_CLIENTS,
        "{grown} threads for {MAX_CLIENTS} clients"
    );
    // Closing them frees the slots.
    drop(conns);
    let mut ok = false;
    for _ in 0..2000 {
        let mut c = Raw::connect(&path);
        if c.ask(r#"{"op":"status"}"#).ok {
            ok = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(ok, "a slot came free after the clients left");
}
