//! `coflyers bench`: the default scenario's cost against the original, and how it grows with N.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use coflyers_sim::scenario::{Override, load_file};
use serde_json::json;

use crate::cpu_time::thread_cpu_s;
use crate::registry::Choice;
use crate::sim::build_world;

/// The original under GNU Octave: 929.07 CPU s for the default scenario (reference metadata);
/// the speed-up is reported for `configs/vasarhelyi.toml` only.
const ORIGINAL_CPU_S: f64 = 929.07;

/// Arguments of `coflyers bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Scenario to time (the default scenario of the original).
    #[arg(long, default_value = "configs/vasarhelyi.toml")]
    pub scenario: PathBuf,
    /// Swarm sizes for the scaling run (arena side grows with sqrt(N) to keep the density).
    #[arg(long, value_delimiter = ',', default_value = "64,256,1024,4096")]
    pub sizes: Vec<usize>,
    /// Simulated seconds per scaling run.
    #[arg(long, default_value_t = 20.0)]
    pub scaling_time_s: f64,
    /// Simulated seconds of the default-scenario run (default: the scenario's time_max).
    #[arg(long)]
    pub time_max: Option<f64>,
    /// Time only the scenario, without the scaling runs.
    #[arg(long)]
    pub no_scaling: bool,
    /// Also write the numbers as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

struct Timed {
    cpu_s: f64,
    wall_s: f64,
    drone_steps: f64,
    fitness: f64,
    shills: usize,
}

fn time_run(args: &BenchArgs, overrides: &[Override]) -> Result<Timed> {
    let scenario = load_file(&args.scenario, overrides)?;
    let plugin = Choice::resolve(&scenario.swarm_algorithm_type, None)?;
    let mut world = build_world(&scenario, &plugin)?;
    world.set_record_trajectory(false);
    let (w0, c0) = (Instant::now(), thread_cpu_s());
    world.run(&mut |_, _| {})?;
    let (wall_s, cpu_s) = (w0.elapsed().as_secs_f64(), thread_cpu_s() - c0);
    Ok(Timed {
        cpu_s,
        wall_s,
        drone_steps: world.steps_done() as f64 * scenario.number as f64,
        fitness: world.averages().fitness,
        shills: world.shills().len(),
    })
}

fn set(s: String) -> Result<Override> {
    Ok(Override::parse(&s)?)
}

/// Runs the benchmark and prints a table.
pub fn run(args: BenchArgs) -> Result<()> {
    let mut base = Vec::new();
    if let Some(t) = args.time_max {
        base.push(set(format!("time_max={t}"))?);
    }
    let full = time_run(&args, &base)?;
    let ratio = ORIGINAL_CPU_S * (full.drone_steps / 10_265_600.0) / full.cpu_s;
    println!("scenario {}:", args.scenario.display());
    println!(
        "  {:.0} drone-steps in {:.3} CPU s ({:.3} s wall): {:.3e} drone-steps per CPU s, F = {:.5}",
        full.drone_steps,
        full.cpu_s,
        full.wall_s,
        full.drone_steps / full.cpu_s,
        full.fitness
    );
    if args.scenario.ends_with("vasarhelyi.toml") {
        println!(
            "  original under Octave: {ORIGINAL_CPU_S} CPU s for 10 265 600 drone-steps (same rate) -> {ratio:.0}x faster"
        );
    }
    let mut rows = Vec::new();
    println!(
        "scaling ({} s simulated each, arena side 30 m * sqrt(N/64)):",
        args.scaling_time_s
    );
    println!(
        "  {:>6} {:>10} {:>12} {:>14} {:>10}",
        "N", "CPU s", "ns/drone-step", "vs N=first", "shills"
    );
    let mut first = None;
    let sizes: &[usize] = if args.no_scaling { &[] } else { &args.sizes };
    for &n in sizes {
        let half = 15.0 * (n as f64 / 64.0).sqrt();
        let ov = vec![
            set(format!("number={n}"))?,
            set(format!("time_max={}", args.scaling_time_s))?,
            set(format!("map.x_range=[{}, {}]", -half, half))?,
            set(format!("map.y_range=[{}, {}]", -half, half))?,
        ];
        let t = time_run(&args, &ov)?;
        let ns = t.cpu_s / t.drone_steps * 1e9;
        let rel = ns / *first.get_or_insert(ns);
        println!(
            "  {n:>6} {:>10.3} {ns:>12.1} {rel:>13.2}x {:>10}",
            t.cpu_s, t.shills
        );
        rows.push(json!({"n": n, "shills": t.shills, "cpu_s": t.cpu_s, "wall_s": t.wall_s, "ns_per_drone_step": ns, "relative": rel}));
    }
    if let Some(path) = &args.json {
        let doc = json!({
            "default": {"cpu_s": full.cpu_s, "wall_s": full.wall_s, "drone_steps": full.drone_steps,
                         "fitness": full.fitness, "speedup_vs_octave": ratio},
            "scaling": rows,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(())
}
