//! The loop allocates nothing per tick with the real transports: 16 drones under the Vásárhelyi
//! plugin, 8 behind an iceoryx2 link and 8 behind our authenticated UDP link, each fed by a
//! bridge thread speaking the other end; 5000 counted ticks on this thread, a plugin swap and a
//! parameter change from a control thread in between, and the flight log ring as the sink.

#[path = "common/commander_support.rs"]
mod support;

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use coflyers_abi::ArenaView;
use coflyers_commander::commander::{Commander, Environment, FleetLink, plugin_capacity};
use coflyers_commander::config::{CommanderConfig, InitialMode};
use coflyers_commander::control::api::{ControlApi, PluginRequest};
use coflyers_commander::log::log_ring;
use coflyers_commander::rt::{RealtimePolicy, TickTime};
use coflyers_testkit::allocations;
use coflyers_wire::clock::unix_ns;
use coflyers_wire::frame::Key;
use coflyers_wire::link::{BridgeLink, LinkTiming};
use coflyers_wire::message::{DroneCommand, DroneState};
use coflyers_wire::shm::{ShmBridgeLink, ShmCommanderLink};
use coflyers_wire::udp::{FramedBridgeLink, FramedCommanderLink};

#[global_allocator]
static ALLOC: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;

const WARMUP: usize = 500;
const COUNTED: usize = 5000;

/// A bridge thread: follows the commanded velocities of its drones and publishes their states
/// every millisecond until `stop`.
fn bridge(mut link: Box<dyn BridgeLink>, ids: Vec<u32>, y0: f64, stop: Arc<AtomicBool>) {
    let mut states: Vec<DroneState> = ids
        .iter()
        .enumerate()
        .map(|(k, &d)| DroneState {
            drone: d,
            flags: DroneState::FLAG_FLYING,
            position_m: [k as f64 * 2.0, y0, 1.0],
            battery_frac: 1.0,
            ..DroneState::default()
        })
        .collect();
    let mut cmds: Vec<DroneCommand> = vec![DroneCommand::default(); ids.len()];
    while !stop.load(Ordering::Relaxed) {
        link.poll(unix_ns(), &mut |c| {
            if let Some(k) = ids.iter().position(|&d| d == c.drone) {
                cmds[k] = *c;
            }
        })
        .unwrap();
        for (s, c) in states.iter_mut().zip(&cmds) {
            s.velocity_mps = [c.values[0], c.values[1], 0.0];
            s.position_m[0] += 0.001 * c.values[0];
            s.position_m[1] += 0.001 * c.values[1];
            s.stamp_ns = unix_ns();
        }
        link.send(&states, unix_ns()).unwrap();
        link.heartbeat(unix_ns()).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn ticks_over_iceoryx2_and_udp_do_not_allocate() {
    let timing = LinkTiming::default();
    let a: Vec<u32> = (0..8).collect();
    let b: Vec<u32> = (8..16).collect();
    let fleet = format!("noalloc-{}", std::process::id());
    let shm_c = ShmCommanderLink::open(&fleet, &a, timing).unwrap();
    let shm_b = ShmBridgeLink::open(&fleet, &a, timing).unwrap();
    let key = Key::from_bytes(&[3u8; 32]).unwrap();
    let (cs, bs) = (
        UdpSocket::bind("127.0.0.1:0").unwrap(),
        UdpSocket::bind("127.0.0.1:0").unwrap(),
    );
    let (ca, ba) = (cs.local_addr().unwrap(), bs.local_addr().unwrap());
    let udp_c = FramedCommanderLink::from_std(cs, ba, key.clone(), &b, timing).unwrap();
    let udp_b = FramedBridgeLink::from_std(bs, ca, key, &b, timing).unwrap();

    let stop = Arc::new(AtomicBool::new(false));
    let threads = vec![
        {
            let (ids, stop) = (a.clone(), stop.clone());
            std::thread::spawn(move || bridge(Box::new(shm_b), ids, 0.0, stop))
        },
        {
            let (ids, stop) = (b.clone(), stop.clone());
            std::thread::spawn(move || bridge(Box::new(udp_b), ids, 3.0, stop))
        },
    ];

    let mut config = CommanderConfig {
        rate_hz: 1000.0,
        initial_mode: InitialMode::Algorithm,
        ..Default::default()
    };
    config.realtime.policy = RealtimePolicy::Off;
    let fleets = vec![
        FleetLink {
            name: "shm".into(),
            drones: a.clone(),
            link: Box::new(shm_c),
        },
        FleetLink {
            name: "udp".into(),
            drones: b.clone(),
            link: Box::new(udp_c),
        },
    ];
    let env = Environment::arena_only(ArenaView {
        min_m: [-50.0, -50.0, 0.0],
        max_m: [80.0, 50.0, 5.0],
        ..Default::default()
    });
    let capacity = plugin_capacity(&fleets, &env);
    let factory = support::factory(capacity);
    let (plugin, values, name) = factory(&PluginRequest {
        plugin: "vasarhelyi".into(),
        params: Vec::new(),
        handover: false,
    })
    .unwrap();
    let (producer, mut consumer) = log_ring(64);
    let mut commander = Commander::builder(config)
        .fleets(fleets)
        .environment(env)
        .plugin(plugin, name, values)
        .factory(factory)
        .sink(Box::new(producer))
        .build()
        .unwrap();
    let control = commander.control();
    let drain = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut n = 0u64;
            while !stop.load(Ordering::Relaxed) {
                while consumer.pop_with(|_| n += 1) {}
                std::thread::sleep(Duration::from_millis(2));
            }
            n
        })
    };
    let swapper = {
        let control = control.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(1500));
            let g = control
                .swap(&PluginRequest {
                    plugin: "template".into(),
                    params: vec![("v_flock".into(), 0.3)],
                    handover: false,
                })
                .unwrap();
            std::thread::sleep(Duration::from_millis(1000));
            control.set_params(&[("v_flock".into(), 0.5)]).unwrap();
            g
        })
    };

    for _ in 0..WARMUP {
        commander.tick(TickTime::now());
        std::thread::sleep(Duration::from_millis(1));
    }
    let before = allocations();
    for _ in 0..COUNTED {
        commander.tick(TickTime::now());
        std::thread::sleep(Duration::from_millis(1));
    }
    let allocated = allocations() - before;
    let generation = swapper.join().unwrap();
    stop.store(true, Ordering::Relaxed);
    let records = drain.join().unwrap();
    for t in threads {
        t.join().unwrap();
    }
    assert_eq!(generation, 2);
    assert!(
        records >= (WARMUP + COUNTED) as u64 / 2,
        "{records} records drained"
    );
    let stats = commander.stats();
    assert_eq!(stats.link_errors, 0);
    assert_eq!(
        allocated, 0,
        "the loop allocated {allocated} times in {COUNTED} ticks over iceoryx2 + UDP"
    );
    // Both links carried states all along.
    for d in 0..16 {
        assert!(commander.last_sent(d).is_some());
    }
}
