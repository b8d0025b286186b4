//! The Tello bridge's own arguments and their resolution against `[fleet.bridge_options]`
//! ([`crate::options`]): command-line flags override the file, then the defaults.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use coflyers_mocap::natnet::{DEFAULT_COMMAND_PORT, DEFAULT_DATA_PORT, DEFAULT_MULTICAST_GROUP};
use coflyers_mocap::{Connection, NatNetConfig, UpAxis};
use coflyers_wire::message::MAX_FLEET_DRONES;

use crate::drone::DroneConfig;
use crate::gains::Gains;
use crate::options::{MocapKind, TelloOptions};

/// The Tello bridge's own arguments (after the runtime's common ones).
#[derive(Args, Debug, Clone, Default)]
pub struct TelloBridgeArgs {
    /// Tello IP, one per drone in ascending drone id (repeat; replaces `tello_ips`).
    #[arg(long = "tello-ip")]
    pub tello_ips: Vec<IpAddr>,
    /// Our address on the Tellos' network (default 0.0.0.0).
    #[arg(long)]
    pub local_ip: Option<IpAddr>,
    /// Port the Tellos send their state to; also our command socket (default 8890).
    #[arg(long)]
    pub state_port: Option<u16>,
    /// The Tellos' command port (default 8889).
    #[arg(long)]
    pub tello_port: Option<u16>,
    /// rc stream rate per Tello, Hz (default 50; at most the loop rate).
    #[arg(long)]
    pub rc_rate_hz: Option<f64>,
    /// params_controller.txt (default: the original's shipped gains).
    #[arg(long)]
    pub gains_file: Option<PathBuf>,
    /// Mocap loss → rc 0 0 0 0, s (default 0.2).
    #[arg(long)]
    pub mocap_hover_s: Option<f64>,
    /// Mocap loss → land, s (default 1).
    #[arg(long)]
    pub mocap_land_s: Option<f64>,
    /// Tello silence → reported lost, s (default 1).
    #[arg(long)]
    pub tello_lost_s: Option<f64>,
    /// Battery below this → land, percent (default 10).
    #[arg(long)]
    pub battery_land_pct: Option<f64>,
    /// NatNet server (Motive) address.
    #[arg(long)]
    pub mocap_server: Option<Ipv4Addr>,
    /// Our interface towards Motive.
    #[arg(long)]
    pub mocap_local: Option<Ipv4Addr>,
    /// NatNet data port (unicast: the port we bind; 0 = kernel-chosen).
    #[arg(long)]
    pub mocap_data_port: Option<u16>,
    /// NatNet command port.
    #[arg(long)]
    pub mocap_command_port: Option<u16>,
}

/// Everything resolved from the fleet file and the flags.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// Where the shared socket binds.
    pub local: SocketAddr,
    /// One per drone.
    pub drones: Vec<DroneConfig>,
    /// `None` = no mocap.
    pub natnet: Option<NatNetConfig>,
}

/// Resolves the options of fleet `entry` (see [`crate::options`]) with `args` overriding;
/// `rate_hz` is the loop rate (the rc stream cannot be faster).
pub fn resolve(
    args: &TelloBridgeArgs,
    entry: &coflyers_wire::fleet::FleetEntry,
    base_dir: &std::path::Path,
    rate_hz: f64,
) -> Result<Resolved> {
    let o = TelloOptions::from_entry(entry, base_dir)?;
    let n = entry.drones.len();
    if n > MAX_FLEET_DRONES {
        bail!(
            "fleet `{}`: more than {MAX_FLEET_DRONES} drones",
            entry.name
        );
    }
    let ips = if args.tello_ips.is_empty() {
        o.tello_ips.clone().with_context(|| {
            format!(
                "{}: fleet `{}`: no tello_ips (one per drone) in bridge_options or --tello-ip",
                entry.place("bridge_options"),
                entry.name
            )
        })?
    } else {
        args.tello_ips.clone()
    };
    if ips.len() != n {
        bail!(
            "{}: fleet `{}`: {} Tello IPs for {n} drones {:?} (one per drone, ascending id)",
            entry.place("bridge_options.tello_ips"),
            entry.name,
            ips.len(),
            entry.drones
        );
    }
    let local_ip = args
        .local_ip
        .or(o.local_ip)
        .unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED));
    let state_port = args.state_port.or(o.state_port).unwrap_or(8890);
    let tello_port = args.tello_port.or(o.tello_port).unwrap_or(8889);
    let gains = match args.gains_file.clone().or(o.gains_file.clone()) {
        Some(p) => Gains::load(&p).with_context(|| format!("fleet `{}`", entry.name))?,
        None => Gains::default(),
    };
    let mut drones = Vec::with_capacity(n);
    for (k, (&drone, &ip)) in entry.drones.iter().zip(&ips).enumerate() {
        let mut c = DroneConfig::new(drone, SocketAddr::new(ip, tello_port));
        c.gains = gains;
        let pick = |a: Option<f64>, b: Option<f64>, d: f64| a.or(b).unwrap_or(d);
        c.timing.rc_rate_hz = pick(args.rc_rate_hz, o.rc_rate_hz, c.timing.rc_rate_hz);
        c.timing.reply_timeout_s = o.reply_timeout_s.unwrap_or(c.timing.reply_timeout_s);
        c.timing.motion_timeout_s = o.motion_timeout_s.unwrap_or(c.timing.motion_timeout_s);
        c.timing.attempts = o.attempts.unwrap_or(c.timing.attempts);
        c.takeoff_height_m = o.takeoff_height_m.unwrap_or(c.takeoff_height_m);
        c.mocap_hover_s = pick(args.mocap_hover_s, o.mocap_hover_s, c.mocap_hover_s);
        c.mocap_land_s = pick(args.mocap_land_s, o.mocap_land_s, c.mocap_land_s);
        c.tello_lost_s = pick(args.tello_lost_s, o.tello_lost_s, c.tello_lost_s);
        c.battery_land_pct = pick(
            args.battery_land_pct,
            o.battery_land_pct,
            c.battery_land_pct,
        );
        for (what, x) in [
            ("rc_rate_hz", c.timing.rc_rate_hz),
            ("mocap_hover_s", c.mocap_hover_s),
            ("mocap_land_s", c.mocap_land_s),
            ("tello_lost_s", c.tello_lost_s),
        ] {
            if !(x.is_finite() && x > 0.0) {
                bail!("fleet `{}`: {what} {x} must be greater than 0", entry.name);
            }
        }
        if k == 0 && c.timing.rc_rate_hz > rate_hz {
            bail!(
                "fleet `{}`: rc_rate_hz {} is faster than the loop's rate_hz {rate_hz}",
                entry.name,
                c.timing.rc_rate_hz
            );
        }
        drones.push(c);
    }
    let m = &o.mocap;
    let natnet = match m.kind.unwrap_or_default() {
        MocapKind::None => None,
        MocapKind::NatNet => {
            let server = args.mocap_server.or(m.server).with_context(|| {
                format!(
                    "{}: fleet `{}`: no mocap server (bridge_options.mocap.server or --mocap-server)",
                    entry.place("bridge_options.mocap"),
                    entry.name
                )
            })?;
            let local = args
                .mocap_local
                .or(m.local)
                .unwrap_or(Ipv4Addr::UNSPECIFIED);
            let mut c = NatNetConfig::new(server, local);
            c.connection = if m.unicast.unwrap_or(false) {
                Connection::Unicast
            } else {
                Connection::Multicast {
                    group: m.group.unwrap_or(DEFAULT_MULTICAST_GROUP),
                }
            };
            c.data_port = args
                .mocap_data_port
                .or(m.data_port)
                .unwrap_or(DEFAULT_DATA_PORT);
            c.command_port = args
                .mocap_command_port
                .or(m.command_port)
                .unwrap_or(DEFAULT_COMMAND_PORT);
            c.up_axis = if m.z_up.unwrap_or(false) {
                UpAxis::Z
            } else {
                UpAxis::Y
            };
            let ids: Vec<i32> = match &m.body_ids {
                Some(ids) => ids.clone(),
                None => (0..n as i32).collect(),
            };
            if ids.len() != n {
                bail!(
                    "{}: fleet `{}`: {} body ids for {n} drones",
                    entry.place("bridge_options.mocap.body_ids"),
                    entry.name,
                    ids.len()
                );
            }
            c.body_map = ids.into_iter().zip(entry.drones.iter().copied()).collect();
            Some(c)
        }
    };
    Ok(Resolved {
        local: SocketAddr::new(local_ip, state_port),
        drones,
        natnet,
    })
}
