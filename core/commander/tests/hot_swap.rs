//! Hot-swap while ticking: generations, commands that change with the plugin, instances
//! dropped on the control thread, faults (panic, NaN, unknown mode, error) that put the
//! affected drones in Fallback and revert to the previous plugin, set_params, hand-over.

#[path = "common/commander_support.rs"]
mod support;

use std::sync::{Arc, Mutex};
use std::thread::ThreadId;
use std::time::{Duration, Instant};

use coflyers_abi::{ArenaView, UpperCommand};
use coflyers_commander::commander::{Commander, CommanderControl, Environment};
use coflyers_commander::config::{CommanderConfig, InitialMode};
use coflyers_commander::control::api::{ControlApi, Drones, FlightCommand, PluginRequest};
use coflyers_commander::log::event::LogEvent;
use coflyers_commander::log::record::TickRecord as R;
use coflyers_commander::modes::Mode;
use coflyers_commander::rt::RealtimePolicy;
use coflyers_wire::message::CommandKind;
use support::*;

struct Rig {
    c: Commander,
    bridge: TestBridge,
    fleet: Fleet,
    clock: Clock,
    records: Arc<Mutex<Vec<Rec>>>,
    events: Arc<Events>,
    drops: Drops,
}

impl Rig {
    fn new(plugin: &str, overrides: &[(&str, f64)], n: u32) -> Rig {
        let mut config = CommanderConfig {
            initial_mode: InitialMode::Algorithm,
            ..Default::default()
        };
        config.realtime.policy = RealtimePolicy::Off;
        config.safety.max_speed_horizontal_mps = 5.0;
        config.safety.max_accel_mps2 = 1000.0;
        let ids: Vec<u32> = (0..n).collect();
        let sink = RecordingSink::default();
        let records = sink.records.clone();
        let drops: Drops = Arc::new(Mutex::new(Vec::new()));
        let d = drops.clone();
        let make = move |cap| tracked_factory(cap, d.clone());
        let (c, mut bridges) = build_with(
            config,
            &[("virtual", ids.clone())],
            Environment::arena_only(ArenaView {
                min_m: [-100.0, -100.0, 0.0],
                max_m: [100.0, 100.0, 10.0],
                ..Default::default()
            }),
            plugin,
            &params(overrides),
            Box::new(sink),
            Some(&make),
        );
        let events = Arc::new(Events::default());
        c.control().set_event_sink(events.clone());
        Rig {
            c,
            bridge: bridges.remove(0),
            fleet: Fleet::line(&ids, 0.7),
            clock: Clock::new(100.0),
            records,
            events,
            drops,
        }
    }

    fn tick(&mut self) {
        self.fleet.advance(&self.bridge, 0.01);
        self.fleet.publish(&self.bridge, self.clock.unix_ns());
        self.c.tick(self.clock.next());
    }

    fn ticks(&mut self, n: usize) {
        for _ in 0..n {
            self.tick();
        }
    }

    /// Runs `f` on a control thread while ticking here; returns its result and thread id.
    fn control<T: Send + 'static>(
        &mut self,
        f: impl FnOnce(&CommanderControl) -> T + Send + 'static,
    ) -> (T, ThreadId) {
        let control = self.c.control();
        let t = std::thread::spawn(move || {
            let r = f(&control);
            control.pump();
            (r, std::thread::current().id())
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

    fn records(&self) -> Vec<Rec> {
        self.records.lock().unwrap().clone()
    }

    fn drops(&self) -> Vec<(String, ThreadId)> {
        self.drops.lock().unwrap().clone()
    }
}

fn request(plugin: &str, p: &[(&str, f64)], handover: bool) -> PluginRequest {
    PluginRequest {
        plugin: plugin.into(),
        params: params(p),
        handover,
    }
}

fn speed(c: &UpperCommand) -> f64 {
    (c.velocity_mps[0].powi(2) + c.velocity_mps[1].powi(2)).sqrt()
}

#[test]
fn vasarhelyi_template_vasarhelyi_while_ticking() {
    let mut rig = Rig::new("vasarhelyi", &[], 6);
    let me = std::thread::current().id();
    rig.ticks(50);
    let (g2, control_thread) =
        rig.control(|c| c.swap(&request("template", &[("v_flock", 0.4)], false)));
    assert_eq!(g2, Ok(2));
    rig.ticks(50);
    let (g3, control_thread2) = rig.control(|c| c.swap(&request("vasarhelyi", &[], false)));
    assert_eq!(g3, Ok(3));
    rig.ticks(50);
    assert_eq!(rig.c.generation(), 3);

    let recs = rig.records();
    // Generations only go up, each switch is marked EVENT_SWAP, nothing else is.
    let mut last = 1;
    let mut switch_ticks = Vec::new();
    for r in &recs {
        assert!(r.generation >= last);
        assert_eq!(
            r.events & R::EVENT_SWAP != 0,
            r.generation != last,
            "tick {}",
            r.tick
        );
        if r.generation != last {
            switch_ticks.push((r.generation, r.tick));
        }
        last = r.generation;
        assert!(r.plugin_ran);
    }
    assert_eq!(switch_ticks.iter().map(|s| s.0).collect::<Vec<_>>(), [2, 3]);
    // The template flies every drone at exactly v_flock; Vásárhelyi does not.
    let template: Vec<f64> = recs
        .iter()
        .filter(|r| r.generation == 2)
        .flat_map(|r| r.rows.iter().map(|d| speed(&d.plugin_command)))
        .collect();
    assert!(!template.is_empty());
    assert!(
        template.iter().all(|v| (v - 0.4).abs() < 1e-9),
        "{template:?}"
    );
    for g in [1, 3] {
        let v: Vec<f64> = recs
            .iter()
            .filter(|r| r.generation == g)
            .flat_map(|r| r.rows.iter().map(|d| speed(&d.plugin_command)))
            .collect();
        assert!(v.iter().any(|v| (v - 0.4).abs() > 1e-3), "generation {g}");
    }
    // What was sent follows the plugin (velocity_horizontal, within the limits).
    let r = recs.last().unwrap();
    for d in &r.rows {
        assert_eq!(d.sent.kind, CommandKind::VELOCITY_HORIZONTAL);
        assert_eq!(d.mode, Mode::Algorithm as u32);
    }
    // The first Vásárhelyi instance was let go when generation 3 came in, and dropped on
    // the control thread, never on the loop's.
    let drops = rig.drops();
    assert_eq!(drops.len(), 1, "{drops:?}");
    assert_eq!(drops[0].0, "vasarhelyi");
    assert_eq!(drops[0].1, control_thread2);
    assert!(drops.iter().all(|d| d.1 != me));
    assert_ne!(control_thread, me);
    // Events carry the ticks at which the swaps took effect.
    let swaps: Vec<(u32, u64, String)> = rig
        .events
        .all()
        .into_iter()
        .filter_map(|e| match e {
            LogEvent::PluginSwap {
                generation,
                tick,
                plugin,
                params,
                handover,
                identity,
            } => {
                assert!(!handover);
                // A built-in: its name and version are recorded, no library hash.
                let identity = identity.expect("a swap records the plugin's identity");
                assert_eq!(identity.name, plugin);
                assert!(!identity.version.is_empty());
                assert_eq!(identity.library_sha256, None);
                if plugin == "template" {
                    assert_eq!(params[0], 0.4);
                }
                Some((generation, tick, plugin))
            }
            _ => None,
        })
        .collect();
    assert_eq!(
        swaps,
        vec![
            (2, switch_ticks[0].1, "template".to_string()),
            (3, switch_ticks[1].1, "vasarhelyi".to_string())
        ]
    );
    let cur = rig.c.control().swap_handle().current();
    assert_eq!((cur.name.as_str(), cur.generation), ("vasarhelyi", 3));
    assert_eq!(rig.c.control().status().plugin_generation, 3);
}

/// Swaps from Vásárhelyi to the faulty plugin with `kind` and ticks until it faults.
fn fault_rig(kind: f64) -> (Rig, ThreadId) {
    let mut rig = Rig::new("vasarhelyi", &[], 5);
    rig.ticks(20);
    let (g, _) = rig.control(move |c| {
        c.swap(&request(
            "faulty",
            &[("fault_after", 10.0), ("kind", kind)],
            false,
        ))
    });
    assert_eq!(g, Ok(2));
    rig.ticks(30);
    // Pump on a control thread so that the faulty instance is dropped there.
    let ((), t) = rig.control(|c| c.pump());
    (rig, t)
}

fn check_revert(rig: &Rig, control: ThreadId, expect_drone: Option<u32>, reason: &str) {
    assert_eq!(rig.c.generation(), 3, "reverted: a new generation");
    let recs = rig.records();
    let faults: Vec<&Rec> = recs
        .iter()
        .filter(|r| r.events & R::EVENT_FAULT != 0)
        .collect();
    assert_eq!(faults.len(), 1, "one fault, then the previous plugin flies");
    let f = faults[0];
    assert_ne!(f.events & R::EVENT_REVERT, 0);
    assert_eq!(
        f.generation, 2,
        "the faulty generation ran at the fault tick"
    );
    assert!(
        recs.iter()
            .filter(|r| r.tick > f.tick)
            .all(|r| r.generation == 3)
    );
    let ev = rig.events.all();
    assert!(
        ev.iter()
            .any(|e| matches!(e, LogEvent::Fault { tick, drone, message }
            if *tick == f.tick && *drone == expect_drone && message.contains(reason))),
        "{ev:?}"
    );
    assert!(
        ev.iter().any(
            |e| matches!(e, LogEvent::PluginRevert { generation: 3, to_generation: 1, tick, .. }
            if *tick == f.tick)
        ),
        "{ev:?}"
    );
    let drops = rig.drops();
    assert_eq!(drops.len(), 1, "{drops:?}");
    assert_eq!(drops[0], ("faulty".to_string(), control));
    let cur = rig.c.control().swap_handle().current();
    assert_eq!((cur.name.as_str(), cur.generation), ("vasarhelyi", 3));
}

#[test]
fn a_panicking_plugin_puts_every_drone_in_fallback_and_reverts() {
    let (mut rig, control) = fault_rig(1.0);
    check_revert(&rig, control, None, "panicked");
    for id in 0..5 {
        assert_eq!(rig.c.mode_of(id), Some(Mode::Fallback), "drone {id}");
        assert_eq!(rig.c.last_sent(id).unwrap().kind, CommandKind::HOVER);
    }
    // The operator hands them back; the reverted Vásárhelyi flies them.
    let (r, _) = rig.control(|c| c.flight(FlightCommand::Algorithm, &Drones::All));
    r.unwrap();
    rig.ticks(5);
    for id in 0..5 {
        assert_eq!(rig.c.mode_of(id), Some(Mode::Algorithm));
        assert_eq!(
            rig.c.last_sent(id).unwrap().kind,
            CommandKind::VELOCITY_HORIZONTAL
        );
    }
}

#[test]
fn a_nan_fails_only_the_affected_drone_and_reverts() {
    let (rig, control) = fault_rig(2.0);
    check_revert(&rig, control, Some(0), "NaN");
    assert_eq!(rig.c.mode_of(0), Some(Mode::Fallback));
    assert_eq!(rig.c.last_sent(0).unwrap().kind, CommandKind::HOVER);
    for id in 1..5 {
        assert_eq!(
            rig.c.mode_of(id),
            Some(Mode::Algorithm),
            "drone {id} flies on"
        );
        assert_eq!(
            rig.c.last_sent(id).unwrap().kind,
            CommandKind::VELOCITY_HORIZONTAL
        );
    }
    let recs = rig.records();
    let f = recs
        .iter()
        .find(|r| r.events & R::EVENT_FAULT != 0)
        .unwrap();
    assert!(
        f.rows[0].plugin_command.velocity_mps[0].is_nan(),
        "the log keeps what the plugin said"
    );
    assert!(f.rows[0].sent.is_valid(), "but nothing non-finite was sent");
}

#[test]
fn an_unknown_mode_fails_the_affected_drone_and_reverts() {
    let (rig, control) = fault_rig(4.0);
    check_revert(&rig, control, Some(0), "unknown control mode");
    assert_eq!(rig.c.mode_of(0), Some(Mode::Fallback));
    assert_eq!(rig.c.mode_of(1), Some(Mode::Algorithm));
}

#[test]
fn a_plugin_error_puts_every_drone_in_fallback_and_reverts() {
    let (rig, control) = fault_rig(3.0);
    check_revert(&rig, control, None, "fails on purpose");
    for id in 0..5 {
        assert_eq!(rig.c.mode_of(id), Some(Mode::Fallback));
    }
}

#[test]
fn a_fault_with_nothing_to_revert_to_falls_back_and_is_reported_once() {
    let mut rig = Rig::new("faulty", &[("fault_after", 5.0), ("kind", 3.0)], 3);
    rig.ticks(40);
    rig.c.control().pump();
    assert_eq!(rig.c.generation(), 1, "no previous instance: no revert");
    assert!(rig.c.stats().faults >= 30, "every faulty tick counts");
    assert_eq!(rig.c.stats().reverts, 0);
    let faults = rig
        .events
        .all()
        .into_iter()
        .filter(|e| matches!(e, LogEvent::Fault { .. }))
        .count();
    assert_eq!(faults, 1, "one event per fault episode, not per tick");
    for id in 0..3 {
        assert_eq!(rig.c.mode_of(id), Some(Mode::Fallback));
    }
}

#[test]
fn set_params_by_name_applies_at_a_tick_boundary() {
    let mut rig = Rig::new("template", &[("v_flock", 0.2)], 4);
    rig.ticks(10);
    let (r, _) = rig.control(|c| c.set_params(&params(&[("v_flock", 0.6)])));
    r.unwrap();
    rig.ticks(3);
    let recs = rig.records();
    let at = recs
        .iter()
        .find(|r| r.events & R::EVENT_PARAMS != 0)
        .expect("params tick");
    for r in &recs {
        let v = speed(&r.rows[1].plugin_command);
        let want = if r.tick >= at.tick { 0.6 } else { 0.2 };
        assert!((v - want).abs() < 1e-9, "tick {}: {v}", r.tick);
    }
    let ev = rig.events.all();
    assert!(
        ev.iter().any(
            |e| matches!(e, LogEvent::Params { generation: 1, tick, values }
        if *tick == at.tick && values[0] == 0.6 && values[1] == 1.0)
        ),
        "{ev:?}"
    );
    let control = rig.c.control();
    let e = control.set_params(&params(&[("speed", 1.0)])).unwrap_err();
    assert!(
        e.contains("no parameter `speed`") && e.contains("v_flock, height"),
        "{e}"
    );
    let e = control
        .set_params(&params(&[("v_flock", -1.0)]))
        .unwrap_err();
    assert!(
        e.contains("`v_flock` = -1") && e.contains("[0, 100]"),
        "{e}"
    );
    assert_eq!(control.swap_handle().current().values, vec![0.6, 1.0]);
}

#[test]
fn handover_hands_the_saved_state_to_the_new_instance() {
    // The faulty plugin saves its tick count; the new instance faults (error) after 20 ticks
    // of its own count, so with the hand-over it faults on its first step.
    let mut rig = Rig::new("faulty", &[("fault_after", 1e9)], 2);
    rig.ticks(50);
    let (g, _) = rig.control(|c| {
        c.swap(&request(
            "faulty",
            &[("fault_after", 20.0), ("kind", 3.0)],
            true,
        ))
    });
    assert_eq!(g, Ok(2));
    let recs = rig.records();
    let swap = recs.iter().find(|r| r.events & R::EVENT_SWAP != 0).unwrap();
    assert_ne!(
        swap.events & R::EVENT_FAULT,
        0,
        "faulted at once: it counted on"
    );
    assert!(
        rig.events
            .all()
            .iter()
            .any(|e| matches!(e, LogEvent::PluginSwap { handover: true, .. }))
    );
    assert_eq!(rig.c.generation(), 3, "reverted to the first instance");
}

#[test]
fn a_swap_that_cannot_be_built_is_refused_on_the_control_side() {
    let mut rig = Rig::new("template", &[], 2);
    rig.ticks(3);
    let control = rig.c.control();
    let e = control.swap(&request("nonesuch", &[], false)).unwrap_err();
    assert!(e.contains("unknown plugin nonesuch"), "{e}");
    let e = control
        .swap(&request("template", &[("nope", 1.0)], false))
        .unwrap_err();
    assert!(e.contains("nope"), "{e}");
    rig.ticks(3);
    assert_eq!(rig.c.generation(), 1);
}

#[test]
fn a_fault_leaves_drones_the_plugin_does_not_fly_alone() {
    let mut rig = Rig::new("vasarhelyi", &[], 4);
    rig.ticks(5);
    let (r, _) = rig.control(|c| c.flight(FlightCommand::Hover, &Drones::Ids(vec![1])));
    r.unwrap();
    let (g, _) = rig.control(|c| {
        c.swap(&request(
            "faulty",
            &[("fault_after", 3.0), ("kind", 3.0)],
            false,
        ))
    });
    assert_eq!(g, Ok(2));
    rig.ticks(10);
    assert_eq!(rig.c.generation(), 3);
    assert_eq!(
        rig.c.mode_of(1),
        Some(Mode::Hover),
        "hovering: not the plugin's"
    );
    for id in [0, 2, 3] {
        assert_eq!(rig.c.mode_of(id), Some(Mode::Fallback));
    }
}
