//! Conformance checks every motion model must pass (run for all three kinds), plus a few
//! model-specific behaviours (per-agent PID memory, the bug #12 fix, yaw wrap, unknown modes,
//! no allocation per step).

use coflyers_abi::{AgentObservation, ControlMode, UpperCommand};
use coflyers_sim::motion::MotionSwarm;
use coflyers_sim::motion::params::{MotionModelKind, MotionParams};

const DT_S: f64 = 0.0025;
const KINDS: [MotionModelKind; 3] = [
    MotionModelKind::PointMass,
    MotionModelKind::PointMassRotation,
    MotionModelKind::Quadcopter,
];

// ---------------------------------------------------------------------------------------------
// Harness.

fn swarm(kind: MotionModelKind, positions: &[[f64; 3]], velocities: &[[f64; 3]]) -> MotionSwarm {
    let m = MotionSwarm::new(kind, &MotionParams::default(), positions, velocities);
    assert_eq!(m.kind(), kind);
    assert_eq!(m.n_agents(), positions.len());
    m
}

fn at_rest(kind: MotionModelKind, positions: &[[f64; 3]]) -> MotionSwarm {
    swarm(kind, positions, &vec![[0.0; 3]; positions.len()])
}

fn command(mode: ControlMode, pos: [f64; 3], vel: [f64; 3]) -> UpperCommand {
    UpperCommand {
        mode,
        position_m: pos,
        velocity_mps: vel,
        ..UpperCommand::default()
    }
}

/// Flies `seconds` under constant `commands` (bottom period = motion step = 2.5 ms), the first
/// bottom call with reset; calls `each(time_s, observations)` after every step and checks that
/// the full state stays finite.
fn fly(
    m: &mut MotionSwarm,
    commands: &[UpperCommand],
    seconds: f64,
    mut each: impl FnMut(f64, &[AgentObservation]),
) {
    let n = m.n_agents();
    let mut obs = vec![AgentObservation::default(); n];
    let mut rows = [0.0; 17];
    let steps = (seconds / DT_S).round() as usize;
    for s in 0..steps {
        m.bottom_control(s == 0, commands, DT_S);
        m.step(DT_S);
        m.observe(&mut obs);
        for i in 0..n {
            let k = m.state_rows(i, &mut rows);
            assert!(
                rows[..k].iter().all(|x| x.is_finite()),
                "{:?} agent {i}: {rows:?}",
                m.kind()
            );
            assert!(m.bottom_rows(i).iter().all(|x| x.is_finite()));
        }
        each((s + 1) as f64 * DT_S, &obs);
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn hspeed(v: [f64; 3]) -> f64 {
    v[0].hypot(v[1])
}

/// The model's horizontal speed limit (m/s) and how far the true speed may exceed it.
fn speed_limit(kind: MotionModelKind) -> (f64, f64) {
    let p = MotionParams::default();
    match kind {
        MotionModelKind::PointMass => (p.point_mass.v_max, 1e-12),
        MotionModelKind::PointMassRotation => (p.point_mass_rotation.speed_max, 1e-12),
        // The quadcopter limits its velocity command; the flown speed may overshoot a little.
        MotionModelKind::Quadcopter => (p.quadcopter.v_max_h, 0.1),
    }
}

/// How close a model holds a position target (m). point_mass_rotation cannot hover: as in the
/// original, rounding-level errors grow into an orbit of radius about speed_max/theta_max.
fn hold_tolerance(kind: MotionModelKind) -> f64 {
    let p = MotionParams::default().point_mass_rotation;
    match kind {
        MotionModelKind::PointMassRotation => 2.0 * p.speed_max / p.theta_max,
        _ => 0.01,
    }
}

// ---------------------------------------------------------------------------------------------
// Generic checks, every model.

#[test]
fn position_command_converges_and_stays_finite() {
    let starts = [[0.0, 0.0, 1.0], [2.0, 1.0, 0.5], [-1.0, 3.0, 1.5]];
    let offset = [0.6, -0.8, 0.3];
    for kind in KINDS {
        let mut m = at_rest(kind, &starts);
        let targets: Vec<[f64; 3]> = starts
            .iter()
            .map(|s| [s[0] + offset[0], s[1] + offset[1], s[2] + offset[2]])
            .collect();
        let cmds: Vec<_> = targets
            .iter()
            .map(|&t| command(ControlMode::POSITION, t, [0.0; 3]))
            .collect();
        let mut worst_late = 0.0f64;
        let mut closest = vec![f64::INFINITY; starts.len()];
        fly(&mut m, &cmds, 60.0, |t, obs| {
            for ((o, &target), c) in obs.iter().zip(&targets).zip(&mut closest) {
                *c = c.min(dist(o.position_m, target));
                if t > 55.0 {
                    worst_late = worst_late.max(dist(o.position_m, target));
                }
            }
        });
        assert!(
            closest.iter().all(|&c| c < 1e-3),
            "{kind:?}: closest approach {closest:?} m"
        );
        let tol = hold_tolerance(kind);
        assert!(
            worst_late < tol,
            "{kind:?}: {worst_late} m from the target over the last 5 s"
        );
    }
}

#[test]
fn horizontal_velocity_is_tracked_while_height_is_held() {
    let v_cmd = [0.06, -0.05, 0.0];
    for kind in KINDS {
        let starts = [[0.0, 0.0, 1.0], [5.0, 5.0, 1.2]];
        let mut m = at_rest(kind, &starts);
        // Desired heights 1.0 and 1.1; the horizontal position rows must be ignored in mode 7.
        let cmds = [
            command(ControlMode::VELOCITY_HORIZONTAL, [50.0, -50.0, 1.0], v_cmd),
            command(ControlMode::VELOCITY_HORIZONTAL, [-50.0, 9.0, 1.1], v_cmd),
        ];
        let (mut worst_v, mut worst_z) = (0.0f64, 0.0f64);
        fly(&mut m, &cmds, 30.0, |t, obs| {
            if t > 20.0 {
                for (o, c) in obs.iter().zip(&cmds) {
                    let dv = [
                        o.velocity_mps[0] - v_cmd[0],
                        o.velocity_mps[1] - v_cmd[1],
                        0.0,
                    ];
                    worst_v = worst_v.max(hspeed(dv) + o.velocity_mps[2].abs());
                    worst_z = worst_z.max((o.position_m[2] - c.position_m[2]).abs());
                }
            }
        });
        assert!(worst_v < 0.003, "{kind:?}: velocity error {worst_v} m/s");
        assert!(worst_z < 0.01, "{kind:?}: height error {worst_z} m");
    }
}

#[test]
fn velocity_control_tracks_3d_velocity() {
    // Mode 6 includes the vertical velocity (the quadcopter's bug #12 fix).
    let v_cmd = [0.05, 0.0, 0.04];
    for kind in KINDS {
        let mut m = at_rest(kind, &[[0.0, 0.0, 1.0]]);
        let cmds = [command(ControlMode::VELOCITY, [9.0, 9.0, 9.0], v_cmd)];
        let mut worst = 0.0f64;
        // The quadcopter first drops (motors start at 0) and its velocity PI recovers slowly.
        fly(&mut m, &cmds, 60.0, |t, obs| {
            if t > 50.0 {
                worst = worst.max(dist(obs[0].velocity_mps, v_cmd));
            }
        });
        assert!(worst < 0.003, "{kind:?}: velocity error {worst} m/s");
    }
}

#[test]
fn speed_limits_are_respected() {
    for kind in KINDS {
        let (limit, over) = speed_limit(kind);
        let mut m = at_rest(kind, &[[0.0, 0.0, 1.0], [0.0, 3.0, 1.0]]);
        // A far position target and a huge velocity feed-forward.
        let cmds = [
            command(ControlMode::POSITION, [1000.0, 0.0, 1.0], [0.0; 3]),
            command(
                ControlMode::VELOCITY_HORIZONTAL,
                [0.0, 0.0, 1.0],
                [0.0, 10.0, 0.0],
            ),
        ];
        let (mut max_speed, mut final_speed) = (0.0f64, [0.0; 2]);
        fly(&mut m, &cmds, 15.0, |_, obs| {
            for (k, o) in obs.iter().enumerate() {
                max_speed = max_speed.max(hspeed(o.velocity_mps));
                final_speed[k] = hspeed(o.velocity_mps);
            }
        });
        assert!(
            max_speed <= limit * (1.0 + over),
            "{kind:?}: {max_speed} > {limit} m/s"
        );
        for s in final_speed {
            assert!(
                s >= 0.97 * limit,
                "{kind:?}: cruises at {s} m/s, limit {limit}"
            );
        }
    }
}

#[test]
fn zero_size_swarm_works() {
    for kind in KINDS {
        let mut m = swarm(kind, &[], &[]);
        assert_eq!(m.n_agents(), 0);
        m.bottom_control(true, &[], DT_S);
        m.step(DT_S);
        m.wrap_periodic([0.0; 3], [1.0; 3], 0b111);
        m.observe(&mut []);
        assert_eq!(m.n_agents(), 0);
    }
}

#[test]
fn observe_at_rest_reports_the_set_positions() {
    let positions = [[1.0, -2.0, 0.5], [-13.2, 6.3, 1.0], [0.0, 0.0, 0.0]];
    let expected_len = |k| {
        if k == MotionModelKind::Quadcopter {
            17
        } else {
            6
        }
    };
    for kind in KINDS {
        let m = at_rest(kind, &positions);
        let mut obs: Vec<AgentObservation> = (0..3)
            .map(|i| AgentObservation {
                id: 10 + i,
                flags: i,
                ..AgentObservation::default()
            })
            .collect();
        m.observe(&mut obs);
        let mut rows = [0.0; 17];
        for (i, o) in obs.iter().enumerate() {
            assert_eq!(
                (o.id, o.flags),
                (10 + i as u32, i as u32),
                "id/flags untouched"
            );
            assert_eq!(o.position_m, positions[i], "{kind:?}");
            assert_eq!(o.velocity_mps, [0.0; 3]);
            assert_eq!(o.acceleration_mps2, [0.0; 3]);
            assert_eq!(o.attitude_rad, [0.0; 3]);
            assert_eq!(m.bottom_rows(i), [0.0; 4]);
            assert_eq!(m.state_len(), expected_len(kind));
            assert_eq!(m.state_rows(i, &mut rows), expected_len(kind));
            assert_eq!(rows[..3], positions[i]);
            if kind == MotionModelKind::Quadcopter {
                assert_eq!(
                    rows[6..],
                    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
                );
            }
        }
    }
}

#[test]
fn periodic_wrap_is_a_single_wrap_on_the_masked_axes() {
    let (min, max) = ([0.0, -5.0, 0.0], [10.0, 5.0, 2.0]);
    let positions = [
        [-1.0, 6.0, 3.0],
        [11.0, -7.0, -0.5],
        [25.0, 0.0, 1.0],
        [5.0, 5.0, 2.0],
    ];
    for kind in KINDS {
        let mut m = at_rest(kind, &positions);
        m.wrap_periodic(min, max, 0b011); // x and y only
        let mut obs = vec![AgentObservation::default(); 4];
        m.observe(&mut obs);
        assert_eq!(obs[0].position_m, [9.0, -4.0, 3.0], "{kind:?}");
        assert_eq!(obs[1].position_m, [1.0, 3.0, -0.5]);
        assert_eq!(obs[2].position_m, [15.0, 0.0, 1.0], "one wrap per call");
        assert_eq!(
            obs[3].position_m,
            [5.0, 5.0, 2.0],
            "the bounds themselves stay"
        );
        m.wrap_periodic(min, max, 0b100);
        m.observe(&mut obs);
        assert_eq!(obs[0].position_m, [9.0, -4.0, 1.0]);
        assert_eq!(obs[1].position_m, [1.0, 3.0, 1.5]);
        let mut rows = [0.0; 17];
        m.state_rows(1, &mut rows);
        assert_eq!(rows[..3], [1.0, 3.0, 1.5], "the true state is wrapped");

        // A flight across the x bound stays in the box.
        let mut m = at_rest(kind, &[[9.5, 0.0, 1.0]]);
        let cmds = [command(
            ControlMode::VELOCITY_HORIZONTAL,
            [0.0, 0.0, 1.0],
            [0.09, 0.0, 0.0],
        )];
        let mut obs = [AgentObservation::default()];
        let mut wrapped = false;
        for s in 0..4000 {
            m.bottom_control(s == 0, &cmds, DT_S);
            m.step(DT_S);
            m.wrap_periodic(min, max, 0b001);
            m.observe(&mut obs);
            let x = obs[0].position_m[0];
            assert!((0.0..=10.0).contains(&x), "{kind:?}: x = {x}");
            wrapped |= x < 5.0;
        }
        assert!(wrapped, "{kind:?} never crossed the bound");
    }
}

#[test]
fn unknown_modes_hold_in_place_without_panicking() {
    let modes = [0, 1, 9, u32::MAX];
    for kind in KINDS {
        let extra: &[u32] = if kind == MotionModelKind::PointMassRotation {
            &[8]
        } else {
            &[]
        };
        for &mode in modes.iter().chain(extra) {
            let start = [1.0, 2.0, 1.0];
            let mut m = swarm(kind, &[start], &[[0.05, -0.02, 0.0]]);
            // Garbage in every row: an unknown mode must not use them.
            let c = UpperCommand {
                mode: ControlMode(mode),
                position_m: [1e9; 3],
                yaw_rad: 1e9,
                velocity_mps: [1e9; 3],
                yaw_rate_radps: 1e9,
                acceleration_mps2: [1e9; 3],
                yaw_acceleration_radps2: 1e9,
                ..UpperCommand::default()
            };
            let mut last = AgentObservation::default();
            let (limit, over) = speed_limit(kind);
            fly(&mut m, &[c], 30.0, |_, obs| {
                last = obs[0];
                assert!(
                    hspeed(last.velocity_mps) <= limit * (1.0 + over),
                    "{kind:?} {last:?}"
                );
            });
            let d = dist(last.position_m, start);
            assert!(
                d < hold_tolerance(kind),
                "{kind:?} mode {mode}: {d} m off, {last:?}"
            );
        }
    }
}

#[test]
fn agents_are_independent_of_each_other() {
    // Per-agent PID memory (bug #13) and no cross-talk in any model: a mixed-mode swarm flies
    // each agent exactly as a swarm of one would.
    let starts = [[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [0.0, 3.0, 1.0]];
    let cmds = [
        command(ControlMode::POSITION, [1.0, 1.0, 1.5], [0.0; 3]),
        command(
            ControlMode::VELOCITY_HORIZONTAL,
            [0.0, 0.0, 0.8],
            [0.05, 0.05, 0.0],
        ),
        command(ControlMode::VELOCITY, [0.0; 3], [0.0, -0.05, 0.05]),
    ];
    for kind in KINDS {
        let mut all = at_rest(kind, &starts);
        let mut singles: Vec<_> = starts.iter().map(|s| at_rest(kind, &[*s])).collect();
        for s in 0..2000 {
            all.bottom_control(s == 0, &cmds, DT_S);
            all.step(DT_S);
            for (m, c) in singles.iter_mut().zip(&cmds) {
                m.bottom_control(s == 0, std::slice::from_ref(c), DT_S);
                m.step(DT_S);
            }
        }
        let (mut a, mut b) = ([0.0; 17], [0.0; 17]);
        for (i, m) in singles.iter().enumerate() {
            all.state_rows(i, &mut a);
            m.state_rows(0, &mut b);
            assert_eq!(a, b, "{kind:?} agent {i}");
            assert_eq!(all.bottom_rows(i), m.bottom_rows(0));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Quadcopter specifics.

#[test]
fn quadcopter_yaw_error_is_wrapped() {
    // Target yaw 2π − 0.3 is 0.3 rad to the right of 0: the drone turns right (negative yaw
    // rate), not 6 rad to the left, and settles at −0.3.
    let mut m = at_rest(MotionModelKind::Quadcopter, &[[0.0, 0.0, 1.0]]);
    let c = UpperCommand {
        yaw_rad: std::f64::consts::TAU - 0.3,
        ..command(ControlMode::POSITION, [0.0, 0.0, 1.0], [0.0; 3])
    };
    m.bottom_control(true, &[c], DT_S);
    assert!(
        m.bottom_rows(0)[0] < 0.0,
        "yaw-rate command {:?}",
        m.bottom_rows(0)
    );
    let mut yaw = 0.0;
    fly(&mut m, &[c], 120.0, |_, obs| yaw = obs[0].attitude_rad[0]);
    assert!((yaw + 0.3).abs() < 0.01, "yaw {yaw}");
}

#[test]
fn quadcopter_mode_7_does_not_hold_yaw() {
    // As in the original: without bit 0 the yaw PID output is dropped.
    let mut m = at_rest(MotionModelKind::Quadcopter, &[[0.0, 0.0, 1.0]]);
    let c = UpperCommand {
        yaw_rad: 1.0,
        ..command(ControlMode::VELOCITY_HORIZONTAL, [0.0, 0.0, 1.0], [0.0; 3])
    };
    m.bottom_control(true, &[c], DT_S);
    assert_eq!(m.bottom_rows(0)[0], 0.0);
}

#[test]
fn quadcopter_hovers_on_its_hover_thrust() {
    // Hover: thrust = m·g = 0.90252 N, motors at sqrt(m·g/(4·ct)) = 1358.82 rad/s.
    let mut m = at_rest(MotionModelKind::Quadcopter, &[[0.0, 0.0, 1.0]]);
    let c = command(ControlMode::HOVER, [0.0, 0.0, 1.0], [0.0; 3]);
    fly(&mut m, &[c], 60.0, |_, _| {});
    let mut rows = [0.0; 17];
    m.state_rows(0, &mut rows);
    assert!(
        (m.bottom_rows(0)[3] - 0.092 * 9.81).abs() < 1e-4,
        "{:?}",
        m.bottom_rows(0)
    );
    for w in &rows[13..] {
        assert!((w - 1358.82).abs() < 0.1, "motor {w}");
    }
    assert!((rows[2] - 1.0).abs() < 0.01, "z {}", rows[2]);
}

// ---------------------------------------------------------------------------------------------
// No allocation per step.

#[global_allocator]
static GLOBAL: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;

#[test]
fn stepping_does_not_allocate() {
    for kind in KINDS {
        let positions: Vec<[f64; 3]> = (0..16).map(|i| [i as f64, 0.0, 1.0]).collect();
        let mut m = at_rest(kind, &positions);
        let cmds: Vec<_> = (0..16)
            .map(|i| {
                command(
                    ControlMode((2 + i % 8) as u32),
                    [0.0, 1.0, 1.2],
                    [0.05, 0.0, 0.0],
                )
            })
            .collect();
        let mut obs = vec![AgentObservation::default(); 16];
        let before = coflyers_testkit::allocations();
        for s in 0..100 {
            m.bottom_control(s == 0, &cmds, DT_S);
            m.step(DT_S);
            m.wrap_periodic([-5.0; 3], [5.0; 3], 0b111);
            m.observe(&mut obs);
        }
        let after = coflyers_testkit::allocations();
        assert_eq!(after - before, 0, "{kind:?} allocated per step");
        // The counter works.
        drop(std::hint::black_box(vec![1u8; 8]));
        assert!(coflyers_testkit::allocations() > after);
    }
}
