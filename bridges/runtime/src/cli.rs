//! The one bridge process: arguments (the common ones, then the bridge's own), tracing,
//! fleet-file loading and kind check, the link, the loop, the exit status.

use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, FromArgMatches};
use coflyers_wire::fleet::options::OptionReader;
use coflyers_wire::fleet::{FleetFile, open_bridge_link};
use coflyers_wire::link::LinkTiming;
use tracing::{error, info};

use crate::device::{Device, OpenContext};
use crate::run::{Runtime, StopReport};
use crate::settings::{COMMON_KEYS, CommonArgs, Settings};
use crate::signals::StopSignal;

/// A bridge's whole command line: the common arguments, then its own (`A = D::Args`).
#[derive(Args, Debug, Clone)]
pub struct BridgeArgs<A: Args> {
    #[command(flatten)]
    pub common: CommonArgs,
    #[command(flatten)]
    pub device: A,
}

/// `main` of a bridge binary: parses the command line as `D::PROGRAM`, runs, and maps the
/// result to the exit status ([`run_process`]).
pub fn main<D: Device>() -> ExitCode {
    let cmd = BridgeArgs::<D::Args>::augment_args(
        clap::Command::new(D::PROGRAM).version(env!("CARGO_PKG_VERSION")),
    );
    let args =
        BridgeArgs::<D::Args>::from_arg_matches(&cmd.get_matches()).unwrap_or_else(|e| e.exit());
    run_process::<D>(&args)
}

/// Runs bridge `D` as a process: tracing to stderr, [`run`], exit 0 after a clean stop, 1 on
/// an error (named on stderr) or landings not confirmed; a second signal exits with
/// [`crate::FORCED_EXIT_CODE`].
pub fn run_process<D: Device>(args: &BridgeArgs<D::Args>) -> ExitCode {
    init_tracing(args.common.quiet);
    let stop = match StopSignal::install() {
        Ok(s) => s,
        Err(e) => {
            error!("{}: error: installing the signal handlers: {e}", D::PROGRAM);
            return ExitCode::FAILURE;
        }
    };
    match run::<D>(args, &stop) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            error!("{}: error: {e:#}", D::PROGRAM);
            ExitCode::FAILURE
        }
    }
}

/// Tracing to stderr, plain text; `quiet` keeps warnings and errors only. Does nothing if a
/// subscriber is already installed.
pub fn init_tracing(quiet: bool) {
    let level = if quiet {
        tracing::Level::WARN
    } else {
        tracing::Level::INFO
    };
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_target(false)
        .with_max_level(level)
        .try_init();
}

/// Loads the fleet, checks its kind and common settings, opens the device and the link, and
/// runs the loop until `stop` (see [`Runtime::run`]).
pub fn run<D: Device>(args: &BridgeArgs<D::Args>, stop: &StopSignal) -> Result<StopReport> {
    let c = &args.common;
    let file = FleetFile::load(&c.fleet_file)?;
    let entry = file.require(&c.fleet)?;
    if entry.bridge != D::KIND {
        if !D::STANDS_IN_FOR_ANY_KIND {
            bail!(
                "{}: fleet `{}` is declared bridge = \"{}\"; {} flies `{}` fleets",
                entry.place("bridge"),
                entry.name,
                entry.bridge.as_str(),
                D::PROGRAM,
                D::KIND.as_str()
            );
        }
        info!(
            "fleet `{}` is declared bridge = \"{}\"; flying it with {}",
            entry.name,
            entry.bridge.as_str(),
            D::PROGRAM
        );
    }
    let keys: Vec<&str> = COMMON_KEYS.iter().chain(D::OPTION_KEYS).copied().collect();
    OptionReader::new(entry, D::PROGRAM).reject_unknown(&keys)?;
    let settings = Settings::resolve(c, entry, D::PROGRAM, D::DEFAULT_RATE_HZ)?;
    let base_dir = file.base_dir();
    let ctx = OpenContext {
        entry,
        base_dir: &base_dir,
        rate_hz: settings.rate_hz,
        quiet: c.quiet,
    };
    let device = D::open(&ctx, &args.device).with_context(|| format!("fleet `{}`", entry.name))?;
    let link = if c.no_link {
        None
    } else {
        Some(open_bridge_link(entry, &base_dir, LinkTiming::default())?)
    };
    info!(
        "fleet `{}`: {}, {} Hz, silence hover {} s / land {} s, link {}",
        entry.name,
        device.describe(),
        settings.rate_hz,
        settings.silence_hover_s,
        settings.silence_land_s,
        link.as_ref().map_or("none", |l| l.describe()),
    );
    let mut rt = Runtime::new(device, &entry.name, settings, link)?;
    rt.run(stop)
}
