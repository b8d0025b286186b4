//! `coflyers replay LOG`: re-runs the plugin on a flight log's inputs and checks that it
//! reproduces the logged commands bit for bit; `coflyers replay LOG --csv/--mcap` also exports.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args;
use coflyers_abi::Capacity;
use coflyers_abi::host::PluginHandle;
use coflyers_commander::log::FlightLogReader;
use coflyers_commander::log::export::{export_csv, export_mcap};
use coflyers_commander::replay::replay;
use coflyers_sim::scenario::load_str;

use crate::fly::environment;
use crate::registry::Choice;

/// Arguments of `coflyers replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// Flight log written by `coflyers fly`.
    pub log: PathBuf,
    /// Only export, do not replay.
    #[arg(long)]
    pub no_replay: bool,
    /// Export one row per drone and tick as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Export as MCAP (Foxglove Studio opens it).
    #[arg(long)]
    pub mcap: Option<PathBuf>,
}

fn create(
    plugin: &str,
    values: &[f64],
    capacity: Capacity,
) -> Result<Box<dyn PluginHandle>, String> {
    let is_path = plugin.ends_with(".so") || plugin.contains('/');
    let choice = Choice::resolve(plugin, is_path.then_some(Path::new(plugin)))
        .map_err(|e| format!("{e:#}"))?;
    choice.create(values, capacity)
}

/// Replays and/or exports.
pub fn run(args: ReplayArgs) -> Result<()> {
    if let Some(out) = &args.csv {
        let s = export_csv(&args.log, out).map_err(|e| anyhow::anyhow!("{e}"))?;
        eprintln!("wrote {} ({s:?})", out.display());
    }
    if let Some(out) = &args.mcap {
        let s = export_mcap(&args.log, out).map_err(|e| anyhow::anyhow!("{e}"))?;
        eprintln!("wrote {} ({s:?})", out.display());
    }
    if args.no_replay {
        return Ok(());
    }
    let (header, _) =
        FlightLogReader::read_events(&args.log).map_err(|e| anyhow::anyhow!("{e}"))?;
    let label = (!header.scenario_path.is_empty()).then(|| Path::new(&header.scenario_path));
    let scenario = load_str(&header.scenario_text, label, &[])
        .map_err(|e| anyhow::anyhow!("the log's scenario: {e}"))?;
    let env = environment(&scenario, header.drone_ids.len())?;
    let (view, _) = env.views();
    let mut factory = create;
    let report =
        replay(&args.log, &view, &mut factory, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    println!(
        "replayed {} ticks ({} with the plugin): {} mismatches{}",
        report.ticks,
        report.plugin_ticks,
        report.mismatch_count,
        if report.torn_tail {
            "; the log ends in a torn frame (the commander was killed): replayed up to the last whole one"
        } else {
            ""
        }
    );
    if let Some(m) = &report.first_mismatch {
        bail!(
            "first mismatch at tick {}, drone {}, {}: logged {:e}, replayed {:e}",
            m.tick,
            m.drone,
            m.field,
            m.logged,
            m.replayed
        );
    }
    Ok(())
}
