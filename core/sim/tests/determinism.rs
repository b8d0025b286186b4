//! (c) Same scenario and seed give bit-identical runs, whichever thread runs them and however
//! many run at once; another seed gives another run.

use coflyers_abi::host::PluginInstance;
use coflyers_sim::scenario::{Override, load_file};
use coflyers_sim::world::World;

fn run(seed: u64) -> (Vec<u64>, Vec<u64>) {
    let path = format!(
        "{}/../../configs/vasarhelyi.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let ov: Vec<Override> = [
        "time_max=6",
        "rng=\"fast\"",
        "noise.velocity_noise=0.05",
        "number=25",
    ]
    .iter()
    .map(|s| Override::parse(s).unwrap())
    .chain([Override::parse(&format!("seed={seed}")).unwrap()])
    .collect();
    let scenario = load_file(path.as_ref(), &ov).unwrap();
    let mut world = World::new(&scenario, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap();
    world.run(&mut |_, _| {}).unwrap();
    let traj = world
        .trajectory()
        .states
        .iter()
        .flat_map(|a| [a.position_m, a.velocity_mps, a.attitude_rad].concat())
        .map(f64::to_bits)
        .collect();
    let metrics = world.metrics().values.iter().map(|v| v.to_bits()).collect();
    (traj, metrics)
}

#[test]
fn same_seed_is_bit_identical_across_threads() {
    let serial = run(11);
    let parallel: Vec<_> = (0..2)
        .map(|_| std::thread::spawn(|| run(11)))
        .map(|h| h.join().unwrap())
        .collect();
    assert!(!serial.0.is_empty() && !serial.1.is_empty());
    for p in parallel {
        assert!(p == serial, "a run on another thread differs");
    }
    assert!(
        run(12) != serial,
        "another seed must give another (noisy) run"
    );
}
