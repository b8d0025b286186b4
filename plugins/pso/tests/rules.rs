//! The PSO update rules of spec §2.5 on hand-checked inputs, convergence on a point-mass
//! integrator, the resets, and an allocation-free step.

use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, ControlMode, Env, Input, ObstacleView, RandomSource,
    SwarmAlgorithm, UpperCommand,
};
use coflyers_testkit::{CountingAllocator, SplitMix64, step_allocations};
use pso::{Pso, target_xy};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn target(x: f64, y: f64) -> ObstacleView {
    ObstacleView {
        id: 0,
        position_m: [x, y, 0.0],
        ..Default::default()
    }
}

fn env(obstacles: &[ObstacleView]) -> Env<'_> {
    Env {
        arena: ArenaView::default(),
        shills: &[],
        obstacles,
        faces: &[],
        terrain: None,
    }
}

fn agent(p: [f64; 2], v: [f64; 2]) -> AgentObservation {
    AgentObservation {
        position_m: [p[0], p[1], 1.0],
        velocity_mps: [v[0], v[1], 0.0],
        ..Default::default()
    }
}

fn pso(n: usize, c_local: f64, c_global: f64) -> Pso {
    Pso::create(
        &[c_local, c_global, 1.0],
        Capacity {
            max_agents: n,
            max_shills: 0,
        },
    )
    .unwrap()
}

fn step(
    p: &mut Pso,
    t: f64,
    agents: &[AgentObservation],
    obs: &[ObstacleView],
) -> Vec<UpperCommand> {
    let mut out = vec![UpperCommand::default(); agents.len()];
    let input = Input {
        time_s: t,
        dt_s: 0.1,
        agents,
        own: &[],
        heard: None,
        env: env(obs),
        lidar: None,
    };
    p.step(&input, &mut RandomSource::none(), &mut out).unwrap();
    out
}

#[test]
fn target_is_the_first_id_zero_model_else_the_origin() {
    let wall = ObstacleView {
        id: -2,
        position_m: [9.0, 9.0, 0.0],
        ..Default::default()
    };
    assert_eq!(
        target_xy(&[wall, target(5.0, 4.0), target(1.0, 1.0)]),
        [5.0, 4.0]
    );
    assert_eq!(target_xy(&[wall]), [0.0, 0.0]);
}

#[test]
fn velocity_follows_personal_and_global_bests() {
    let obs = [target(0.0, 0.0)];
    let mut p = pso(2, 0.5, 0.25);
    // t = 0: bests are the current positions, so only the global term acts on agent 1.
    let a0 = [agent([1.0, 0.0], [0.1, 0.0]), agent([3.0, 4.0], [0.0, 0.2])];
    let out = step(&mut p, 0.0, &a0, &obs);
    assert_eq!(out[0].mode, ControlMode::VELOCITY_HORIZONTAL);
    assert_eq!(out[0].velocity_mps, [0.1, 0.0, 0.0]);
    // Agent 1: v + 0.25·((1, 0) − (3, 4)) = (0, 0.2) + (−0.5, −1).
    assert_eq!(out[1].velocity_mps, [-0.5, 0.2 - 1.0, 0.0]);
    assert_eq!(out[1].position_m, [3.0, 4.0, 1.0]);
    // Agent 0 moves away (worse): its personal best stays at (1, 0) and pulls it back.
    let a1 = [agent([2.0, 0.0], [0.0, 0.0]), agent([3.0, 3.0], [0.0, 0.0])];
    let out = step(&mut p, 0.1, &a1, &obs);
    assert_eq!(out[0].velocity_mps[..2], [-0.5 - 0.25, 0.0]);
    // Agent 1 improved (|(3,3)| < 5): personal term 0, global best still (1, 0).
    assert_eq!(out[1].velocity_mps[..2], [0.25 * -2.0, 0.25 * -3.0]);
}

#[test]
fn bests_reset_when_the_target_moves() {
    let mut p = pso(1, 1.0, 0.0);
    let a = [agent([1.0, 0.0], [0.0, 0.0])];
    step(&mut p, 0.0, &a, &[target(0.0, 0.0)]);
    let b = [agent([2.0, 0.0], [0.0, 0.0])];
    // Same target: the personal best (1, 0) pulls back.
    assert_eq!(
        step(&mut p, 0.1, &b, &[target(0.0, 0.0)])[0].velocity_mps[0],
        -1.0
    );
    // Moved target: bests start over at the current position, no pull.
    assert_eq!(
        step(&mut p, 0.2, &b, &[target(9.0, 0.0)])[0].velocity_mps[0],
        0.0
    );
}

#[test]
fn particles_reach_the_target() {
    let n = 30;
    let mut r = SplitMix64(11);
    let mut agents: Vec<AgentObservation> = (0..n)
        .map(|_| agent([r.uniform(0.0, 10.0), r.uniform(0.0, 10.0)], [0.0, 0.0]))
        .collect();
    let obs = [target(5.0, 5.0)];
    let mut p = pso(n, 0.5, 0.5);
    let dt = 0.1;
    let f_min = |a: &[AgentObservation]| {
        a.iter()
            .map(|a| (a.position_m[0] - 5.0).hypot(a.position_m[1] - 5.0))
            .fold(f64::INFINITY, f64::min)
    };
    let start = f_min(&agents);
    for k in 0..600 {
        let out = step(&mut p, k as f64 * dt, &agents, &obs);
        for (a, c) in agents.iter_mut().zip(&out) {
            // A point mass with speed ≤ 1.5 m/s (the scenario's point_mass v_max).
            let (vx, vy) = (c.velocity_mps[0], c.velocity_mps[1]);
            let s = vx.hypot(vy).max(1e-12);
            let k = (1.5 / s).min(1.0);
            a.velocity_mps = [vx * k, vy * k, 0.0];
            a.position_m[0] += a.velocity_mps[0] * dt;
            a.position_m[1] += a.velocity_mps[1] * dt;
        }
    }
    let end = f_min(&agents);
    assert!(
        end < 0.5 && end < start,
        "closest particle {start} m → {end} m"
    );
}

#[test]
fn step_does_not_allocate() {
    let n = 100;
    let mut r = SplitMix64(5);
    let mut agents: Vec<AgentObservation> = (0..n)
        .map(|_| agent([r.uniform(0.0, 10.0), r.uniform(0.0, 10.0)], [0.0, 0.0]))
        .collect();
    let obs = [target(5.0, 5.0)];
    let mut p = pso(n, 0.5, 0.5);
    let allocs = step_allocations(&mut p, &mut agents, env(&obs), 500, 0.1, |a, c| {
        a.position_m[0] += 0.1 * c.velocity_mps[0].clamp(-1.5, 1.5);
        a.position_m[1] += 0.1 * c.velocity_mps[1].clamp(-1.5, 1.5);
    });
    assert_eq!(allocs, 0);
}
