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

/// Steps `scenario` with `plugin` to the end and returns (steps, allocations while stepping).
fn allocations_while_stepping(
    scenario: &str,
    overrides: &[&str],
    plugin: &str,
    params: &[coflyers_abi::ParamSpec],
    vtable: &'static coflyers_abi::PluginVTable,
) -> (u64, usize, World) {
    let path = format!("{}/../../configs/{scenario}", env!("CARGO_MANIFEST_DIR"));
    let ov: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    let scenario = load_file(path.as_ref(), &ov).unwrap();
    let mut world = World::new(&scenario, plugin, params, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vtable, v, c) }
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
    (steps, allocations() - before, world)
}

#[test]
fn stepping_with_the_lidar_on_does_not_allocate() {
    // Faces: four models (one moving, so the face index is refit every step) and the walls.
    let (steps, allocs, world) = allocations_while_stepping(
        "obstacles.toml",
        &["time_max=60"],
        "template",
        &template::PARAMS,
        template::vtable(),
    );
    let lidar = world.lidar().expect("the lidar is on");
    assert_eq!(lidar.grid().n_azimuth(), 60);
    assert!(lidar.ranges_m().iter().any(|r| r.is_finite()));
    assert_eq!(steps + 1, 600);
    assert_eq!(allocs, 0, "{allocs} allocations in {steps} steps (faces)");

    // Terrain: the canyon scanned by 359 beams per agent, and the plugin's terrain shills.
    let (steps, allocs, world) = allocations_while_stepping(
        "terrain.toml",
        &["time_max=30", "sensor.activate=true"],
        "vasarhelyi",
        &vasarhelyi::PARAMS,
        vasarhelyi::vtable(),
    );
    assert!(world.map().terrain().is_some());
    assert_eq!(world.lidar().unwrap().grid().n_azimuth(), 359);
    assert_eq!(steps + 1, 300);
    assert_eq!(allocs, 0, "{allocs} allocations in {steps} steps (terrain)");
}

#[test]
fn stepping_with_the_unit_model_on_does_not_allocate() {
    // robotsim's unit model with every effect on: delay ring, GPS errors, packet loss (uniform
    // draws), outer noise, refresh-held plugin calls.
    let (steps, allocs, world) = allocations_while_stepping(
        "robotsim_default.toml",
        &[
            "time_max=20",
            "number=30",
            "unit.packet_loss_ratio=0.5",
            "unit.sigma_gps_z=0.001",
        ],
        "vasarhelyi",
        &vasarhelyi::PARAMS,
        vasarhelyi::vtable(),
    );
    let unit = world.unit().expect("the unit model is on");
    assert!(
        (0..30).any(|i| unit.heard(i).len() < 29),
        "some packets are lost"
    );
    assert_eq!(steps + 1, 2000);
    assert_eq!(
        allocs, 0,
        "{allocs} allocations in {steps} steps (unit model)"
    );
}
