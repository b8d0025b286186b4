//! `coflyers sim SCENARIO`: one simulated flight, with every output a run directory holds.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use coflyers_lab::{RunSummary, RunTiming};
use coflyers_sim::scenario::{Override, Scenario, load_file};
use coflyers_sim::world::World;
use indicatif::{ProgressBar, ProgressStyle};

use crate::cpu_time::thread_cpu_s;
use crate::evaluate::STOP_CHECK_STEPS;
use crate::registry::Choice;

/// Arguments of `coflyers sim`.
#[derive(Args)]
pub struct SimArgs {
    /// Scenario file (TOML), e.g. configs/vasarhelyi.toml.
    pub scenario: PathBuf,
    /// Apply an overlay file (a TOML table of dotted keys → values, e.g. a tuning run's
    /// overlay.toml) before any --set (repeatable, applied in order).
    #[arg(long = "overlay", value_name = "PATH")]
    pub overlay: Vec<PathBuf>,
    /// Override a value by dotted name, e.g. `--set swarm.vasarhelyi.v_flock=0.3` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Random seed (overrides the scenario's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Fly the swarm algorithm in this plugin library (.so) instead of the built-in one.
    #[arg(long, value_name = "PATH.so")]
    pub plugin: Option<PathBuf>,
    /// Directory under which `<name>-<timestamp>/` is created.
    #[arg(long, default_value = "runs")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Reads `--overlay` files into overrides, in order.
pub fn overlay_overrides(paths: &[PathBuf]) -> Result<Vec<Override>> {
    let mut out = Vec::new();
    for p in paths {
        out.extend(
            coflyers_lab::tune::overlay::read(p)
                .with_context(|| format!("--overlay {}", p.display()))?,
        );
    }
    Ok(out)
}

/// Parses `--set` and `--seed` into overrides.
pub fn overrides(set: &[String], seed: Option<u64>) -> Result<Vec<Override>> {
    let mut out = Vec::with_capacity(set.len() + 1);
    for s in set {
        out.push(Override::parse(s).with_context(|| format!("--set {s}"))?);
    }
    if let Some(seed) = seed {
        out.push(Override::parse(&format!("seed={seed}"))?);
    }
    Ok(out)
}

/// Loads a scenario and builds its world with the chosen plugin.
pub fn build_world(scenario: &Scenario, plugin: &Choice) -> Result<World> {
    let name = plugin.name();
    let specs = plugin.params();
    let world = World::new(scenario, &name, &specs, &mut |values, capacity| {
        plugin.create(values, capacity)
    })?;
    Ok(world)
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} steps ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Steps to the end, or until Ctrl-C / SIGTERM (then the partial run is still written).
fn fly(world: &mut World, bar: &ProgressBar) -> Result<(), RunStop> {
    let upper = (world.total_steps() / 1000).max(1);
    loop {
        match world.step() {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(RunStop::Fault(e)),
        }
        let done = world.steps_done();
        if done.is_multiple_of(upper) {
            bar.set_position(done);
        }
        // Every few steps whatever the run's length (it was every 1/1000 of the run: never,
        // for a run of 2^64 steps).
        if done.is_multiple_of(STOP_CHECK_STEPS) && crate::interrupt::requested() {
            return Err(RunStop::Interrupted(world.time_s()));
        }
    }
    bar.set_position(world.steps_done());
    Ok(())
}

/// Why a run ended early.
#[derive(Debug)]
enum RunStop {
    Fault(coflyers_sim::world::WorldError),
    Interrupted(f64),
}

impl std::fmt::Display for RunStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Fault(e) => write!(f, "{e}"),
            Self::Interrupted(t) => write!(f, "interrupted at t = {t} s"),
        }
    }
}

impl std::error::Error for RunStop {}

/// Runs the `sim` subcommand.
pub fn run(args: SimArgs) -> Result<()> {
    let mut overrides = overlay_overrides(&args.overlay)?;
    overrides.extend(self::overrides(&args.set, args.seed)?);
    let scenario = load_file(&args.scenario, &overrides)?;
    let plugin = Choice::resolve(&scenario.swarm_algorithm_type, args.plugin.as_deref())?;
    let mut world = build_world(&scenario, &plugin)?;
    // The run directory first: an unusable --out is reported before the flight, not after.
    let dir = coflyers_lab::run_dir::create(&args.out, &scenario.name)
        .with_context(|| format!("creating a run directory under {}", args.out.display()))?;
    let bar = progress_bar(world.total_steps(), args.quiet);
    let (wall0, cpu0) = (Instant::now(), thread_cpu_s());
    crate::interrupt::install();
    eprintln!(
        "flying {} drones with `{}` for {} s ({} motion steps); Ctrl-C stops and keeps the results",
        scenario.number,
        plugin.name(),
        scenario.time_max,
        world.total_steps()
    );
    let outcome = fly(&mut world, &bar);
    let (wall_s, cpu_s) = (wall0.elapsed().as_secs_f64(), thread_cpu_s() - cpu0);
    bar.finish_and_clear();
    write_outputs(
        &dir,
        &scenario,
        &world,
        &plugin,
        wall_s,
        cpu_s,
        outcome.as_ref().err().map(|e| e as &dyn std::fmt::Display),
    )?;
    outcome.with_context(|| format!("run stopped; partial results in {}", dir.display()))?;
    let avg = world.averages();
    println!("fitness F = {:.6}", avg.fitness);
    for (name, v) in &avg.means {
        println!("  {name:<9} = {v:.6}");
    }
    println!(
        "{} drones, {} motion steps in {wall_s:.3} s wall ({:.0} drone-steps/s)",
        scenario.number,
        world.steps_done(),
        world.steps_done() as f64 * scenario.number as f64 / wall_s
    );
    println!("results in {}", dir.display());
    Ok(())
}

/// Fills the run directory `dir` (made by `coflyers_lab::run_dir::create` before the run); a
/// failing file is reported but does not stop the others. `error` says why the run ended early
/// (also used by `coflyers studio`).
pub fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    world: &World,
    plugin: &Choice,
    wall_s: f64,
    cpu_s: f64,
    error: Option<&dyn std::fmt::Display>,
) -> Result<()> {
    std::fs::write(dir.join("scenario.toml"), scenario.to_toml_string())
        .with_context(|| format!("writing {}", dir.join("scenario.toml").display()))?;
    let averages = world.averages();
    let timing = RunTiming {
        simulated_time_s: world.time_s(),
        motion_steps: world.steps_done(),
        upper_steps: world.upper_steps() as u64,
        wall_time_s: wall_s,
    };
    let mut summary = RunSummary::new(
        &scenario.name,
        scenario.seed,
        scenario.number,
        &averages,
        timing,
    );
    summary
        .extra
        .insert("cpu_time_s".into(), serde_json::json!(cpu_s));
    summary
        .extra
        .insert("plugin".into(), serde_json::json!(plugin.name()));
    summary.extra.insert(
        "plugin_dynamic".into(),
        serde_json::json!(matches!(plugin, Choice::Dynamic(_))),
    );
    summary.extra.insert(
        "motion_model".into(),
        serde_json::json!(scenario.motion_model_type.as_str()),
    );
    summary
        .extra
        .insert("plugin_faults".into(), serde_json::json!(world.faults()));
    summary
        .extra
        .insert("completed".into(), serde_json::json!(error.is_none()));
    if let Some(e) = error {
        summary
            .extra
            .insert("error".into(), serde_json::json!(e.to_string()));
    }
    let written = coflyers_lab::write_run(
        dir,
        &coflyers_lab::RunRecord {
            scenario: &scenario.name,
            trajectory: world.trajectory(),
            metrics: world.metrics(),
            scene: &world.scene(),
            summary: &summary,
        },
    )
    .with_context(|| format!("writing results into {}", dir.display()))?;
    for e in &written.errors {
        eprintln!("warning: {}: {}", e.path.display(), e.error);
    }
    Ok(())
}
