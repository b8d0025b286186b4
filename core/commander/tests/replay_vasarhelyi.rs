//! Replay against a synthetic flight: the vasarhelyi plugin flies 12 moving agents for 2000
//! ticks (with random draws, a parameter change, a swap to template, a revert, drones left out
//! of the plugin and ticks where it did not run), written through the real log writer; replay
//! must reproduce every command bit for bit, and report exactly one mismatch once one logged
//! bit is flipped.

use std::mem::offset_of;
use std::path::Path;
use std::time::{Duration, Instant};

use coflyers_abi::host::PluginHandle;
use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, EnvironmentView, PluginVTable, RandomSource,
    TerrainView, UpperCommand,
};
use coflyers_commander::log::event::LogEvent;
use coflyers_commander::log::file::{FRAME_HEADER_BYTES, ROW_BYTES, TICK_FIXED_BYTES, frame_crc};
use coflyers_commander::log::record::{DroneTick, TickRecord};
use coflyers_commander::log::{
    DRONE_NOT_IN_PLUGIN, FlightLog, FlightLogReader, LogHeader, OBSERVATION_NOT_IN_PLUGIN,
    PluginIdentity,
};
use coflyers_commander::random::PluginRandom;
use coflyers_commander::replay::{PluginSource, ReplayReport, replay};
use coflyers_host::Plugin;

const N: usize = 12;
const TICKS: u64 = 2000;
const DT_S: f64 = 0.02;
const SEED: u64 = 2024;
const SWAP_TICK: u64 = 1000;
const PARAMS_TICK: u64 = 400;
const REVERT_TICK: u64 = 1499;

fn env() -> EnvironmentView {
    EnvironmentView {
        arena: ArenaView {
            min_m: [-100.0, -100.0, 0.0],
            max_m: [100.0, 100.0, 20.0],
            walled_axes: 0,
            periodic_axes: 0,
        },
        shills: std::ptr::null(),
        n_shills: 0,
        n_obstacles: 0,
        obstacles: std::ptr::null(),
        faces: std::ptr::null(),
        n_faces: 0,
        has_terrain: 0,
        terrain: TerrainView {
            heights_m: std::ptr::null(),
            rows: 0,
            cols: 0,
            origin_m: [0.0; 3],
            cell_m: [0.0; 3],
        },
    }
}

fn capacity() -> Capacity {
    Capacity {
        max_agents: N,
        max_shills: 0,
    }
}

fn vtable_of(name: &str) -> Option<&'static PluginVTable> {
    match name {
        "vasarhelyi" => Some(vasarhelyi::vtable()),
        "template" => Some(template::vtable()),
        _ => None,
    }
}

fn make(
    src: &PluginSource<'_>,
    params: &[f64],
    cap: Capacity,
) -> Result<Box<dyn PluginHandle>, String> {
    make_named(src.plugin, params, cap)
}

fn make_named(name: &str, params: &[f64], cap: Capacity) -> Result<Box<dyn PluginHandle>, String> {
    let vt = vtable_of(name).ok_or_else(|| format!("unknown plugin {name}"))?;
    Plugin::from_static(vt, params, cap)
        .map(|p| Box::new(p) as Box<dyn PluginHandle>)
        .map_err(|e| e.to_string())
}

fn vasarhelyi_defaults() -> Vec<f64> {
    vasarhelyi::PARAMS.iter().map(|p| p.default).collect()
}

fn vasarhelyi_changed() -> Vec<f64> {
    let mut v = vasarhelyi_defaults();
    // SAFETY: static strings of the linked plugin.
    let i = vasarhelyi::PARAMS
        .iter()
        .position(|p| unsafe { p.name.as_str() } == "v_flock")
        .unwrap();
    v[i] = 0.6;
    v
}

fn header() -> LogHeader {
    LogHeader {
        created_ns: 1,
        plugin: "vasarhelyi".into(),
        plugin_identity: PluginIdentity::builtin(vasarhelyi::vtable()),
        plugin_params: vasarhelyi_defaults(),
        plugin_generation: 1,
        max_agents: N,
        rng_seed: SEED,
        rate_hz: 1.0 / DT_S,
        period_s: DT_S,
        drone_ids: (0..N as u32).collect(),
        ..LogHeader::default()
    }
}

/// Which rows are left out of the plugin at tick t, and how they are marked.
fn excluded(t: u64, drone: usize) -> Option<bool> {
    // Drone 5 is lost for a while (marked in safety_flags, then in observation flags).
    if drone == 5 && (300..350).contains(&t) {
        Some(true)
    } else if drone == 5 && (350..400).contains(&t) {
        Some(false)
    } else {
        None
    }
}

/// Flies the synthetic mission and writes its log to `path`. Returns the random words drawn.
fn fly(path: &Path) -> u64 {
    fly_with(path, &header())
}

fn fly_with(path: &Path, header: &LogHeader) -> u64 {
    let env = env();
    let (mut producer, events, writer) = FlightLog::create(path, header, 32).unwrap();
    let mut gen1 = make_named("vasarhelyi", &vasarhelyi_defaults(), capacity()).unwrap();
    let mut gen2 = make_named("template", &[0.5, 1.2], capacity()).unwrap();
    let mut rng = PluginRandom::new(SEED);
    let mut agents: Vec<AgentObservation> = (0..N)
        .map(|i| AgentObservation {
            id: i as u32,
            position_m: [(i % 4) as f64 * 3.0, (i / 4) as f64 * 3.0, 1.0],
            ..AgentObservation::default()
        })
        .collect();
    let mut pending: Vec<(u64, LogEvent)> = Vec::new();
    let mut input = Vec::with_capacity(N);
    let mut rows = Vec::with_capacity(N);
    let mut out = vec![UpperCommand::default(); N];
    for t in 0..TICKS {
        let mut events_bits = 0;
        if t == PARAMS_TICK {
            gen1.instance().set_params(&vasarhelyi_changed()).unwrap();
            events_bits |= TickRecord::EVENT_PARAMS;
            pending.push((
                t + 5,
                LogEvent::Params {
                    generation: 1,
                    tick: t,
                    values: vasarhelyi_changed(),
                },
            ));
        }
        if t == SWAP_TICK {
            events_bits |= TickRecord::EVENT_SWAP;
            pending.push((
                t + 3,
                LogEvent::PluginSwap {
                    generation: 2,
                    tick: t,
                    plugin: "template".into(),
                    params: vec![0.5, 1.2],
                    handover: false,
                    identity: Some(PluginIdentity::builtin(template::vtable())),
                },
            ));
        }
        let generation = if t < SWAP_TICK {
            1
        } else if t <= REVERT_TICK {
            2
        } else {
            3
        };
        // Every 150 ticks one agent stops dead: vasarhelyi then draws a direction at random.
        if t % 150 == 75 {
            agents[(t / 150) as usize % N].velocity_mps = [0.0; 3];
        }
        let plugin_ran = t % 97 != 13;
        input.clear();
        rows.clear();
        for (i, a) in agents.iter().enumerate() {
            if excluded(t, i).is_none() {
                input.push(*a);
                rows.push(i);
            }
        }
        let draws = rng.draws();
        let mut cmds = [UpperCommand::default(); N];
        if plugin_ran {
            let inst = if generation == 2 {
                &mut gen2
            } else {
                &mut gen1
            };
            let out = &mut out[..input.len()];
            inst.instance()
                .step(
                    t as f64 * DT_S,
                    DT_S,
                    &input,
                    &env,
                    None,
                    RandomSource::lend(&mut rng),
                    out,
                )
                .unwrap();
            for (k, &r) in rows.iter().enumerate() {
                cmds[r] = out[k];
            }
        }
        if t == REVERT_TICK {
            events_bits |= TickRecord::EVENT_FAULT | TickRecord::EVENT_REVERT;
            pending.push((
                t + 2,
                LogEvent::PluginRevert {
                    generation: 3,
                    tick: t,
                    to_generation: 1,
                    reason: "synthetic fault".into(),
                },
            ));
        }
        let fill = |rec: &mut TickRecord| {
            rec.tick = t;
            rec.time_s = t as f64 * DT_S;
            rec.dt_s = DT_S;
            rec.stamp_ns = 1_000_000_000 + t * 20_000_000;
            rec.plugin_generation = generation;
            rec.events = events_bits;
            rec.rng_draws = draws;
            rec.n_drones = N as u32;
            rec.plugin_ran = plugin_ran as u32;
            for (i, row) in rec.drones.iter_mut().take(N).enumerate() {
                *row = DroneTick {
                    observation: agents[i],
                    pose_age_s: 0.004,
                    plugin_command: cmds[i],
                    ..DroneTick::default()
                };
                match excluded(t, i) {
                    Some(true) => row.safety_flags |= DRONE_NOT_IN_PLUGIN,
                    Some(false) => row.observation.flags |= OBSERVATION_NOT_IN_PLUGIN,
                    None => {}
                }
            }
        };
        let deadline = Instant::now() + Duration::from_secs(10);
        while !producer.push_with(fill) {
            assert!(Instant::now() < deadline, "log writer stalled");
            std::thread::sleep(Duration::from_micros(200));
        }
        // Events reach the log a few ticks late, as they do from the control threads.
        pending.retain(|(due, e)| {
            if *due == t {
                assert!(events.log(e.clone()));
                false
            } else {
                true
            }
        });
        // The agents follow their commands (horizontal velocity, height held).
        for (i, a) in agents.iter_mut().enumerate() {
            if plugin_ran && excluded(t, i).is_none() {
                let c = cmds[i];
                a.velocity_mps = [c.velocity_mps[0], c.velocity_mps[1], 0.0];
                a.position_m[0] += c.velocity_mps[0] * DT_S;
                a.position_m[1] += c.velocity_mps[1] * DT_S;
                a.position_m[2] = c.position_m[2];
            }
        }
    }
    let s = writer.finish().unwrap();
    assert_eq!(s.ticks, TICKS);
    assert_eq!(s.events, 3);
    rng.draws()
}

fn run_replay(path: &Path, seed: Option<u64>) -> ReplayReport {
    let env = env();
    let mut factory = make;
    replay(path, &env, &mut factory, seed).unwrap()
}

fn plugin_ticks() -> u64 {
    (0..TICKS).filter(|t| t % 97 != 13).count() as u64
}

#[test]
fn replay_reproduces_a_flight_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.cflog");
    let draws = fly(&path);
    // The stalls made the plugin draw (2 words per stalled agent, more than once).
    assert!(draws >= 2 * 10, "only {draws} random words drawn");
    let report = run_replay(&path, None);
    assert_eq!(report.ticks, TICKS);
    assert_eq!(report.plugin_ticks, plugin_ticks());
    assert_eq!(report.mismatch_count, 0, "{:?}", report.first_mismatch);
    assert!(report.mismatches.is_empty());
    assert!(!report.torn_tail);

    // The random stream matters: another seed diverges.
    let other = run_replay(&path, Some(SEED + 1));
    assert!(other.mismatch_count > 0);
}

#[test]
fn one_flipped_command_bit_is_exactly_one_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.cflog");
    fly(&path);
    // Find tick 777's frame and flip the lowest bit of drone 3's logged velocity x.
    let (_, mut r) = FlightLogReader::open(&path).unwrap();
    let mut start = r.good_bytes();
    let mut found = None;
    while let Some(f) = r.next_frame().unwrap() {
        if let coflyers_commander::log::Frame::Tick(rec) = f
            && rec.tick == 777
        {
            found = Some((start, rec.drones[3].plugin_command.velocity_mps[0]));
            break;
        }
        start = r.good_bytes();
    }
    drop(r);
    let (frame_at, logged) = found.unwrap();
    let frame_at = frame_at as usize;
    let mut bytes = std::fs::read(&path).unwrap();
    let len = u32::from_le_bytes(bytes[frame_at + 1..frame_at + 5].try_into().unwrap());
    let field = frame_at
        + FRAME_HEADER_BYTES
        + TICK_FIXED_BYTES
        + 3 * ROW_BYTES
        + offset_of!(DroneTick, plugin_command)
        + offset_of!(UpperCommand, velocity_mps);
    let v = f64::from_le_bytes(bytes[field..field + 8].try_into().unwrap());
    assert_eq!(v.to_bits(), logged.to_bits());
    let corrupted = f64::from_bits(v.to_bits() ^ 1);
    bytes[field..field + 8].copy_from_slice(&corrupted.to_le_bytes());
    let payload =
        &bytes[frame_at + FRAME_HEADER_BYTES..frame_at + FRAME_HEADER_BYTES + len as usize];
    let crc = frame_crc(bytes[frame_at], len, payload);
    bytes[frame_at + 5..frame_at + 9].copy_from_slice(&crc.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();

    let report = run_replay(&path, None);
    assert_eq!(report.ticks, TICKS);
    assert_eq!(report.mismatch_count, 1, "{:?}", report.mismatches);
    let m = report.first_mismatch.unwrap();
    assert_eq!((m.tick, m.drone, m.field), (777, 3, "velocity_mps[0]"));
    assert_eq!(m.logged.to_bits(), corrupted.to_bits());
    assert_eq!(m.replayed.to_bits(), logged.to_bits());
    assert_eq!(report.mismatches, vec![m]);
}

fn replay_error(header: &LogHeader) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.cflog");
    fly_with(&path, header);
    let env = env();
    let mut factory = make;
    match replay(&path, &env, &mut factory, None) {
        Ok(r) => panic!("replay must refuse, replayed {} ticks", r.ticks),
        Err(e) => e.to_string(),
    }
}

/// Issue 16 item 2: replay checks the plugin it creates against the identity the log
/// recorded at flight time.
#[test]
fn a_plugin_whose_version_differs_from_the_logged_one_is_refused() {
    let mut h = header();
    h.plugin_identity.version = "99.0-not-this-build".into();
    let e = replay_error(&h);
    assert!(
        e.contains("the log recorded plugin `vasarhelyi` version `99.0-not-this-build`"),
        "{e}"
    );
    let mut h = header();
    h.plugin_identity.name = "template".into();
    let e = replay_error(&h);
    assert!(e.contains("this one is `vasarhelyi`"), "{e}");
}

/// Issue 16 item 8 (replay's part): a header asking for 10^12 agents used to abort on the
/// allocation; it is an error naming the limit.
#[test]
fn a_header_capacity_beyond_the_limit_is_an_error() {
    let mut h = header();
    h.max_agents = 1_000_000_000_000;
    let e = replay_error(&h);
    assert!(e.contains("capacity of 1000000000000 agents"), "{e}");
}
