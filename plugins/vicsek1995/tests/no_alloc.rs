//! `step` allocates nothing once created (counted by this test binary's global allocator,
//! which the statically linked plugin shares).

use coflyers_abi::{AgentObservation, ArenaView, Capacity, Env, SwarmAlgorithm};
use coflyers_testkit::{CountingAllocator, SplitMix64, step_allocations};
use vicsek1995::{Params, Vicsek1995};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_does_not_allocate() {
    // Minimum-image distances (the all-pairs selector).
    assert_eq!(allocations_over_steps(1.0), 0);
}

#[test]
fn step_with_cell_sort_does_not_allocate() {
    // Plain distances (the cells, sorted again every step as agents drift and wrap).
    assert_eq!(allocations_over_steps(0.0), 0);
}

/// Allocations during 200 steps of 300 agents wrapping in a 10 m box, eta = 0.5.
fn allocations_over_steps(periodic_neighbours: f64) -> usize {
    let n = 300;
    let mut r = SplitMix64(3);
    let mut agents: Vec<AgentObservation> = (0..n)
        .map(|_| AgentObservation {
            position_m: [r.uniform(0.0, 10.0), r.uniform(0.0, 10.0), 1.0],
            velocity_mps: [r.uniform(-0.1, 0.1), r.uniform(-0.1, 0.1), 0.0],
            ..Default::default()
        })
        .collect();
    let mut values = Params::default_values();
    values[2] = 0.5;
    values[3] = periodic_neighbours;
    let mut plugin = Vicsek1995::create(
        &values,
        Capacity {
            max_agents: n,
            max_shills: 0,
        },
    )
    .unwrap();
    let env = Env {
        arena: ArenaView {
            min_m: [0.0; 3],
            max_m: [10.0, 10.0, 2.0],
            walled_axes: 7,
            periodic_axes: 3,
        },
        shills: &[],
        obstacles: &[],
        faces: &[],
        terrain: None,
    };
    step_allocations(&mut plugin, &mut agents, env, 200, 0.1, |a, c| {
        a.velocity_mps = c.velocity_mps;
        a.position_m[0] = (a.position_m[0] + c.velocity_mps[0] * 0.1).rem_euclid(10.0);
        a.position_m[1] = (a.position_m[1] + c.velocity_mps[1] * 0.1).rem_euclid(10.0);
    })
}
