//! `coflyers ctl`: talks to a running commander over its control socket.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use coflyers_commander::control::api::{Drones, FlightCommand, PluginRequest, Status};
use coflyers_commander::control::{ControlClient, default_socket_path};

/// Arguments of `coflyers ctl`.
#[derive(Args)]
pub struct CtlArgs {
    /// Control socket (default: the one `coflyers fly` opens for `--name`).
    #[arg(long, global = true)]
    pub socket: Option<PathBuf>,
    /// Commander name (the fleet file's `[commander] name`).
    #[arg(long, global = true, default_value = "coflyers")]
    pub name: String,
    /// Print JSON instead of a table.
    #[arg(long, global = true)]
    pub json: bool,
    #[command(subcommand)]
    pub op: CtlOp,
}

/// Which drones a flight command addresses: `all` or a list such as `0,2,5-7`.
fn drones(spec: &Option<String>) -> Result<Drones> {
    match spec.as_deref() {
        None | Some("all") => Ok(Drones::All),
        Some(s) => {
            let ids = coflyers_wire::fleet::parse_drone_list(s)
                .map_err(|e| anyhow::anyhow!("--drones {s}: {e}"))?;
            Ok(Drones::Ids(ids))
        }
    }
}

/// One control operation.
#[derive(Subcommand)]
pub enum CtlOp {
    /// Live status: rate, overruns, lateness, plugin, per-drone staleness, fleet health.
    Status,
    /// Swap the plugin in flight (a built-in name or a .so path).
    Swap {
        plugin: String,
        /// Parameter overrides, `name=value`.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Hand the old instance's state to the new one.
        #[arg(long)]
        handover: bool,
    },
    /// Set parameters of the running plugin, `name=value`.
    Set {
        #[arg(required = true, value_name = "NAME=VALUE")]
        params: Vec<String>,
    },
    /// Take off.
    Takeoff {
        #[arg(long)]
        drones: Option<String>,
    },
    /// Hand the drones to the swarm algorithm.
    Algorithm {
        #[arg(long)]
        drones: Option<String>,
    },
    /// Hold position.
    Hover {
        #[arg(long)]
        drones: Option<String>,
    },
    /// Land.
    Land {
        #[arg(long)]
        drones: Option<String>,
    },
    /// Motors off now.
    Emergency {
        #[arg(long)]
        drones: Option<String>,
    },
    /// Stop the commander's loop.
    Shutdown,
}

fn params(pairs: &[String]) -> Result<Vec<(String, f64)>> {
    pairs
        .iter()
        .map(|p| {
            let (k, v) = p
                .split_once('=')
                .with_context(|| format!("`{p}`: expected NAME=VALUE"))?;
            let v: f64 = v
                .trim()
                .parse()
                .with_context(|| format!("`{p}`: `{v}` is not a number"))?;
            Ok((k.trim().to_string(), v))
        })
        .collect()
}

fn print_status(s: &Status) {
    println!(
        "{} Hz{}, {} ticks, {} overruns; lateness p50/p99/max {:.0}/{:.0}/{:.0} µs; tick p50/p99/max {:.0}/{:.0}/{:.0} µs",
        s.rate_hz,
        if s.realtime { " (real-time)" } else { "" },
        s.ticks,
        s.overruns,
        s.lateness_us_p50,
        s.lateness_us_p99,
        s.lateness_us_max,
        s.tick_us_p50,
        s.tick_us_p99,
        s.tick_us_max
    );
    println!(
        "plugin {} (generation {}), {} faults",
        s.plugin, s.plugin_generation, s.faults
    );
    for f in &s.fleets {
        println!(
            "fleet {:<12} {:<28} {:<7} sent {} accepted {} rejected {} (malformed {}, forged {}, replayed {}, stale {}, invalid {}, foreign {})",
            f.name,
            f.link,
            f.peer,
            f.sent,
            f.accepted,
            f.rejected,
            f.malformed,
            f.forged,
            f.replayed,
            f.stale,
            f.invalid,
            f.foreign
        );
    }
    println!(
        "drone fleet        mode         age_s   lost  x_m      y_m      z_m    battery refused bridge"
    );
    for d in &s.drones {
        let age = d.pose_age_s.map_or("-".to_string(), |a| format!("{a:.3}"));
        let bat = d
            .battery_frac
            .map_or("-".to_string(), |b| format!("{:.0}%", b * 100.0));
        println!(
            "{:>5} {:<12} {:<12} {:>7} {:<5} {:>8.2} {:>8.2} {:>6.2} {:>7} {:>7} {}",
            d.id,
            d.fleet,
            d.mode,
            age,
            d.lost,
            d.position_m[0],
            d.position_m[1],
            d.position_m[2],
            bat,
            d.rejected_states,
            d.bridge_flags.join(",")
        );
    }
}

/// Runs one control operation.
pub fn run(args: CtlArgs) -> Result<()> {
    let socket = args
        .socket
        .clone()
        .unwrap_or_else(|| default_socket_path(&args.name));
    let mut client = ControlClient::connect(&socket).context(
        "reaching the commander (is `coflyers fly` running? it prints its control socket at start)",
    )?;
    let flight = |client: &mut ControlClient, c: FlightCommand, d: &Option<String>| -> Result<()> {
        client.flight(c, &drones(d)?).map_err(anyhow::Error::new)
    };
    match &args.op {
        CtlOp::Status => {
            let s = client.status().map_err(anyhow::Error::new)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print_status(&s);
            }
        }
        CtlOp::Swap {
            plugin,
            set,
            handover,
        } => {
            let request = PluginRequest {
                plugin: plugin.clone(),
                params: params(set)?,
                handover: *handover,
            };
            let generation = client.swap(&request).map_err(anyhow::Error::new)?;
            println!("swapped to {plugin}: generation {generation}");
        }
        CtlOp::Set { params: p } => {
            client.set_params(&params(p)?).map_err(anyhow::Error::new)?;
        }
        CtlOp::Takeoff { drones } => flight(&mut client, FlightCommand::Takeoff, drones)?,
        CtlOp::Algorithm { drones } => flight(&mut client, FlightCommand::Algorithm, drones)?,
        CtlOp::Hover { drones } => flight(&mut client, FlightCommand::Hover, drones)?,
        CtlOp::Land { drones } => flight(&mut client, FlightCommand::Land, drones)?,
        CtlOp::Emergency { drones } => flight(&mut client, FlightCommand::Emergency, drones)?,
        CtlOp::Shutdown => client.shutdown().map_err(anyhow::Error::new)?,
    }
    Ok(())
}
