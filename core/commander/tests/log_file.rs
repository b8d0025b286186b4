//! Flight log through the real writer thread and file: round trip, torn tails, corruption,
//! incompatible files, a full ring, no allocation on push, and `kill -9` of a writing process.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use coflyers_abi::ControlMode;
use coflyers_commander::control::api::{Drones, FlightCommand};
use coflyers_commander::log::event::LogEvent;
use coflyers_commander::log::file::{FRAME_HEADER_BYTES, PREAMBLE_BYTES};
use coflyers_commander::log::record::TickRecord;
use coflyers_commander::log::{
    FlightLog, FlightLogReader, Frame, LogError, LogHeader, LogProducer, PluginIdentity,
};
use coflyers_wire::message::CommandKind;

#[global_allocator]
static ALLOC: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;

fn header() -> LogHeader {
    LogHeader {
        created_ns: 1_700_000_000_000_000_000,
        commander_config: serde_json::json!({"rate_hz": 500.0, "name": "test"}),
        fleet: serde_json::json!([{"name": "sim", "drones": [0, 1, 2, 3]}]),
        scenario_path: "configs/x.toml".into(),
        scenario_text: "[scenario]\nname = \"x\"\n".into(),
        plugin: "vasarhelyi".into(),
        plugin_identity: PluginIdentity {
            name: "vasarhelyi".into(),
            version: "0.1.0".into(),
            library_sha256: None,
        },
        plugin_params: vec![1.0, 2.5],
        plugin_param_names: vec!["a".into(), "b".into()],
        plugin_generation: 0,
        max_agents: 4,
        max_shills: 0,
        rng_seed: 42,
        rate_hz: 500.0,
        period_s: 0.002,
        drone_ids: vec![0, 1, 2, 3],
    }
}

/// Fills tick `t` deterministically; rows = t % 5.
fn fill(r: &mut TickRecord, t: u64) {
    r.tick = t;
    r.time_s = t as f64 * 0.002;
    r.dt_s = 0.002;
    r.stamp_ns = 1_700_000_000_000_000_000 + t * 2_000_000;
    r.lateness_ns = t as i64 - 500;
    r.duration_ns = 10_000 + t;
    r.plugin_generation = (t / 100) as u32;
    r.events = if t.is_multiple_of(100) {
        TickRecord::EVENT_SWAP
    } else {
        0
    };
    r.rng_draws = t * 3;
    r.n_drones = (t % 5) as u32;
    r.plugin_ran = (!t.is_multiple_of(7)) as u32;
    for (i, d) in r.drones.iter_mut().take(r.n_drones as usize).enumerate() {
        d.observation.id = i as u32;
        d.observation.position_m = [t as f64, i as f64, -(t as f64) * 0.5];
        d.observation.velocity_mps = [0.25, f64::NAN, 1e-300];
        d.pose_age_s = 0.001 * i as f64;
        d.plugin_command.mode = ControlMode::VELOCITY_HORIZONTAL;
        d.plugin_command.velocity_mps = [t as f64 * 0.1, -1.0, 0.0];
        d.sent.drone = i as u32;
        d.sent.kind = CommandKind::VELOCITY_HORIZONTAL;
        d.sent.tick = t;
        d.sent.values[0] = t as f64 * 0.1;
        d.mode = 3;
        d.safety_flags = i as u32;
    }
}

fn check(r: &TickRecord, t: u64) {
    let mut want = coflyers_commander::log::file::boxed_zeroed_record();
    fill(&mut want, t);
    assert_eq!(r.tick, want.tick);
    assert_eq!(r.time_s.to_bits(), want.time_s.to_bits());
    assert_eq!(r.lateness_ns, want.lateness_ns);
    assert_eq!(r.rng_draws, want.rng_draws);
    assert_eq!(r.plugin_ran, want.plugin_ran);
    assert_eq!(r.n_drones, want.n_drones);
    for (a, b) in r.drones().iter().zip(want.drones()) {
        assert_eq!(a.observation.position_m, b.observation.position_m);
        assert!(a.observation.velocity_mps[1].is_nan());
        assert_eq!(a.observation.velocity_mps[2], 1e-300);
        assert_eq!(a.plugin_command, b.plugin_command);
        assert_eq!(a.sent, b.sent);
        assert_eq!((a.mode, a.safety_flags), (b.mode, b.safety_flags));
    }
}

/// Pushes, retrying while the ring is full (the writer drains it).
fn push(p: &mut LogProducer, t: u64) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !p.push_with(|r| fill(r, t)) {
        assert!(Instant::now() < deadline, "writer never freed a slot");
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn write_log(path: &Path, ticks: u64, events: &[LogEvent]) -> coflyers_commander::log::LogSummary {
    let (mut p, ev, w) = FlightLog::create(path, &header(), 16).unwrap();
    for t in 0..ticks {
        push(&mut p, t);
    }
    for e in events {
        assert!(ev.log(e.clone()));
    }
    let retries = p.dropped();
    let s = w.finish().unwrap();
    // Retried pushes count as drops: the loop never retries, so a failed push is a lost tick.
    assert_eq!(s.dropped, retries);
    s
}

fn sample_events() -> Vec<LogEvent> {
    vec![
        LogEvent::PluginSwap {
            generation: 1,
            tick: 100,
            plugin: "template".into(),
            params: vec![0.1, 1.0],
            handover: false,
            identity: Some(PluginIdentity {
                name: "template".into(),
                version: "0.1.0".into(),
                library_sha256: Some("ab".repeat(32)),
            }),
        },
        LogEvent::Control {
            tick: 150,
            command: FlightCommand::Land,
            drones: Drones::Ids(vec![1, 2]),
        },
        LogEvent::Fault {
            tick: 160,
            drone: Some(3),
            message: "NaN in command".into(),
        },
    ]
}

/// Reads all frames: (tick numbers, events, torn).
fn read_all(path: &Path) -> (Vec<u64>, Vec<LogEvent>, bool, u64) {
    let (_, mut r) = FlightLogReader::open(path).unwrap();
    let (mut ticks, mut events) = (Vec::new(), Vec::new());
    while let Some(f) = r.next_frame().unwrap() {
        match f {
            Frame::Tick(rec) => {
                check(rec, rec.tick);
                ticks.push(rec.tick);
            }
            Frame::Event(e) => events.push(e),
        }
    }
    (ticks, events, r.torn_tail(), r.good_bytes())
}

#[test]
fn round_trip_through_the_writer_thread() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.cflog");
    let events = sample_events();
    let s = write_log(&path, 1000, &events);
    assert_eq!((s.ticks, s.events), (1000, 3));
    assert_eq!(s.bytes, std::fs::metadata(&path).unwrap().len());
    let (h, _) = FlightLogReader::open(&path).unwrap();
    assert_eq!(h, header());
    let (ticks, got_events, torn, good) = read_all(&path);
    assert_eq!(ticks, (0..1000).collect::<Vec<_>>());
    assert_eq!(got_events, events);
    assert!(!torn);
    assert_eq!(good, s.bytes);
}

#[test]
fn events_from_several_threads_all_arrive() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("events.cflog");
    let (mut p, ev, w) = FlightLog::create(&path, &header(), 8).unwrap();
    let threads: Vec<_> = (0..4u64)
        .map(|k| {
            let ev = ev.clone();
            std::thread::spawn(move || {
                for i in 0..50 {
                    ev.log(LogEvent::Link {
                        tick: k * 1000 + i,
                        fleet: format!("f{k}"),
                        status: "alive".into(),
                    });
                }
            })
        })
        .collect();
    for t in 0..200 {
        push(&mut p, t);
    }
    for t in threads {
        t.join().unwrap();
    }
    let s = w.finish().unwrap();
    assert_eq!((s.ticks, s.events), (200, 200));
    let (ticks, events, torn, _) = read_all(&path);
    assert_eq!(ticks.len(), 200);
    assert!(!torn);
    let mut got: Vec<u64> = events
        .iter()
        .map(|e| match e {
            LogEvent::Link { tick, .. } => *tick,
            other => panic!("unexpected {other:?}"),
        })
        .collect();
    got.sort();
    let mut want: Vec<u64> = (0..4)
        .flat_map(|k| (0..50).map(move |i| k * 1000 + i))
        .collect();
    want.sort();
    assert_eq!(got, want);
}

/// Byte offsets where each frame starts, and the end.
fn frame_offsets(path: &Path) -> Vec<u64> {
    let (_, mut r) = FlightLogReader::open(path).unwrap();
    let mut offs = vec![r.good_bytes()];
    while r.next_frame().unwrap().is_some() {
        offs.push(r.good_bytes());
    }
    offs
}

#[test]
fn a_torn_tail_ends_the_log_cleanly_at_every_cut() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.cflog");
    write_log(&path, 40, &sample_events());
    let bytes = std::fs::read(&path).unwrap();
    let offs = frame_offsets(&path);
    assert_eq!(offs.len(), 44);
    let cut_path = dir.path().join("cut.cflog");
    for (k, w) in offs.windows(2).enumerate() {
        let (start, end) = (w[0] as usize, w[1] as usize);
        // Cut at the boundary (clean), inside the frame header, and inside the payload.
        for (cut, torn) in [
            (start, false),
            (start + 1, true),
            (start + FRAME_HEADER_BYTES, true),
            (end - 1, true),
        ] {
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let (_, mut r) = FlightLogReader::open(&cut_path).unwrap();
            let mut n = 0;
            while r.next_frame().unwrap().is_some() {
                n += 1;
            }
            assert_eq!(n, k as u64, "cut at byte {cut}");
            assert_eq!(r.frames_read(), k as u64);
            assert_eq!(r.torn_tail(), torn, "cut at byte {cut}");
            assert_eq!(r.good_bytes(), start as u64);
        }
    }
}

/// Reads frames until the end or an error: (good ticks, the error).
fn read_until_error(path: &Path) -> (u64, Option<LogError>) {
    let (_, mut r) = FlightLogReader::open(path).unwrap();
    loop {
        match r.next_frame() {
            Ok(Some(_)) => {}
            Ok(None) => return (r.ticks_read(), None),
            Err(e) => return (r.ticks_read(), Some(e)),
        }
    }
}

fn expect_corrupt(path: &Path, at: u64, says: &str) {
    let (ticks, err) = read_until_error(path);
    match err {
        Some(LogError::Corrupt {
            offset,
            ref message,
            ..
        }) => {
            assert_eq!(offset, at);
            assert!(message.contains(says), "{message}");
            let text = err.as_ref().unwrap().to_string();
            assert!(text.contains(&format!("byte {at}")), "{text}");
            assert!(text.contains(path.to_str().unwrap()), "{text}");
        }
        other => panic!("expected corruption at byte {at}, got {other:?} after {ticks} ticks"),
    }
}

/// Issue 16 item 10: a bit flipped in the middle of the log used to read as a clean torn
/// tail (rc 0, the rest silently dropped).
#[test]
fn a_crc_mismatch_mid_file_is_corruption_naming_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("crc.cflog");
    write_log(&path, 40, &[]);
    let offs = frame_offsets(&path);
    let clean = std::fs::read(&path).unwrap();
    // Flip one bit in the payload of frame 20.
    let mut bytes = clean.clone();
    bytes[offs[20] as usize + FRAME_HEADER_BYTES + 3] ^= 0x10;
    std::fs::write(&path, &bytes).unwrap();
    expect_corrupt(&path, offs[20], "fails its CRC");
    // The same flip in the last frame (it reaches the end of the file) is a torn write.
    let mut bytes = clean.clone();
    bytes[offs[39] as usize + FRAME_HEADER_BYTES + 3] ^= 0x10;
    std::fs::write(&path, &bytes).unwrap();
    let (ticks, _, torn, good) = read_all(&path);
    assert_eq!(ticks, (0..39).collect::<Vec<_>>());
    assert!(torn);
    assert_eq!(good, offs[39]);
}

#[test]
fn an_impossible_frame_header_is_corruption_but_a_zero_filled_tail_is_torn() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("len.cflog");
    write_log(&path, 10, &[]);
    let offs = frame_offsets(&path);
    let clean = std::fs::read(&path).unwrap();
    // A huge first frame length: used to be "replayed 0 ticks", rc 0.
    let mut bytes = clean.clone();
    let first = offs[0] as usize;
    bytes[first + 1..first + 5].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    expect_corrupt(&path, offs[0], "exceeds");
    // An unknown kind in the middle.
    let mut bytes = clean.clone();
    bytes[offs[5] as usize] = 7;
    std::fs::write(&path, &bytes).unwrap();
    expect_corrupt(&path, offs[5], "unknown frame kind 7");
    // Zeros after the last whole frame (blocks allocated by a crash) are a torn tail.
    let mut bytes = clean.clone();
    bytes.extend(std::iter::repeat_n(0u8, 10_000));
    std::fs::write(&path, &bytes).unwrap();
    let (ticks, _, torn, good) = read_all(&path);
    assert_eq!(ticks.len(), 10);
    assert!(torn);
    assert_eq!(good, *offs.last().unwrap());
    // ... but zeros with something after them are not.
    bytes.push(1);
    std::fs::write(&path, &bytes).unwrap();
    expect_corrupt(&path, *offs.last().unwrap(), "unknown frame kind 0");
}

#[test]
fn incompatible_files_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.cflog");
    write_log(&path, 3, &[]);
    let bytes = std::fs::read(&path).unwrap();
    let bad = dir.path().join("bad.cflog");
    let cases: [(usize, &str); 4] = [(0, "magic"), (8, "version"), (12, "layout"), (16, "layout")];
    for (at, what) in cases {
        let mut b = bytes.clone();
        b[at] ^= 0xFF;
        std::fs::write(&bad, &b).unwrap();
        let err = FlightLogReader::open(&bad)
            .err()
            .expect("must fail")
            .to_string();
        assert!(err.contains("bad.cflog"), "{err}");
        assert!(err.contains(what), "{err}");
    }
    std::fs::write(&bad, &bytes[..PREAMBLE_BYTES - 1]).unwrap();
    let err = FlightLogReader::open(&bad)
        .err()
        .expect("must fail")
        .to_string();
    assert!(
        err.contains("bad.cflog") && err.contains("preamble"),
        "{err}"
    );
    // A corrupted header is refused too (its CRC).
    let mut b = bytes.clone();
    b[PREAMBLE_BYTES + 8 + 2] ^= 1;
    std::fs::write(&bad, &b).unwrap();
    let err = FlightLogReader::open(&bad)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("bad.cflog") && err.contains("CRC"), "{err}");
    let missing = dir.path().join("missing.cflog");
    let err = FlightLogReader::open(&missing)
        .err()
        .expect("must fail")
        .to_string();
    assert!(err.contains("missing.cflog"), "{err}");
}

#[test]
fn a_full_ring_drops_and_counts_instead_of_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("drops.cflog");
    let (mut p, _ev, w) = FlightLog::create(&path, &header(), 2).unwrap();
    let mut accepted = 0u64;
    for t in 0..20_000u64 {
        if p.push_with(|r| fill(r, t)) {
            accepted += 1;
        }
    }
    let dropped = p.dropped();
    assert_eq!(accepted + dropped, 20_000);
    let s = w.finish().unwrap();
    assert_eq!(s.ticks, accepted);
    assert_eq!(s.dropped, dropped);
    let (ticks, _, torn, _) = read_all(&path);
    assert_eq!(ticks.len() as u64, accepted);
    assert!(ticks.windows(2).all(|w| w[0] < w[1]));
    assert!(!torn);
}

#[test]
fn a_size_limit_ends_the_file_at_the_last_tick_that_fits() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.cflog");
    write_log(&full, 400, &[]);
    // offsets[k]: the file size after k tick frames (their sizes differ).
    let offsets = frame_offsets(&full);
    let path = dir.path().join("limited.cflog");
    let (mut p, ev, w) = FlightLog::create(&path, &header(), 16).unwrap();
    // Room for 100 ticks and half of the 101st: 100 fit, the rest are counted.
    let limit = (offsets[100] + offsets[101]) / 2;
    w.set_size_limit(limit);
    for t in 0..400 {
        push(&mut p, t);
    }
    assert!(ev.log(sample_events()[1].clone()));
    let s = w.finish().unwrap();
    assert_eq!((s.ticks, s.over_limit, s.events), (100, 300, 1));
    let size = std::fs::metadata(&path).unwrap().len();
    assert_eq!(s.bytes, size);
    assert!(
        size <= limit + 64,
        "events past the limit are small: {size} vs {limit}"
    );
    let (ticks, events, torn, good) = read_all(&path);
    assert_eq!(ticks, (0..100).collect::<Vec<_>>());
    assert_eq!(events.len(), 1);
    assert!(!torn);
    assert_eq!(good, size);
}

#[test]
fn push_does_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("alloc.cflog");
    let (mut p, _ev, w) = FlightLog::create(&path, &header(), 64).unwrap();
    push(&mut p, 0);
    let before = coflyers_testkit::allocations();
    let mut pushed = 0;
    for t in 1..5000u64 {
        if p.push_with(|r| fill(r, t)) {
            pushed += 1;
        }
    }
    let after = coflyers_testkit::allocations();
    assert_eq!(after - before, 0, "push_with allocated");
    assert!(pushed > 0);
    w.finish().unwrap();
}

const CHILD_ENV: &str = "COFLYERS_LOG_KILL9_CHILD";

#[test]
fn kill_9_leaves_a_log_readable_up_to_the_last_flushed_frame() {
    if let Some(path) = std::env::var_os(CHILD_ENV) {
        // Child: write ticks until killed (bounded, in case the parent is gone).
        let (mut p, ev, _w) = FlightLog::create(Path::new(&path), &header(), 64).unwrap();
        ev.log(sample_events()[0].clone());
        let give_up = Instant::now() + Duration::from_secs(30);
        for t in 0.. {
            push(&mut p, t);
            if t % 8 == 0 {
                std::thread::sleep(Duration::from_millis(1));
            }
            if Instant::now() > give_up {
                std::process::exit(1);
            }
        }
        unreachable!();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.cflog");
    /// Kills the child however this test ends.
    struct Child(std::process::Child);
    impl Drop for Child {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = Child(
        Command::new(std::env::current_exe().unwrap())
            .args([
                "kill_9_leaves_a_log_readable_up_to_the_last_flushed_frame",
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // Wait until the child has demonstrably written at least 300 ticks, then kill it mid-run.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        assert!(Instant::now() < deadline, "child wrote too little");
        std::thread::sleep(Duration::from_millis(20));
        let Ok((_, mut r)) = FlightLogReader::open(&path) else {
            continue;
        };
        while let Ok(Some(_)) = r.next_frame() {}
        if r.ticks_read() >= 300 {
            break;
        }
    }
    child.0.kill().unwrap(); // SIGKILL
    child.0.wait().unwrap();
    let (ticks, events, _torn, good) = read_all(&path);
    assert!(ticks.len() >= 300, "{} ticks survived", ticks.len());
    assert_eq!(ticks, (0..ticks.len() as u64).collect::<Vec<_>>());
    assert_eq!(events, vec![sample_events()[0].clone()]);
    let size = std::fs::metadata(&path).unwrap().len();
    // Anything past the last good frame is at most one partial frame.
    assert!(size - good < (FRAME_HEADER_BYTES + std::mem::size_of::<TickRecord>()) as u64);
    std::io::stderr().flush().unwrap();
}
