//! Hostile or careless use of `coflyers fly` and `coflyers replay` (issue 16), with the real
//! binary: bad `--duration-s` values are usage errors before start, `--log` never overwrites
//! a file without `--force`, a commander whose control socket was removed still stops on
//! SIGTERM, replay exits non-zero on a corrupt log naming the offset, and replay never loads a
//! library because a log names it.

mod flight;

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use flight::{Flight, Link, repo};

fn coflyers(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A commander with no bridge (its drones never heard) that stops after `seconds`; returns
/// its exit status and stderr.
fn fly_alone(f: &mut Flight, extra: &[&str]) -> (bool, String) {
    f.start_commander(extra);
    let c = f.commander.as_mut().unwrap();
    let status = c.wait(Duration::from_secs(120));
    (status.success(), c.log())
}

#[test]
fn bad_durations_are_usage_errors_before_anything_starts() {
    for bad in ["nan", "inf", "1e30", "-1", "0"] {
        let mut f = Flight::new("duration", &[("v", "0-3", Link::Shm)]);
        let arg = format!("--duration-s={bad}");
        let (ok, err) = fly_alone(&mut f, &[&arg]);
        assert!(!ok, "--duration-s {bad} was accepted");
        assert!(
            err.contains(&format!("--duration-s {bad}")) || err.contains("--duration-s"),
            "{err}"
        );
        assert!(err.contains("finite number of seconds"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!f.log.exists(), "a log was created for --duration-s {bad}");
    }
}

#[test]
fn log_refuses_to_overwrite_without_force_and_a_corrupt_log_fails_replay() {
    let mut f = Flight::new("overwrite", &[("v", "0-3", Link::Shm)]);
    std::fs::write(&f.log, b"precious").unwrap();
    let (ok, err) = fly_alone(&mut f, &["--duration-s", "1"]);
    assert!(!ok, "overwrote the log");
    assert!(err.contains("--force"), "{err}");
    assert!(err.contains(f.log.to_str().unwrap()), "{err}");
    assert_eq!(std::fs::read(&f.log).unwrap(), b"precious");

    let (ok, err) = fly_alone(&mut f, &["--duration-s", "1", "--force"]);
    assert!(ok, "{err}");
    let bytes = std::fs::read(&f.log).unwrap();
    assert_eq!(&bytes[..7], b"CFLYLOG");
    let log = f.log.to_str().unwrap().to_string();
    let out = coflyers(&["replay", &log]);
    assert!(out.status.success(), "{}", text(&out));

    // Flip a byte in the middle of the frames: corruption, rc != 0, the offset named.
    let mut bad = bytes.clone();
    let mid = bytes.len() - bytes.len() / 3;
    bad[mid] ^= 0x5a;
    let corrupt = f.dir.path().join("corrupt.cflog");
    std::fs::write(&corrupt, &bad).unwrap();
    let out = coflyers(&["replay", corrupt.to_str().unwrap()]);
    let t = text(&out);
    assert!(
        !out.status.success(),
        "a corrupt log replayed with rc 0: {t}"
    );
    assert!(t.contains("corrupt") && t.contains("byte "), "{t}");
    assert!(!t.contains("ends in a torn frame"), "{t}");
    // A cut inside the last frame is a torn tail: still rc 0.
    let cut = f.dir.path().join("cut.cflog");
    std::fs::write(&cut, &bytes[..bytes.len() - 3]).unwrap();
    let out = coflyers(&["replay", cut.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("torn"), "{}", text(&out));

    // A crafted header naming a library: replay refuses without loading it.
    let crafted = f.dir.path().join("crafted.cflog");
    rewrite_header(&f.log, &crafted, |h| {
        h["plugin"] = "/nonexistent/evil.so".into();
        h["plugin_identity"]["library_sha256"] = "00".repeat(32).into();
    });
    let out = coflyers(&["replay", crafted.to_str().unwrap()]);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(
        t.contains("replay does not load libraries the log names"),
        "{t}"
    );
    assert!(
        !t.contains("loading plugin"),
        "it tried to load the log's library: {t}"
    );
    // Naming some other file does not help: its hash differs.
    let other = f.fleet_file.to_str().unwrap().to_string();
    let out = coflyers(&["replay", crafted.to_str().unwrap(), "--plugin", &other]);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(t.contains(&format!("{other} has sha256")), "{t}");
}

/// Rewrites a flight log's JSON header (fixing its length and CRC), keeping the frames.
fn rewrite_header(from: &Path, to: &Path, edit: impl Fn(&mut serde_json::Value)) {
    let bytes = std::fs::read(from).unwrap();
    let len = u32::from_le_bytes(bytes[24..28].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[32..32 + len]).unwrap();
    edit(&mut header);
    let json = serde_json::to_vec(&header).unwrap();
    let mut out = bytes[..24].to_vec();
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(crc32(&json).to_le_bytes());
    out.extend(&json);
    out.extend(&bytes[32 + len..]);
    std::fs::write(to, out).unwrap();
}

/// CRC-32 (IEEE), bitwise: the log format's header checksum, written out independently.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Issue 16 item 5: with its control socket file removed mid-flight the commander used to
/// ignore SIGTERM for ever (shutdown waited on the blocked accept).
#[test]
fn sigterm_stops_the_commander_after_its_socket_file_was_removed() {
    let mut f = Flight::new("nosocket", &[("v", "0-3", Link::Shm)]);
    f.start_commander(&[]);
    let mut c = f.client();
    assert!(c.status().is_ok());
    drop(c);
    std::fs::remove_file(&f.socket).unwrap();
    let p = f.commander.as_mut().unwrap();
    p.term();
    // A hang guard (wait panics after it), not a speed assertion.
    let status = p.wait(Duration::from_secs(60));
    assert!(status.success(), "{status}: {}", p.log());
}
