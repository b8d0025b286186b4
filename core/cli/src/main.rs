//! `coflyers`: simulate, benchmark and inspect swarm algorithms.

mod batch;
mod bench;
mod bench_rt;
mod bridge;
mod cpu_time;
mod ctl;
mod evaluate;
mod fly;
mod import;
mod interrupt;
mod new_plugin;
mod plugins;
mod registry;
mod render;
mod replay;
mod sim;
mod soak;
mod studio;
mod tune;

use clap::{Parser, Subcommand};

/// coflyers-rs: design, tune and fly cooperative drone-swarm algorithms.
#[derive(Parser)]
#[command(name = "coflyers", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write metrics, trajectory, plots and logs to runs/<name>-<time>/.
    Sim(sim::SimArgs),
    /// Time the default scenario and the cost growth with the number of drones.
    Bench(bench::BenchArgs),
    /// Tune scenario parameters with CMA-ES (parallel, checkpointed, resumable).
    Tune(tune::TuneArgs),
    /// Sweep parameters over a grid or a list of points (parallel, shardable); `batch merge`.
    Batch(batch::BatchArgs),
    /// List the built-in plugins, or describe a plugin library, with its parameters.
    Plugins(plugins::PluginsArgs),
    /// Create a ready-to-build plugin crate from the template.
    NewPlugin(new_plugin::NewPluginArgs),
    /// Import a CoFlyers parameters XML file as a scenario TOML.
    Import(import::ImportArgs),
    /// Fly a real or virtual swarm: the fixed-rate commander over the fleet file's links.
    Fly(fly::FlyArgs),
    /// Control a running commander: status, plugin swap, parameters, takeoff / land / hover / emergency.
    Ctl(ctl::CtlArgs),
    /// Re-run the plugin on a flight log and check it reproduces the logged commands; export CSV / MCAP.
    Replay(replay::ReplayArgs),
    /// Run a bridge process for one fleet of a fleet file (`bridge sim`: virtual drones).
    Bridge(bridge::BridgeArgs),
    /// Commander timing: loop lateness against thread::sleep, pose-to-command latency per transport.
    BenchRt(bench_rt::BenchRtArgs),
    /// A long flight of virtual drones with plugin swaps and parameter changes: missed
    /// deadlines, lateness, memory growth, log size, and a replay with 0 mismatches.
    Soak(soak::SoakArgs),
    /// The web studio on a local port: simulate and watch live, browse runs, fly a commander.
    Studio(studio::StudioArgs),
    /// Write an animated GIF of a run directory (top and/or 3-D view, trails, time).
    Render(render::RenderArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        // A bridge sets its own exit status (landings confirmed, forced exit).
        Command::Bridge(a) => return bridge::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Plugins(a) => plugins::run(a),
        Command::NewPlugin(a) => new_plugin::run(a),
        Command::Tune(a) => tune::run(a),
        Command::Batch(a) => batch::run(a),
        Command::Import(a) => import::run(a),
        Command::Fly(a) => fly::run(a),
        Command::Ctl(a) => ctl::run(a),
        Command::Replay(a) => replay::run(a),
        Command::BenchRt(a) => bench_rt::run(a),
        Command::Soak(a) => soak::run(a),
        Command::Studio(a) => studio::run(a),
        Command::Render(a) => render::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
