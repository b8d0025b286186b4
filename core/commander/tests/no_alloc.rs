//! The loop does not allocate: 16 drones in two fleets under the Vásárhelyi plugin in the map of
//! configs/obstacles.toml (moving obstacle, lidar), poses every tick, ≥ 5000 counted ticks on this thread with a swap, a parameter change, a plugin fault
//! and its revert, and operator commands in between (made on a control thread).

#[path = "common/commander_support.rs"]
mod support;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use coflyers_commander::commander::{Environment, NullSink};
use coflyers_commander::config::{CommanderConfig, InitialMode};
use coflyers_commander::control::api::{ControlApi, Drones, FlightCommand, PluginRequest};
use coflyers_commander::modes::Mode;
use coflyers_commander::rt::RealtimePolicy;
use support::*;

#[global_allocator]
static ALLOC: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;

const WARMUP: u64 = 300;
const COUNTED: u64 = 5000;

fn wait_for_tick(ticks: &AtomicU64, t: u64) {
    let start = Instant::now();
    while ticks.load(Ordering::Acquire) < t {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "loop stalled before tick {t}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn ticks_do_not_allocate_through_swaps_params_faults_and_operator_commands() {
    let mut config = CommanderConfig {
        rate_hz: 100.0,
        initial_mode: InitialMode::Algorithm,
        ..Default::default()
    };
    config.realtime.policy = RealtimePolicy::Off;
    let a: Vec<u32> = (0..8).collect();
    let b: Vec<u32> = (8..16).collect();
    // configs/obstacles.toml's map: four obstacles (one moving on the loop's clock), walls and
    // a 60-beam lidar scanned for every drone at every tick.
    let scenario = coflyers_sim::scenario::load_file(
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/obstacles.toml").as_ref(),
        &[],
    )
    .unwrap();
    let env = Environment::from_scenario(&scenario, 16).unwrap();
    assert!(env.lidar().is_some() && !env.map().obstacles.is_empty());
    let (mut c, bridges) = build(
        config,
        &[("a", a.clone()), ("b", b.clone())],
        env,
        "vasarhelyi",
        &[],
        Box::new(NullSink::new()),
    );
    let mut fa = Fleet::line(&a, 0.7);
    let mut fb = Fleet::line(&b, 0.7);
    for s in &mut fb.states {
        s.position_m[1] += 3.0;
    }
    let mut clock = Clock::new(100.0);
    let dt = 0.01;
    let ticks = Arc::new(AtomicU64::new(0));
    let control_done = Arc::new(AtomicBool::new(false));
    let control = c.control();

    let driver = {
        let ticks = ticks.clone();
        let done = control_done.clone();
        std::thread::spawn(move || {
            let t0 = WARMUP;
            wait_for_tick(&ticks, t0 + 500);
            let g_template = control
                .swap(&PluginRequest {
                    plugin: "template".into(),
                    params: params(&[("v_flock", 0.3)]),
                    handover: false,
                })
                .expect("swap to template");
            wait_for_tick(&ticks, t0 + 1200);
            control
                .set_params(&params(&[("v_flock", 0.5)]))
                .expect("set_params");
            wait_for_tick(&ticks, t0 + 1800);
            let g_faulty = control
                .swap(&PluginRequest {
                    plugin: "faulty".into(),
                    params: params(&[("fault_after", 100.0), ("kind", 2.0)]),
                    handover: false,
                })
                .expect("swap to faulty");
            // The NaN fault reverts to the template; drone 0 falls back.
            let start = Instant::now();
            while {
                control.pump();
                control.swap_handle().faults_and_reverts().1 < 1
            } {
                assert!(start.elapsed() < Duration::from_secs(30), "no revert");
                std::thread::sleep(Duration::from_millis(1));
            }
            wait_for_tick(&ticks, t0 + 2600);
            control
                .flight(FlightCommand::Algorithm, &Drones::All)
                .expect("algorithm");
            wait_for_tick(&ticks, t0 + 3000);
            control
                .flight(FlightCommand::Hover, &Drones::Ids(vec![3, 12]))
                .expect("hover");
            wait_for_tick(&ticks, t0 + 3400);
            control
                .flight(FlightCommand::Algorithm, &Drones::Ids(vec![3, 12]))
                .expect("algorithm again");
            done.store(true, Ordering::Release);
            (
                g_template,
                g_faulty,
                control.swap_handle().dropped_instances(),
            )
        })
    };

    let mut step = |c: &mut coflyers_commander::commander::Commander| {
        fa.advance(&bridges[0], dt);
        fb.advance(&bridges[1], dt);
        let stamp = clock.unix_ns();
        fa.publish(&bridges[0], stamp);
        fb.publish(&bridges[1], stamp);
        let out = c.tick(clock.next());
        ticks.store(out.tick + 1, Ordering::Release);
        // Leave the control thread time to act (sleeping does not allocate).
        std::thread::sleep(Duration::from_micros(100));
    };
    for _ in 0..WARMUP {
        step(&mut c);
    }
    let before = coflyers_testkit::allocations();
    let mut n = 0u64;
    while n < COUNTED || !control_done.load(Ordering::Acquire) {
        step(&mut c);
        n += 1;
        if driver.is_finished() && !control_done.load(Ordering::Acquire) {
            break; // the control thread failed: its panic is reported by join below
        }
        assert!(n < 1_000_000, "control thread never finished");
    }
    let allocated = coflyers_testkit::allocations() - before;
    let (g_template, g_faulty, _) = driver.join().expect("control thread");
    assert_eq!(
        allocated, 0,
        "the loop allocated {allocated} times in {n} ticks"
    );

    assert!(n >= COUNTED);
    assert_eq!((g_template, g_faulty), (2, 3));
    assert_eq!(
        c.generation(),
        4,
        "reverted to the template as generation 4"
    );
    assert!(c.stats().faults >= 1);
    assert_eq!(c.stats().reverts, 1);
    assert_eq!(c.stats().records_dropped, 0);
    let control = c.control();
    control.pump();
    assert_eq!(control.swap_handle().current().name, "template");
    assert_eq!(control.swap_handle().current().values[0], 0.5);
    assert_eq!(
        control.swap_handle().dropped_instances(),
        2,
        "vasarhelyi and the faulty instance were dropped on the control side"
    );
    for id in 0..16 {
        assert_eq!(c.mode_of(id), Some(Mode::Algorithm), "drone {id}");
    }
    assert_eq!(bridges[0].batches(), WARMUP + n);
}
