//! `coflyers`: simulate, benchmark and inspect swarm algorithms.

mod bench;
mod cpu_time;
mod plugins;
mod registry;
mod sim;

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
    /// List the built-in plugins, or describe a plugin library, with its parameters.
    Plugins(plugins::PluginsArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(a) => sim::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Plugins(a) => plugins::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
