//! The loop's handling of poses and links: stale, lost, bridge-reported loss, a dead link,
//! foreign and old states; commands for every drone every tick; the tick record; the safety
//! filter in the loop; construction errors.

#[path = "common/commander_support.rs"]
mod support;

use coflyers_abi::{AgentObservation, ArenaView};
use coflyers_commander::commander::{
    Commander, CommanderError, Environment, FleetLink, OBS_EXCLUDED,
};
use coflyers_commander::config::{CommanderConfig, InitialMode};
use coflyers_commander::control::api::{ControlApi, PluginRequest};
use coflyers_commander::log::record::TickRecord as R;
use coflyers_commander::modes::Mode;
use coflyers_commander::rt::RealtimePolicy;
use coflyers_commander::safety::FLAG_GEOFENCE_EDGE;
use coflyers_wire::link::PeerStatus;
use coflyers_wire::message::{CommandKind, DroneState};
use support::*;

fn config() -> CommanderConfig {
    let mut c = CommanderConfig {
        rate_hz: 100.0,
        initial_mode: InitialMode::Algorithm,
        stale_after_s: 0.05,
        lost_after_s: 0.2,
        ..Default::default()
    };
    c.realtime.policy = RealtimePolicy::Off;
    c
}

fn arena() -> Environment {
    Environment::arena_only(ArenaView {
        min_m: [-30.0, -30.0, 0.0],
        max_m: [30.0, 30.0, 5.0],
        ..Default::default()
    })
}

fn excluded(r: &Rec, row: usize) -> bool {
    r.rows[row].observation.flags & OBS_EXCLUDED != 0
}

#[test]
fn stale_poses_are_flagged_and_fall_back_lost_ones_are_left_out() {
    let sink = RecordingSink::default();
    let recs = sink.records.clone();
    let (mut c, b) = build(
        config(),
        &[("v", vec![0, 1, 2, 3])],
        arena(),
        "faulty",
        &params(&[("speed", 0.2)]),
        Box::new(sink),
    );
    let mut fleet = Fleet::line(&[0, 1, 2, 3], 0.7);
    let mut clock = Clock::new(100.0);
    let mut run = |c: &mut Commander, silent: Option<u32>, n: usize| {
        for _ in 0..n {
            fleet.advance(&b[0], 0.01);
            let stamp = clock.unix_ns();
            for s in &mut fleet.states {
                s.stamp_ns = stamp;
                if Some(s.drone) != silent {
                    b[0].push(*s);
                }
            }
            c.tick(clock.next());
        }
    };
    run(&mut c, None, 10);
    assert!(
        recs.lock()
            .unwrap()
            .iter()
            .all(|r| r.rows.iter().all(|d| d.observation.flags == 0))
    );
    // Drone 2 goes silent: stale after 0.05 s (flagged, falls back, still an input).
    run(&mut c, Some(2), 7);
    {
        let recs = recs.lock().unwrap();
        let r = recs.last().unwrap();
        assert_ne!(
            r.rows[2].observation.flags & AgentObservation::FLAG_STALE,
            0
        );
        assert_ne!(
            r.rows[2].observation.flags & AgentObservation::FLAG_INACTIVE,
            0
        );
        assert!(!excluded(r, 2), "a stale drone is still a neighbour");
        assert!(r.rows[2].pose_age_s > 0.05);
    }
    assert_eq!(c.mode_of(2), Some(Mode::Fallback));
    assert_eq!(c.last_sent(2).unwrap().kind, CommandKind::HOVER);
    // Lost after 0.2 s: left out of the plugin input; the others fly on.
    run(&mut c, Some(2), 20);
    let recs = recs.lock().unwrap();
    let r = recs.last().unwrap();
    assert!(excluded(r, 2));
    for row in [0, 1, 3] {
        assert!(!excluded(r, row));
        assert_eq!(r.rows[row].sent.kind, CommandKind::VELOCITY_HORIZONTAL);
        assert_eq!(r.rows[row].mode, Mode::Algorithm as u32);
    }
    assert_eq!(
        r.rows[2].plugin_command.mode.0, 0,
        "no plugin command for a lost drone"
    );
    assert_eq!(
        b[0].command(2).tick,
        r.tick,
        "lost drones are still commanded"
    );
    assert_eq!(b[0].command(2).kind, CommandKind::HOVER);
    let lost_at = recs.iter().position(|r| excluded(r, 2)).unwrap();
    assert_ne!(
        recs[lost_at].events & R::EVENT_LINK,
        0,
        "losing a drone is an event"
    );
    let snap = c.control().snapshot();
    assert!(snap.drones[2].lost && snap.drones[2].stale_ticks >= 10);
    assert!(!snap.drones[0].lost && snap.drones[0].stale_ticks == 0);
}

#[test]
fn a_bridge_reported_loss_or_a_lost_link_removes_the_drones() {
    let (mut c, b) = build(
        config(),
        &[("a", vec![0, 1]), ("b", vec![2, 3])],
        arena(),
        "faulty",
        &[],
        null_sink(),
    );
    let mut fa = Fleet::line(&[0, 1], 0.7);
    let mut fb = Fleet::line(&[2, 3], 0.7);
    let mut clock = Clock::new(100.0);
    for k in 0..20 {
        if k == 5 {
            fa.states[1].flags |= DroneState::FLAG_LOST;
        }
        if k == 10 {
            b[1].set_peer(PeerStatus::Lost);
        }
        fa.publish(&b[0], clock.unix_ns());
        fb.publish(&b[1], clock.unix_ns());
        c.tick(clock.next());
    }
    assert_eq!(c.mode_of(0), Some(Mode::Algorithm));
    assert_eq!(c.mode_of(1), Some(Mode::Fallback), "the bridge said lost");
    assert_eq!(c.mode_of(2), Some(Mode::Fallback), "its link is lost");
    assert_eq!(c.mode_of(3), Some(Mode::Fallback));
    let st = c.control().status();
    assert_eq!(st.fleets[1].peer, "lost");
    assert_eq!(st.fleets[0].peer, "alive");
    assert!(st.drones[2].lost && !st.drones[0].lost);
    assert_eq!(st.drones[2].fleet, "b");
}

#[test]
fn every_drone_of_every_fleet_is_commanded_every_tick() {
    let mut cfg = config();
    cfg.initial_mode = InitialMode::Idle;
    let (mut c, b) = build(
        cfg,
        &[("a", vec![3, 1]), ("b", vec![7])],
        arena(),
        "template",
        &[],
        null_sink(),
    );
    let mut clock = Clock::new(100.0);
    for _ in 0..25 {
        let out = c.tick(clock.next());
        for (bridge, id) in [(&b[0], 3), (&b[0], 1), (&b[1], 7)] {
            let cmd = bridge.command(id);
            assert_eq!(
                (cmd.drone, cmd.tick, cmd.kind),
                (id, out.tick, CommandKind::NONE)
            );
            assert!(cmd.is_valid());
        }
        assert!(!out.plugin_ran, "no poses: nothing to run the plugin on");
    }
    for bridge in &b {
        assert_eq!((bridge.batches(), bridge.heartbeats()), (25, 25));
    }
    assert_eq!(c.drone_ids(), &[1, 3, 7], "rows in id order");
}

#[test]
fn foreign_and_out_of_order_states_are_ignored() {
    let (mut c, b) = build(
        config(),
        &[("a", vec![0]), ("b", vec![1])],
        arena(),
        "faulty",
        &[],
        null_sink(),
    );
    let mut clock = Clock::new(100.0);
    let good = DroneState {
        drone: 0,
        stamp_ns: clock.unix_ns(),
        position_m: [1.0, 1.0, 1.0],
        ..Default::default()
    };
    b[0].push(good);
    // Drone 1 does not live behind link a.
    b[0].push(DroneState { drone: 1, ..good });
    // An older state of drone 0 arrives after the newer one.
    b[0].push(DroneState {
        stamp_ns: good.stamp_ns - 1,
        position_m: [9.0, 9.0, 9.0],
        ..good
    });
    c.tick(clock.next());
    assert_eq!(c.stats().foreign_states, 1);
    let st = c.control().status();
    assert_eq!(st.drones[0].position_m, [1.0, 1.0, 1.0]);
    assert_eq!(st.drones[1].pose_age_s, None, "drone 1 has no pose");
}

#[test]
fn records_carry_what_the_plugin_saw_and_what_was_sent() {
    let sink = RecordingSink::default();
    let recs = sink.records.clone();
    let (mut c, b) = build(
        config(),
        &[("v", vec![4, 9])],
        arena(),
        "vasarhelyi",
        &[],
        Box::new(sink),
    );
    let mut fleet = Fleet::line(&[4, 9], 1.0);
    let mut clock = Clock::new(100.0);
    for k in 0..3 {
        fleet.advance(&b[0], 0.01);
        if k == 2 {
            // The bridge's own failsafe and a low battery show in the record's bridge fields.
            fleet.states[1].flags |= DroneState::FLAG_FAILSAFE | DroneState::FLAG_BATTERY_LOW;
            fleet.states[1].battery_frac = 0.08;
        }
        fleet.publish(&b[0], clock.unix_ns());
        c.tick(clock.next());
    }
    let recs = recs.lock().unwrap();
    assert_eq!(recs.len(), 3);
    assert_eq!(recs[0].rows[1].bridge_flags, DroneState::FLAG_FLYING);
    assert_eq!(recs[0].rows[1].battery_frac, 0.9);
    assert_eq!(
        recs[2].rows[1].bridge_flags,
        DroneState::FLAG_FLYING | DroneState::FLAG_FAILSAFE | DroneState::FLAG_BATTERY_LOW
    );
    assert_eq!(recs[2].rows[1].battery_frac, 0.08);
    assert_eq!(recs[2].rows[0].bridge_flags, DroneState::FLAG_FLYING);
    for (k, r) in recs.iter().enumerate() {
        assert_eq!(r.tick, k as u64);
        assert_eq!(r.generation, 1);
        assert!(r.plugin_ran);
        assert_eq!(r.rows.len(), 2);
        assert_eq!(r.rows[0].observation.id, 4);
        assert_eq!(r.rows[1].observation.id, 9);
        assert_eq!(r.rows[0].sent.drone, 4);
        assert_eq!(r.rows[0].sent.tick, r.tick);
        assert_eq!(r.rows[0].pose_age_s, 0.0, "states arrived at the tick");
        assert_eq!(r.rows[0].mode, Mode::Algorithm as u32);
    }
    let last = recs.last().unwrap();
    assert_eq!(
        last.rows[1].observation.position_m,
        fleet.states[1].position_m
    );
    assert_eq!(
        last.rows[1].observation.velocity_mps,
        fleet.states[1].velocity_mps
    );
}

#[test]
fn the_safety_filter_acts_in_the_loop() {
    // The faulty plugin flies +x at 0.5 m/s; a drone 0.1 m from the +x wall must not.
    let (mut c, b) = build(
        config(),
        &[("v", vec![0, 1])],
        arena(),
        "faulty",
        &params(&[("speed", 0.5)]),
        null_sink(),
    );
    let mut fleet = Fleet::line(&[0, 1], 1.0);
    fleet.states[0].position_m = [29.9, 0.0, 1.0];
    fleet.states[0].velocity_mps = [0.0; 3];
    fleet.states[1].position_m = [0.0, 0.0, 1.0];
    fleet.states[1].velocity_mps = [0.5, 0.0, 0.0];
    let mut clock = Clock::new(100.0);
    fleet.publish(&b[0], clock.unix_ns());
    c.tick(clock.next());
    assert_eq!(c.last_sent(0).unwrap().values[0], 0.0);
    assert_ne!(c.last_safety_flags(0).unwrap() & FLAG_GEOFENCE_EDGE, 0);
    assert_eq!(c.last_sent(1).unwrap().values[0], 0.5);
    assert_eq!(c.last_safety_flags(1), Some(0));
}

#[test]
fn bad_setups_are_refused_naming_the_problem() {
    let try_build = |cfg: CommanderConfig, fleets: Vec<(&str, Vec<u32>)>, cap: usize| {
        let links: Vec<FleetLink> = fleets
            .iter()
            .map(|(n, ids)| FleetLink {
                name: n.to_string(),
                drones: ids.clone(),
                link: test_link(n).0,
            })
            .collect();
        let f = factory(coflyers_abi::Capacity {
            max_agents: cap,
            max_shills: 0,
        });
        let (h, v, name) = f(&PluginRequest {
            plugin: "template".into(),
            params: vec![],
            handover: false,
        })
        .unwrap();
        Commander::builder(cfg)
            .fleets(links)
            .plugin(h, name, v)
            .factory(f)
            .sink(null_sink())
            .build()
            .err()
            .map(|e| (e.to_string(), e))
    };
    let (m, e) = try_build(config(), vec![("a", vec![0, 1]), ("b", vec![1])], 8).unwrap();
    assert!(
        matches!(e, CommanderError::DuplicateDrone { drone: 1, .. }),
        "{m}"
    );
    assert!(m.contains("`a`") && m.contains("`b`"), "{m}");
    let (m, _) = try_build(config(), vec![("a", vec![300])], 8).unwrap();
    assert!(m.contains("fleet `a`") && m.contains("300"), "{m}");
    let (m, _) = try_build(config(), vec![("big", (0..65).collect())], 100).unwrap();
    assert!(
        m.contains("`big` lists 65 drones") && m.contains("64"),
        "{m}"
    );
    let (m, _) = try_build(config(), vec![("a", vec![])], 8).unwrap();
    assert!(m.contains("no drones"), "{m}");
    let (m, _) = try_build(config(), vec![("a", vec![0, 1, 2])], 2).unwrap();
    assert!(
        m.contains("created for 2 agents") && m.contains("needs 3"),
        "{m}"
    );
    let mut bad = config();
    bad.rate_hz = 2000.0;
    let (m, e) = try_build(bad, vec![("a", vec![0])], 8).unwrap();
    assert!(
        matches!(e, CommanderError::Config(_)) && m.contains("rate_hz"),
        "{m}"
    );
    assert!(try_build(config(), vec![("a", vec![0, 1])], 8).is_none());
}

/// Issue 16 items 4 and 12: a finite but huge pose (x = 1e21, as a valid-MAC frame or a
/// CoFlyers package can carry) or an impossible battery never reaches the plugin; it is
/// refused and counted for that drone, visible in the status; a drone never heard from is
/// not reported as flying the algorithm.
#[test]
fn huge_poses_and_impossible_batteries_are_refused_and_counted_per_drone() {
    let mut cfg = config();
    cfg.status_every_ticks = 1;
    let (mut c, b) = build(
        cfg,
        &[("a", vec![0]), ("b", vec![1])],
        arena(),
        "faulty",
        &[],
        null_sink(),
    );
    let mut clock = Clock::new(100.0);
    let good = DroneState {
        drone: 0,
        stamp_ns: clock.unix_ns(),
        position_m: [1.0, 1.0, 1.0],
        battery_frac: 0.8,
        ..Default::default()
    };
    b[0].push(good);
    c.tick(clock.next());
    let hostile = [
        DroneState {
            position_m: [1e21, 1.0, 1.0],
            ..good
        },
        DroneState {
            velocity_mps: [0.0, -1e9, 0.0],
            ..good
        },
        DroneState {
            battery_frac: 1e28,
            ..good
        },
        DroneState {
            battery_frac: -0.5,
            ..good
        },
        DroneState {
            battery_frac: 1.5,
            ..good
        },
    ];
    for (k, h) in hostile.iter().enumerate() {
        b[0].push(DroneState {
            stamp_ns: good.stamp_ns + 1 + k as u64,
            ..*h
        });
        c.tick(clock.next());
    }
    let st = c.control().status();
    let d0 = &st.drones[0];
    assert_eq!(
        d0.position_m,
        [1.0, 1.0, 1.0],
        "the huge pose was not taken"
    );
    assert_eq!(d0.battery_frac, Some(0.8));
    assert_eq!(d0.rejected_states, 5);
    assert_eq!(d0.mode, "algorithm");
    let d1 = &st.drones[1];
    assert_eq!(d1.rejected_states, 0, "counted per drone");
    assert_eq!(d1.pose_age_s, None);
    assert_eq!(
        d1.mode, "no_pose",
        "never heard from: not flying the algorithm"
    );
    // A good state after them is taken as usual.
    b[0].push(DroneState {
        stamp_ns: good.stamp_ns + 100,
        position_m: [2.0, 1.0, 1.0],
        ..good
    });
    c.tick(clock.next());
    assert_eq!(c.control().status().drones[0].position_m, [2.0, 1.0, 1.0]);
}
