//! `coflyers studio`: the web studio (simulate, runs, flight) on a local port.

use std::cell::Cell;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;
use coflyers_abi::host::{plugin_name, plugin_params};
use coflyers_sim::scenario::Scenario;
use coflyers_sim::world::World;
use coflyers_studio::backend::RunEnd;
use coflyers_studio::{Backend, ParamInfo, PluginInfo, StudioConfig};

use crate::cpu_time::thread_cpu_s;
use crate::registry::{Choice, builtin};

/// Arguments of `coflyers studio`.
#[derive(Args)]
pub struct StudioArgs {
    /// Address to listen on; anything but loopback requires a token.
    #[arg(long, default_value = coflyers_studio::config::DEFAULT_BIND)]
    pub bind: SocketAddr,
    /// The token every request must carry (generated and printed if the bind is not loopback).
    #[arg(long)]
    pub token: Option<String>,
    /// Shipped scenarios offered by the page.
    #[arg(long, default_value = "configs")]
    pub configs: PathBuf,
    /// Run directories are written and listed here.
    #[arg(long, default_value = "runs")]
    pub runs: PathBuf,
}

thread_local! {
    /// CPU time of the simulation thread when its world was built.
    static CPU0: Cell<f64> = const { Cell::new(f64::NAN) };
}

/// The CLI's plugins and run writer, lent to the studio.
struct CliBackend;

impl Backend for CliBackend {
    fn plugins(&self) -> Vec<PluginInfo> {
        builtin()
            .into_iter()
            .map(|vt| PluginInfo {
                name: plugin_name(vt).to_string(),
                params: plugin_params(vt).iter().map(ParamInfo::from).collect(),
            })
            .collect()
    }

    fn build_world(&self, scenario: &Scenario) -> Result<World, String> {
        let plugin =
            Choice::resolve(&scenario.swarm_algorithm_type, None).map_err(|e| format!("{e:#}"))?;
        CPU0.with(|c| c.set(thread_cpu_s()));
        crate::sim::build_world(scenario, &plugin).map_err(|e| format!("{e:#}"))
    }

    fn write_run(
        &self,
        out: &Path,
        scenario: &Scenario,
        world: &World,
        wall_s: f64,
        end: &RunEnd,
    ) -> Result<PathBuf, String> {
        let plugin =
            Choice::resolve(&scenario.swarm_algorithm_type, None).map_err(|e| format!("{e:#}"))?;
        let cpu_s = thread_cpu_s() - CPU0.with(Cell::get);
        let error = match end {
            RunEnd::Completed => None,
            RunEnd::Stopped { time_s } => {
                Some(format!("stopped from the studio at t = {time_s} s"))
            }
            RunEnd::Fault(e) => Some(e.clone()),
        };
        let error = error.as_ref().map(|e| e as &dyn std::fmt::Display);
        let dir = coflyers_lab::run_dir::create(out, &scenario.name)
            .map_err(|e| format!("creating a run directory under {}: {e:#}", out.display()))?;
        crate::sim::write_outputs(&dir, scenario, world, &plugin, wall_s, cpu_s, error)
            .map_err(|e| format!("{e:#}"))?;
        Ok(dir)
    }
}

/// Runs the `studio` subcommand until Ctrl-C.
pub fn run(args: StudioArgs) -> Result<()> {
    let token = match args.token {
        Some(t) => Some(t),
        None if !args.bind.ip().is_loopback() => Some(coflyers_studio::config::generate_token()?),
        None => None,
    };
    std::fs::create_dir_all(&args.runs)
        .with_context(|| format!("creating {}", args.runs.display()))?;
    let config = StudioConfig {
        bind: args.bind,
        token,
        configs_dir: args.configs,
        runs_dir: args.runs,
    };
    coflyers_studio::serve(config, Arc::new(CliBackend), |studio| {
        println!("coflyers studio: open {}", studio.url());
        println!("(Ctrl-C stops it)");
    })?;
    Ok(())
}
