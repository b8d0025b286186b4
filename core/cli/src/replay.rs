//! `coflyers replay LOG`: re-runs the plugin on a flight log's inputs and checks that it
//! reproduces the logged commands bit for bit; `coflyers replay LOG --csv/--mcap` also exports.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use coflyers_abi::Capacity;
use coflyers_abi::host::PluginHandle;
use coflyers_commander::log::FlightLogReader;
use coflyers_commander::log::export::{export_csv, export_mcap};
use coflyers_commander::log::identity::{names_a_library, sha256_file};
use coflyers_commander::replay::{PluginSource, replay};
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
    /// A plugin library the flight used (repeatable). Replay never loads a library because
    /// the log names it: each library plugin of the log is taken from these files, the one
    /// whose SHA-256 the log recorded.
    #[arg(long = "plugin", value_name = "PATH.so")]
    pub plugins: Vec<PathBuf>,
}

/// The libraries named on the command line, with their hashes.
struct Libraries(Vec<(PathBuf, String)>);

impl Libraries {
    fn hash(paths: &[PathBuf]) -> Result<Self> {
        let mut list = Vec::with_capacity(paths.len());
        for p in paths {
            let h = sha256_file(p).with_context(|| format!("--plugin {}: hashing", p.display()))?;
            list.push((p.clone(), h));
        }
        Ok(Self(list))
    }

    /// Creates what the log recorded: a built-in by name, or the command-line library whose
    /// hash the log recorded; never a path taken from the log.
    fn create(
        &self,
        source: &PluginSource<'_>,
        values: &[f64],
        capacity: Capacity,
    ) -> Result<Box<dyn PluginHandle>, String> {
        let recorded_hash = source.identity.and_then(|i| i.library_sha256.as_deref());
        let choice = match recorded_hash {
            Some(hash) => {
                let Some((path, _)) = self.0.iter().find(|(_, h)| h == hash) else {
                    return Err(format!(
                        "the flight used the library {} (sha256 {hash}); replay does not load \
                         libraries the log names: pass that file with --plugin PATH{}",
                        source.plugin,
                        self.offered()
                    ));
                };
                Choice::resolve(source.plugin, Some(path))
            }
            None if names_a_library(source.plugin) => {
                return Err(format!(
                    "the log names the library {} without its hash; replay does not load \
                     libraries the log names",
                    source.plugin
                ));
            }
            None => Choice::resolve(source.plugin, None),
        }
        .map_err(|e| format!("{e:#}"))?;
        choice.create(values, capacity)
    }

    fn offered(&self) -> String {
        if self.0.is_empty() {
            return String::new();
        }
        let list: Vec<String> = self
            .0
            .iter()
            .map(|(p, h)| format!("{} has sha256 {h}", p.display()))
            .collect();
        format!(" (given: {})", list.join("; "))
    }
}

/// Replays and/or exports.
pub fn run(args: ReplayArgs) -> Result<()> {
    if let Some(out) = &args.csv {
        let s = export_csv(&args.log, out).map_err(anyhow::Error::new)?;
        eprintln!("wrote {} ({s:?})", out.display());
    }
    if let Some(out) = &args.mcap {
        let s = export_mcap(&args.log, out).map_err(anyhow::Error::new)?;
        eprintln!("wrote {} ({s:?})", out.display());
    }
    if args.no_replay {
        return Ok(());
    }
    let (header, _) = FlightLogReader::read_events(&args.log).map_err(anyhow::Error::new)?;
    let label = (!header.scenario_path.is_empty()).then(|| Path::new(&header.scenario_path));
    let scenario = load_str(&header.scenario_text, label, &[])
        .map_err(|e| anyhow::anyhow!("the log's scenario: {e}"))?;
    let env = environment(&scenario, header.drone_ids.len())?;
    let (view, _) = env.views();
    let libraries = Libraries::hash(&args.plugins)?;
    let mut factory = |s: &PluginSource<'_>, v: &[f64], c: Capacity| libraries.create(s, v, c);
    let report = replay(&args.log, &view, &mut factory, None).map_err(anyhow::Error::new)?;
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
