//! `coflyers`: simulate, benchmark and inspect swarm algorithms.

mod batch;
mod bench;
mod cpu_time;
mod evaluate;
mod interrupt;
mod new_plugin;
mod plugins;
mod registry;
mod sim;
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
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(a) => sim::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Plugins(a) => plugins::run(a),
        Command::NewPlugin(a) => new_plugin::run(a),
        Command::Tune(a) => tune::run(a),
        Command::Batch(a) => batch::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
