//! `step` allocates nothing once created (counted by this test binary's global allocator,
//! which the statically linked plugin shares).

mod common;

use coflyers_abi::{RandomSource, UpperCommand};
use coflyers_testkit::{CountingAllocator, allocations};
use vasarhelyi::Params;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_does_not_allocate() {
    let n = 256;
    let mut agents = common::swarm(n, 15.0, 7);
    let shills = common::square_shills(15.3, 0.1);
    let env = common::env(&shills, 15.0);
    let mut inst = common::instance(&Params::default_values(), n, shills.len());
    let mut out = vec![UpperCommand::default(); n];
    // First step sizes nothing new either, but warm up anyway.
    inst.step(
        0.0,
        0.1,
        &agents,
        &env,
        None,
        RandomSource::none(),
        &mut out,
    )
    .unwrap();
    let before = allocations();
    for t in 0..2000 {
        // Move the swarm so the grid is rebuilt with other extents and cell sizes.
        for (a, c) in agents.iter_mut().zip(&out) {
            a.position_m[0] += c.velocity_mps[0] * 0.1;
            a.position_m[1] += c.velocity_mps[1] * 0.1;
            a.velocity_mps = c.velocity_mps;
        }
        inst.step(
            t as f64 * 0.1,
            0.1,
            &agents,
            &env,
            None,
            RandomSource::none(),
            &mut out,
        )
        .unwrap();
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "step allocated {} times in 2000 ticks",
        after - before
    );
}
