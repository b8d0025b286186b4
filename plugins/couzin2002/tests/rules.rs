//! The Couzin rules on hand-made swarms, in the default (paper) mode and the original's mode:
//! zones, field of view, the choice of direction, the noise rotation, the draw order, the modes.

use std::f64::consts::PI;

use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, ControlMode, Env, Input, RandomSource, RandomStream,
    SwarmAlgorithm, UpperCommand,
};
use couzin2002::{Couzin2002, Params};

/// A stream with fixed values that logs the kind of each draw.
struct Fixed {
    u: f64,
    z: f64,
    log: Vec<char>,
}

impl RandomStream for Fixed {
    fn uniform(&mut self) -> f64 {
        self.log.push('u');
        self.u
    }
    fn normal(&mut self) -> f64 {
        self.log.push('n');
        self.z
    }
}

fn agent(p: [f64; 3], v: [f64; 3]) -> AgentObservation {
    AgentObservation {
        position_m: p,
        velocity_mps: v,
        ..Default::default()
    }
}

/// Parameter values: v_flock 2, r_rep 1, dro 2 (r_o = 3), dra 4 (r_a = 7), alpha 135°.
fn values(sigma: f64, dim: f64, compat: f64) -> Vec<f64> {
    vec![
        2.0,
        1.0,
        2.0,
        4.0,
        135.0 / 180.0 * PI,
        sigma,
        dim,
        0.8,
        compat,
    ]
}

fn run(
    values: &[f64],
    agents: &[AgentObservation],
    u: f64,
    z: f64,
) -> (Vec<UpperCommand>, Vec<char>) {
    let capacity = Capacity {
        max_agents: agents.len(),
        max_shills: 0,
    };
    let mut plugin = Couzin2002::create(values, capacity).unwrap();
    let env = Env {
        arena: ArenaView::default(),
        shills: &[],
        obstacles: &[],
        faces: &[],
        terrain: None,
    };
    let input = Input {
        time_s: 0.0,
        dt_s: 0.1,
        agents,
        own: &[],
        heard: None,
        env,
        lidar: None,
    };
    let mut stream = Fixed {
        u,
        z,
        log: Vec::new(),
    };
    let mut random = RandomSource::lend(&mut stream);
    let mut out = vec![UpperCommand::default(); agents.len()];
    plugin.step(&input, &mut random, &mut out).unwrap();
    (out, stream.log)
}

fn assert_close(a: [f64; 3], b: [f64; 3], tol: f64) {
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() <= tol, "{a:?} vs {b:?}");
    }
}

const EPS: f64 = 1e-8;
const FOCAL_V: [f64; 3] = [1.5, 0.0, 0.0];

/// The focal agent 0 at the origin heading +x, plus `others` (position, velocity).
fn swarm(others: &[([f64; 3], [f64; 3])]) -> Vec<AgentObservation> {
    let mut a = vec![agent([0.0; 3], FOCAL_V)];
    a.extend(others.iter().map(|&(p, v)| agent(p, v)));
    a
}

#[test]
fn repulsion_wins_and_points_away() {
    let agents = swarm(&[
        ([0.5, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([2.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ]);
    for compat in [0.0, 1.0] {
        let (out, _) = run(&values(0.0, 3.0, compat), &agents, 0.5, 0.0);
        assert_close(out[0].velocity_mps, [-2.0, 0.0, 0.0], 1e-15);
    }
}

#[test]
fn unseen_neighbours_are_ignored() {
    // Straight behind the focal agent (180° > 135°): it keeps its own heading V̂ = v/(|v|+1e-8).
    let agents = swarm(&[([-0.5, 0.0, 0.0], [0.0, 1.0, 0.0])]);
    for compat in [0.0, 1.0] {
        let (out, _) = run(&values(0.0, 3.0, compat), &agents, 0.5, 0.0);
        let want = if compat > 0.0 {
            2.0 * 1.5 / (1.5 + EPS)
        } else {
            2.0
        };
        assert_close(out[0].velocity_mps, [want, 0.0, 0.0], 1e-15);
    }
}

#[test]
fn orientation_includes_own_heading_only_in_the_default_mode() {
    let agents = swarm(&[([2.0, 0.0, 0.0], [0.0, 3.0, 0.0])]);
    let (out, _) = run(&values(0.0, 3.0, 1.0), &agents, 0.5, 0.0);
    assert_close(
        out[0].velocity_mps,
        [0.0, 2.0 * 3.0 / (3.0 + EPS), 0.0],
        1e-15,
    );
    let (out, _) = run(&values(0.0, 3.0, 0.0), &agents, 0.5, 0.0);
    let s = 2.0 * std::f64::consts::FRAC_1_SQRT_2;
    assert_close(out[0].velocity_mps, [s, s, 0.0], 1e-8);
}

#[test]
fn attraction_alone_points_to_the_neighbours() {
    let agents = swarm(&[
        ([5.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, 8.0], [1.0, 0.0, 0.0]),
    ]);
    for compat in [0.0, 1.0] {
        let (out, _) = run(&values(0.0, 3.0, compat), &agents, 0.5, 0.0);
        assert_close(out[0].velocity_mps, [2.0, 0.0, 0.0], 1e-15);
    }
}

#[test]
fn orientation_and_attraction_are_averaged() {
    // Two in the zone of orientation heading +y, one in the zone of attraction along +x.
    let agents = swarm(&[
        ([2.0, 0.5, 0.0], [0.0, 1.0, 0.0]),
        ([2.0, -0.5, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 5.0, 0.0], [1.0, 0.0, 0.0]),
    ]);
    // Original: ½(d_o + d_a) unnormalised, d_o = 2ŷ/(1 + 1e-8), d_a = ŷ: v_flock·(0, ~1.5, 0).
    let (out, _) = run(&values(0.0, 3.0, 1.0), &agents, 0.5, 0.0);
    assert_close(
        out[0].velocity_mps,
        [0.0, 2.0 / (1.0 + EPS) + 1.0, 0.0],
        1e-14,
    );
    // Default: d_o = unit(2ŷ + x̂), d_a = ŷ, their mean normalised, at v_flock.
    let (out, _) = run(&values(0.0, 3.0, 0.0), &agents, 0.5, 0.0);
    let d_o = [1.0 / 5f64.sqrt(), 2.0 / 5f64.sqrt()];
    let m = [0.5 * d_o[0], 0.5 * (d_o[1] + 1.0)];
    let len = m[0].hypot(m[1]);
    assert_close(
        out[0].velocity_mps,
        [2.0 * m[0] / len, 2.0 * m[1] / len, 0.0],
        1e-8,
    );
}

#[test]
fn draws_three_uniforms_per_agent_then_one_normal_each() {
    let agents = swarm(&[
        ([5.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([9.0, 9.0, 9.0], [0.0, 1.0, 0.0]),
    ]);
    for compat in [0.0, 1.0] {
        let (_, log) = run(&values(1.0, 3.0, compat), &agents, 0.3, 0.1);
        assert_eq!(log.iter().collect::<String>(), "uuuuuuuuunnn");
    }
}

#[test]
fn noise_rotates_about_the_drawn_axis() {
    // Attraction along +x; original: axis (1,1,1)/√3 (all uniforms equal), angle sigma·z =
    // 2π/3 rad, which maps x̂ to ŷ.
    let agents = swarm(&[([5.0, 0.0, 0.0], [0.0, 1.0, 0.0])]);
    let (out, _) = run(&values(1.0, 3.0, 1.0), &agents, 0.4, 2.0 * PI / 3.0);
    assert_close(out[0].velocity_mps, [0.0, 2.0, 0.0], 1e-12);
    // Default: u = 0.5 gives the axis (cos π, sin π, 0) = −x̂; attraction along +y turns by
    // +π/2 about −x̂ to −ẑ.
    let agents = swarm(&[([0.0, 5.0, 0.0], [0.0, 1.0, 0.0])]);
    let (out, _) = run(&values(0.5, 3.0, 0.0), &agents, 0.5, PI);
    assert_close(out[0].velocity_mps, [0.0, 0.0, -2.0], 1e-12);
}

#[test]
fn modes_and_heights() {
    let agents = swarm(&[([5.0, 0.0, 3.0], [0.0, 1.0, 0.0])]);
    let (out, _) = run(&values(0.2, 3.0, 0.0), &agents, 0.3, 0.4);
    assert_eq!(out[0].mode, ControlMode::VELOCITY);
    assert_eq!(out[0].position_m, [0.0; 3]);
    // dim = 2: horizontal rules at the configured height; the neighbour's z is ignored.
    let (out, _) = run(&values(0.0, 2.0, 0.0), &agents, 0.3, 0.4);
    assert_eq!(out[0].mode, ControlMode::VELOCITY_HORIZONTAL);
    assert_eq!(out[0].position_m, [0.0, 0.0, 0.8]);
    assert_close(out[0].velocity_mps, [2.0, 0.0, 0.0], 1e-15);
    // The original: mode 7 at the current z, 3-D rules.
    let (out, _) = run(&values(0.0, 2.0, 1.0), &agents, 0.3, 0.4);
    assert_eq!(out[0].mode, ControlMode::VELOCITY_HORIZONTAL);
    assert_eq!(out[0].position_m[2], 0.0);
    let l = 34f64.sqrt();
    assert_close(
        out[0].velocity_mps,
        [2.0 * 5.0 / l, 0.0, 2.0 * 3.0 / l],
        1e-15,
    );
}

#[test]
fn parameters_are_checked() {
    assert!(Params::from_values(&values(0.1, 3.0, 0.0)[..8]).is_err());
    assert!(Params::from_values(&values(0.1, 4.0, 0.0)).is_err());
    let p = Params::from_values(&Params::default_values()).unwrap();
    assert_eq!((p.r_r, p.r_o, p.r_a, p.dim), (1.0, 1.5, 11.5, 3));
}
