//! `World::step` allocates nothing once built (trajectory recording off; the statically linked
//! plugin shares this test binary's counting allocator).

use coflyers_abi::host::PluginInstance;
use coflyers_sim::scenario::{Override, load_file};
use coflyers_sim::world::World;
use coflyers_testkit::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn stepping_the_default_world_does_not_allocate() {
    let path = format!(
        "{}/../../configs/vasarhelyi.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let ov = [
        Override::parse("time_max=30").unwrap(),
        Override::parse("noise.velocity_noise=0.02").unwrap(),
    ];
    let scenario = load_file(path.as_ref(), &ov).unwrap();
    let mut world = World::new(&scenario, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap();
    world.set_record_trajectory(false);
    let before = allocations();
    let mut steps = 0;
    while world.step().unwrap() {
        steps += 1;
    }
    let allocs = allocations() - before;
    assert_eq!(steps + 1, 12_000);
    assert!(world.upper_steps() > 300);
    assert_eq!(allocs, 0, "{allocs} allocations in {steps} steps");
}
