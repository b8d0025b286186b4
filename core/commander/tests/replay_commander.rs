//! Record and re-simulate end to end: the real commander loop flies six virtual drones with
//! its tick records going through the flight-log ring and writer (`LogProducer` as the loop's
//! `TickSink`, `EventLog` as its event sink), while a control thread swaps plugins (with and
//! without hand-over), provokes a fault and revert, and sets parameters; one drone loses its
//! pose for a while. Replaying the file must reproduce every plugin command bit for bit.

#[path = "common/commander_support.rs"]
mod support;

use std::sync::Arc;
use std::time::{Duration, Instant};

use coflyers_abi::host::PluginHandle;
use coflyers_abi::{ArenaView, Capacity, EnvironmentView};
use coflyers_commander::commander::{Commander, CommanderControl, Environment};
use coflyers_commander::config::{CommanderConfig, InitialMode};
use coflyers_commander::control::api::{ControlApi, PluginRequest};
use coflyers_commander::log::event::LogEvent;
use coflyers_commander::log::record::TickRecord;
use coflyers_commander::log::{
    FlightLog, FlightLogReader, Frame, LogHeader, PluginIdentity, row_in_plugin,
};
use coflyers_commander::replay::{PluginSource, replay};
use coflyers_commander::rt::RealtimePolicy;
use coflyers_host::Plugin;
use support::*;

const N: u32 = 6;
const SEED: u64 = 99;
const RATE_HZ: f64 = 100.0;

fn arena() -> ArenaView {
    ArenaView {
        min_m: [-100.0, -100.0, 0.0],
        max_m: [100.0, 100.0, 10.0],
        ..Default::default()
    }
}

struct Rig {
    c: Commander,
    bridge: TestBridge,
    fleet: Fleet,
    clock: Clock,
}

impl Rig {
    fn tick(&mut self) {
        let t = self.clock.k;
        self.fleet.advance(&self.bridge, 1.0 / RATE_HZ);
        // Drone 0 stops dead now and then: Vásárhelyi then draws a random direction.
        if t % 60 == 30 {
            self.fleet.states[0].velocity_mps = [0.0; 3];
        }
        let stamp = self.clock.unix_ns();
        for s in &mut self.fleet.states {
            s.stamp_ns = stamp;
            // Drone 2's pose stops arriving for 2 s: stale, then lost (left out of the plugin).
            if s.drone == 2 && (40..240).contains(&t) {
                continue;
            }
            self.bridge.push(*s);
        }
        self.c.tick(self.clock.next());
    }

    fn ticks(&mut self, n: usize) {
        for _ in 0..n {
            self.tick();
        }
    }

    fn control<T: Send + 'static>(
        &mut self,
        f: impl FnOnce(&CommanderControl) -> T + Send + 'static,
    ) -> T {
        let control = self.c.control();
        let t = std::thread::spawn(move || {
            let r = f(&control);
            control.pump();
            r
        });
        let start = Instant::now();
        while !t.is_finished() {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "control call hung"
            );
            self.tick();
            std::thread::sleep(Duration::from_micros(200));
        }
        t.join().expect("control thread")
    }
}

fn request(plugin: &str, p: &[(&str, f64)], handover: bool) -> PluginRequest {
    PluginRequest {
        plugin: plugin.into(),
        params: params(p),
        handover,
    }
}

fn replay_factory(
    src: &PluginSource<'_>,
    values: &[f64],
    cap: Capacity,
) -> Result<Box<dyn PluginHandle>, String> {
    let name = src.plugin;
    let vt = vtable_of(name).ok_or_else(|| format!("unknown plugin {name}"))?;
    Plugin::from_static(vt, values, cap)
        .map(|p| Box::new(p) as Box<dyn PluginHandle>)
        .map_err(|e| e.to_string())
}

#[test]
fn the_commanders_log_replays_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.cflog");
    let mut config = CommanderConfig {
        initial_mode: InitialMode::Algorithm,
        seed: SEED,
        ..Default::default()
    };
    config.rate_hz = RATE_HZ;
    config.realtime.policy = RealtimePolicy::Off;
    config.safety.max_speed_horizontal_mps = 5.0;
    config.safety.max_accel_mps2 = 1000.0;
    let ids: Vec<u32> = (0..N).collect();
    let initial = values(vtable_of("vasarhelyi").unwrap(), &[]).unwrap();
    let header = LogHeader {
        plugin: "vasarhelyi".into(),
        plugin_identity: PluginIdentity::builtin(vtable_of("vasarhelyi").unwrap()),
        plugin_params: initial,
        plugin_generation: 1,
        max_agents: N as usize,
        max_shills: 0,
        rng_seed: SEED,
        rate_hz: RATE_HZ,
        period_s: 1.0 / RATE_HZ,
        drone_ids: ids.clone(),
        ..LogHeader::default()
    };
    let (producer, events, writer) = FlightLog::create(&path, &header, 256).unwrap();
    let (c, mut bridges) = build(
        config,
        &[("virtual", ids.clone())],
        Environment::arena_only(arena()),
        "vasarhelyi",
        &[],
        Box::new(producer),
    );
    c.control().set_event_sink(Arc::new(events));
    let mut rig = Rig {
        c,
        bridge: bridges.remove(0),
        fleet: Fleet::line(&ids, 0.7),
        clock: Clock::new(RATE_HZ),
    };

    rig.ticks(150);
    let g = rig.control(|c| c.swap(&request("faulty", &[("speed", 0.3)], false)));
    assert_eq!(g, Ok(2));
    rig.ticks(50);
    // Hand the tick counter over; the new instance errors 30-odd ticks later.
    let handed_ticks = 80.0;
    let g = rig.control(move |c| {
        c.swap(&request(
            "faulty",
            &[("fault_after", handed_ticks), ("kind", 3.0)],
            true,
        ))
    });
    assert_eq!(g, Ok(3));
    rig.ticks(80);
    assert_eq!(
        rig.c.generation(),
        4,
        "the fault reverted to generation 2's instance"
    );
    let r = rig.control(|c| c.set_params(&params(&[("speed", 0.5)])));
    assert_eq!(r, Ok(()));
    rig.ticks(50);
    let g = rig.control(|c| c.swap(&request("vasarhelyi", &[("v_flock", 0.4)], false)));
    assert_eq!(g, Ok(5));
    rig.ticks(150);
    let ticks = rig.c.ticks();
    drop(rig);
    let summary = writer.finish().unwrap();
    assert_eq!(summary.dropped, 0);
    assert_eq!(summary.ticks, ticks);

    // What the log holds: every event kind the loop produced, a fault, rows left out.
    let (_, events) = FlightLogReader::read_events(&path).unwrap();
    let swaps = events
        .iter()
        .filter(|e| matches!(e, LogEvent::PluginSwap { .. }))
        .count();
    assert_eq!(swaps, 3);
    assert!(events.iter().any(|e| matches!(
        e,
        LogEvent::PluginRevert {
            generation: 4,
            to_generation: 2,
            ..
        }
    )));
    assert!(
        events
            .iter()
            .any(|e| matches!(e, LogEvent::Params { generation: 4, .. }))
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e, LogEvent::PluginSwap { handover: true, .. }))
    );
    let (_, mut reader) = FlightLogReader::open(&path).unwrap();
    let (mut faults, mut left_out, mut draws) = (0, 0, 0);
    while let Some(f) = reader.next_frame().unwrap() {
        if let Frame::Tick(rec) = f {
            faults += (rec.events & TickRecord::EVENT_FAULT != 0) as u32;
            left_out += rec.drones().iter().filter(|d| !row_in_plugin(d)).count();
            draws = rec.rng_draws;
        }
    }
    assert!(faults >= 1);
    assert!(left_out > 0, "drone 2 was never left out");
    assert!(draws > 0, "the plugin never drew from its random stream");

    let env = Environment::arena_only(arena());
    let view: EnvironmentView = env.views().0;
    let mut factory = replay_factory;
    let report = replay(&path, &view, &mut factory, None).unwrap();
    assert_eq!(report.ticks, ticks);
    assert!(report.plugin_ticks > 0);
    assert!(report.expected_faults >= 1);
    assert_eq!(report.mismatch_count, 0, "{:?}", report.mismatches);
    assert!(!report.torn_tail);
    // The draws matter: replaying with another seed diverges.
    let mut factory = replay_factory;
    let other = replay(&path, &view, &mut factory, Some(SEED + 1)).unwrap();
    assert!(other.mismatch_count > 0);
}
