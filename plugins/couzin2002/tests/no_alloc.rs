//! `step` allocates nothing once created (counted by this test binary's global allocator,
//! which the statically linked plugin shares).

use coflyers_abi::{AgentObservation, ArenaView, Capacity, Env, SwarmAlgorithm};
use coflyers_testkit::{CountingAllocator, SplitMix64, step_allocations};
use couzin2002::{Couzin2002, Params};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_does_not_allocate() {
    let n = 100;
    let mut r = SplitMix64(3);
    let mut agents: Vec<AgentObservation> = (0..n)
        .map(|_| AgentObservation {
            position_m: [
                r.uniform(0.0, 15.0),
                r.uniform(0.0, 15.0),
                r.uniform(0.0, 15.0),
            ],
            velocity_mps: [
                r.uniform(-1.0, 1.0),
                r.uniform(-1.0, 1.0),
                r.uniform(-1.0, 1.0),
            ],
            ..Default::default()
        })
        .collect();
    let mut values = Params::default_values();
    values[5] = 0.3;
    let mut plugin = Couzin2002::create(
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
            periodic_axes: 0,
        },
        shills: &[],
        obstacles: &[],
        faces: &[],
        terrain: None,
    };
    let allocs = step_allocations(&mut plugin, &mut agents, env, 200, 0.1, |a, c| {
        a.velocity_mps = c.velocity_mps;
        for k in 0..3 {
            a.position_m[k] += c.velocity_mps[k] * 0.1;
        }
    });
    assert_eq!(allocs, 0);
}
