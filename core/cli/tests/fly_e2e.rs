//! The commander end to end, with real processes, sockets and shared memory: `coflyers fly`
//! and `coflyers bridge sim` fly the Vásárhelyi scenario with 16 drones over iceoryx2 and over
//! our authenticated UDP; the flight metrics agree with the offline simulator; the flight log
//! replays bit for bit.

mod flight;

use std::path::Path;
use std::time::Duration;

use coflyers_abi::AgentObservation;
use coflyers_commander::log::{FlightLogReader, Frame, row_in_plugin};
use coflyers_sim::evaluation::Metric;
use coflyers_sim::map::Map;
use coflyers_sim::scenario::{Override, load_file};
use coflyers_sim::world::World;
use flight::{Flight, Link, ports, scenario};

/// Seconds flown.
const FLIGHT_S: f64 = 20.0;
/// Metrics are compared over the settled part, t ≥ this.
const SETTLED_S: f64 = 5.0;

/// Mean of each evaluation_0 value over t ≥ SETTLED_S of the offline simulator.
fn offline_means() -> Vec<f64> {
    let ov = [
        Override::new("number", 16),
        Override::new("time_max", FLIGHT_S),
    ];
    let s = load_file(&scenario(), &ov).unwrap();
    let mut world = World::new(&s, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        coflyers_host::Plugin::from_static(vasarhelyi::vtable(), v, c)
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap();
    world.set_record_trajectory(false);
    world.run(&mut |_, _| {}).unwrap();
    let m = world.metrics();
    let mut sums = vec![0.0; m.names.len()];
    let mut n = 0.0;
    for k in 0..m.len() {
        if m.times_s[k] >= SETTLED_S {
            for (s, v) in sums.iter_mut().zip(m.row(k)) {
                *s += v;
            }
            n += 1.0;
        }
    }
    sums.iter().map(|s| s / n).collect()
}

/// The same metric on the poses the commander acted on (the log's observations).
fn flight_means(log: &Path) -> (Vec<f64>, u64) {
    let ov = [Override::new("number", 16)];
    let s = load_file(&scenario(), &ov).unwrap();
    let map = Map::from_params(&s.map).unwrap();
    let mut metric = Metric::from_name(&s.evaluation_metric_type, &s.evaluation, 16).unwrap();
    let (_, mut reader) = FlightLogReader::open(log).unwrap();
    let mut sums = vec![0.0; metric.width()];
    let (mut n, mut ticks) = (0.0, 0);
    let nudges = vec![[0.5, 0.5]; 16];
    while let Some(f) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = f else { continue };
        ticks += 1;
        if rec.time_s < SETTLED_S || rec.time_s > FLIGHT_S {
            continue;
        }
        let agents: Vec<AgentObservation> = rec
            .drones()
            .iter()
            .filter(|r| row_in_plugin(r))
            .map(|r| r.observation)
            .collect();
        if agents.len() != 16 {
            continue;
        }
        let mut row = vec![0.0; metric.width()];
        metric.evaluate(&agents, &map, &nudges, &mut row);
        for (s, v) in sums.iter_mut().zip(&row) {
            *s += v;
        }
        n += 1.0;
    }
    (sums.iter().map(|s| s / n).collect(), ticks)
}

/// Flies 16 drones airborne for FLIGHT_S at the scenario's 10 Hz and checks the flight.
fn fly_and_compare(test: &str, link: Link) {
    let mut f = Flight::new(test, &[("v", "0-15", link)]);
    f.start_bridge("v", &["--airborne"]);
    let duration = format!("{}", FLIGHT_S + 1.0);
    f.start_commander(&["--airborne", "--rate-hz", "10", "--duration-s", &duration]);
    let status = f.wait_status(
        "16 drones flying under the algorithm",
        Duration::from_secs(20),
        |s| flight::alive(s) == 16 && s.drones.iter().all(|d| d.mode == "algorithm"),
    );
    assert_eq!(status.fleets.len(), 1);
    let c = f.commander.as_mut().unwrap();
    let exit = c.wait(Duration::from_secs(60));
    assert!(exit.success(), "{}", c.log());
    let report: serde_json::Value =
        serde_json::from_str(c.output().lines().last().unwrap()).unwrap();
    assert_eq!(report["faults"], 0, "{report}");
    assert_eq!(report["link_errors"], 0, "{report}");

    let (flown, ticks) = flight_means(&f.log);
    assert!(ticks >= (FLIGHT_S * 10.0) as u64, "{ticks} ticks logged");
    let offline = offline_means();
    eprintln!("{test}: flight {flown:?}\n{test}: offline {offline:?}");
    // Stated tolerance (measured on a 2-core VM: 0.007 in φ_corr, 0.001 in φ_vel, 0.1 % in
    // φ_mnd; the difference is the real-time sampling of poses): φ_corr (order) and φ_vel
    // (speed / v_flock) within 0.05, no more collisions or wall contacts than offline, φ_mnd
    // (mean nearest-neighbour distance term) within 10 %.
    assert!(
        (flown[0] - offline[0]).abs() < 0.05,
        "phi_corr {} vs {}",
        flown[0],
        offline[0]
    );
    assert!(
        (flown[1] - offline[1]).abs() < 0.05,
        "phi_vel {} vs {}",
        flown[1],
        offline[1]
    );
    assert!(
        flown[2] <= offline[2] + 0.01,
        "phi_coll {} vs {}",
        flown[2],
        offline[2]
    );
    assert!(
        flown[3] <= offline[3] + 0.01,
        "phi_wall {} vs {}",
        flown[3],
        offline[3]
    );
    assert!(
        (flown[4] - offline[4]).abs() <= 0.1 * offline[4].abs().max(0.1),
        "phi_mnd {} vs {}",
        flown[4],
        offline[4]
    );

    // The log replays bit for bit.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(flight::repo())
        .arg("replay")
        .arg(&f.log)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains(" 0 mismatches"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn vasarhelyi_16_over_iceoryx2_matches_the_offline_simulator() {
    fly_and_compare("shm16", Link::Shm);
}

#[test]
fn vasarhelyi_16_over_udp_matches_the_offline_simulator() {
    let (c, b) = ports(0);
    fly_and_compare("udp16", Link::Udp(c, b));
}

/// Flies `scenario` (with `set`) through `coflyers fly` and `coflyers bridge sim`, then
/// recomputes from the log's poses, with the simulator's code (`Surroundings`, as `World` uses
/// it), what the plugin must have been handed at each tick, and compares it with the digests
/// the commander logged of what it did hand: obstacle poses, shills, lidar ranges. Returns the
/// ticks compared and how many distinct obstacle digests and lidar ticks with a hit were seen.
fn environment_matches_the_simulator(
    test: &str,
    scenario: &str,
    set: &[&str],
    n: usize,
) -> (u64, usize, u64) {
    use coflyers_sim::surroundings::{Surroundings, ViewDigest};
    let path = flight::repo().join("configs").join(scenario);
    let mut f = Flight::new(test, &[("v", &format!("0-{}", n - 1), Link::Shm)]);
    f.scenario = path.clone();
    f.scenario_set = set
        .iter()
        .flat_map(|s| ["--set".to_string(), s.to_string()])
        .collect();
    f.start_bridge("v", &["--airborne"]);
    f.start_commander(&["--airborne", "--rate-hz", "10", "--duration-s", "8"]);
    let c = f.commander.as_mut().unwrap();
    let exit = c.wait(Duration::from_secs(90));
    assert!(exit.success(), "{}", c.log());

    let ov: Vec<Override> = set.iter().map(|s| Override::parse(s).unwrap()).collect();
    let s = load_file(&path, &ov).unwrap();
    let mut env = Surroundings::from_scenario(&s, n).unwrap();
    let (header, mut reader) = FlightLogReader::open(&f.log).unwrap();
    let period_s = header.period_s;
    let (mut compared, mut last_tick, mut hits) = (0u64, 0u64, 0u64);
    let mut obstacle_digests = std::collections::BTreeSet::new();
    while let Some(fr) = reader.next_frame().unwrap() {
        let Frame::Tick(rec) = fr else { continue };
        // The obstacles move one step per loop period, on the loop's clock.
        for t in last_tick + 1..=rec.tick {
            env.advance(t as f64 * period_s, period_s);
        }
        last_tick = last_tick.max(rec.tick);
        if rec.plugin_ran == 0 {
            continue;
        }
        let agents: Vec<AgentObservation> = rec
            .drones()
            .iter()
            .filter(|r| row_in_plugin(r))
            .map(|r| r.observation)
            .collect();
        env.scan(&agents);
        let (view, lidar) = env.views();
        // SAFETY: the views point into `env`, alive here; the lidar holds `n` agents.
        let want = unsafe { ViewDigest::of(&view, lidar.as_ref(), agents.len()) };
        let logged = ViewDigest {
            obstacles: rec.obstacles_digest,
            shills: rec.shills_digest,
            lidar: rec.lidar_digest,
        };
        assert_eq!(logged, want, "tick {} ({} agents)", rec.tick, agents.len());
        obstacle_digests.insert(want.obstacles);
        if let Some(l) = env.lidar() {
            hits += l.ranges_m()[..agents.len() * l.grid().n_beams()]
                .iter()
                .any(|r| r.is_finite()) as u64;
        }
        compared += 1;
    }
    (compared, obstacle_digests.len(), hits)
}

/// configs/obstacles.toml (four obstacles, one moving; a 60-beam lidar on every drone): the
/// commander hands the plugin what the simulator's code computes from the same poses.
#[test]
fn the_commander_hands_the_plugin_the_simulators_obstacles_shills_and_lidar() {
    let (compared, obstacle_states, hits) =
        environment_matches_the_simulator("env-obstacles", "obstacles.toml", &[], 10);
    assert!(compared >= 60, "{compared} ticks compared");
    assert!(
        obstacle_states >= 60,
        "the moving obstacle moved: {obstacle_states} states"
    );
    assert!(
        hits > 0,
        "the lidar saw the obstacles or walls at {hits} ticks"
    );
}

/// configs/terrain.toml with its lidar on: the lidar's terrain scan and the shills match too.
#[test]
fn the_commander_hands_the_plugin_the_simulators_terrain_lidar() {
    let (compared, _, hits) = environment_matches_the_simulator(
        "env-terrain",
        "terrain.toml",
        &[
            "number=16",
            "sensor.activate=true",
            "sensor.r_sense_max_m=40",
        ],
        16,
    );
    assert!(compared >= 60, "{compared} ticks compared");
    assert!(hits > 0, "the lidar saw the canyon at {hits} ticks");
}
