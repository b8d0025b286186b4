//! Times whole scenario runs with the statically linked plugins, for tuning the hot paths
//! without building the CLI: `cargo run --release -p coflyers-sim --example time_scenario --
//! configs/vicsek95_h_d_l_n.toml [runs]`. Prints the thread CPU seconds of each run (trajectory
//! recording off, as `coflyers bench`) and the result's fitness, so a change that alters
//! results shows.

use coflyers_abi::ParamSpec;
use coflyers_abi::host::PluginInstance;
use coflyers_abi::vtable::PluginVTable;
use coflyers_sim::scenario::load_file;
use coflyers_sim::world::World;

fn cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out-pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn plugin(name: &str) -> (&'static PluginVTable, &'static [ParamSpec]) {
    match name {
        "vicsek1995" => (vicsek1995::vtable(), &vicsek1995::PARAMS),
        "couzin2002" => (couzin2002::vtable(), &couzin2002::PARAMS),
        "vasarhelyi" => (vasarhelyi::vtable(), &vasarhelyi::PARAMS),
        "pso" => (pso::vtable(), &pso::PARAMS),
        other => panic!("no static plugin {other}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .expect("usage: time_scenario SCENARIO.toml [runs]");
    let runs: usize = args.get(2).map_or(3, |r| r.parse().expect("runs"));
    let scenario = load_file(path.as_ref(), &[]).expect("scenario");
    let (vt, params) = plugin(&scenario.swarm_algorithm_type);
    for run in 0..runs {
        let mut world = World::new(
            &scenario,
            &scenario.swarm_algorithm_type,
            params,
            &mut |values, capacity| {
                // SAFETY: static vtable.
                unsafe { PluginInstance::create(vt, values, capacity) }
                    .map(|p| Box::new(p) as _)
                    .map_err(|e| e.to_string())
            },
        )
        .expect("world");
        world.set_record_trajectory(false);
        let c0 = cpu_s();
        world.run(&mut |_, _| {}).expect("run");
        let cpu = cpu_s() - c0;
        let steps = world.steps_done() as f64 * scenario.number as f64;
        println!(
            "{path} run {run}: {cpu:.4} CPU s, {:.1} ns per agent-step, fitness {:.17}",
            cpu / steps * 1e9,
            world.averages().fitness
        );
    }
}
