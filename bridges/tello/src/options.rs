//! `[fleet.bridge_options]` of a `tello` fleet: settings the command line may override.
//!
//! ```toml
//! [fleet.bridge_options]
//! tello_ips = ["192.168.200.2", "192.168.200.9"]  # one per drone, ascending drone id
//! local_ip = "192.168.200.15"   # our address on the Tellos' router (default 0.0.0.0)
//! state_port = 8890             # where the Tellos send state; also our command socket
//! tello_port = 8889             # the Tellos' command port
//! rate_hz = 100                 # loop rate, [20, 1000] (the runtime's; ≥ rc_rate_hz)
//! rc_rate_hz = 50               # rc stream rate per Tello
//! gains_file = "params_controller.txt"   # relative to the fleet file; default: shipped gains
//! takeoff_height_m = 0.7
//! silence_hover_s = 0.5         # commander silence → rc 0 0 0 0 (the runtime's watchdog)
//! silence_land_s = 3.0          # commander silence → land (the runtime's watchdog)
//! mocap_hover_s = 0.2           # mocap loss → rc 0 0 0 0
//! mocap_land_s = 1.0            # mocap loss → land
//! tello_lost_s = 1.0            # Tello silence → reported lost
//! battery_land_pct = 10
//! reply_timeout_s = 0.5         # command / battery? reply timeout
//! motion_timeout_s = 10         # takeoff / land reply timeout
//! attempts = 3                  # sends per request
//! [fleet.bridge_options.mocap]
//! kind = "natnet"               # natnet | none
//! server = "192.168.200.1"
//! local = "192.168.200.15"
//! connection = "multicast"      # multicast | unicast
//! group = "239.255.42.99"
//! data_port = 1511
//! command_port = 1510
//! up_axis = "y"                 # y | z
//! body_ids = [0, 1]             # one per drone; default 0..n−1 in fleet order
//! ```

use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};

use coflyers_wire::fleet::FleetEntry;
use coflyers_wire::fleet::options::{BridgeOptionError, OptionReader};

/// Mocap kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MocapKind {
    /// OptiTrack NatNet.
    #[default]
    NatNet,
    /// No mocap (the drones never get a pose; for SDK-only tests).
    None,
}

/// `[fleet.bridge_options.mocap]`; every key optional.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MocapOptions {
    pub kind: Option<MocapKind>,
    pub server: Option<Ipv4Addr>,
    pub local: Option<Ipv4Addr>,
    /// `true` = unicast, `false` = multicast.
    pub unicast: Option<bool>,
    pub group: Option<Ipv4Addr>,
    pub data_port: Option<u16>,
    pub command_port: Option<u16>,
    /// `true` = Z up, `false` = Y up.
    pub z_up: Option<bool>,
    pub body_ids: Option<Vec<i32>>,
}

/// `[fleet.bridge_options]`; every key optional.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TelloOptions {
    pub tello_ips: Option<Vec<IpAddr>>,
    pub local_ip: Option<IpAddr>,
    pub state_port: Option<u16>,
    pub tello_port: Option<u16>,
    pub rc_rate_hz: Option<f64>,
    /// Resolved against the fleet file's directory.
    pub gains_file: Option<PathBuf>,
    pub takeoff_height_m: Option<f64>,
    pub mocap_hover_s: Option<f64>,
    pub mocap_land_s: Option<f64>,
    pub tello_lost_s: Option<f64>,
    pub battery_land_pct: Option<f64>,
    pub reply_timeout_s: Option<f64>,
    pub motion_timeout_s: Option<f64>,
    pub attempts: Option<u32>,
    pub mocap: MocapOptions,
}

/// The Tello bridge's own keys (the runtime reads [`coflyers_bridge_runtime::COMMON_KEYS`]).
pub const KEYS: &[&str] = &[
    "tello_ips",
    "local_ip",
    "state_port",
    "tello_port",
    "rc_rate_hz",
    "gains_file",
    "takeoff_height_m",
    "mocap_hover_s",
    "mocap_land_s",
    "tello_lost_s",
    "battery_land_pct",
    "reply_timeout_s",
    "motion_timeout_s",
    "attempts",
    "mocap",
];

const MOCAP_KEYS: &[&str] = &[
    "kind",
    "server",
    "local",
    "connection",
    "group",
    "data_port",
    "command_port",
    "up_axis",
    "body_ids",
];

impl TelloOptions {
    /// Reads `entry.bridge_options`; relative paths are resolved against `base_dir`.
    pub fn from_entry(entry: &FleetEntry, base_dir: &Path) -> Result<Self, BridgeOptionError> {
        let r = OptionReader::new(entry, "coflyers-bridge-tello");
        let keys: Vec<&str> = KEYS
            .iter()
            .chain(coflyers_bridge_runtime::COMMON_KEYS)
            .copied()
            .collect();
        r.reject_unknown(&keys)?;
        Ok(Self {
            tello_ips: r.ips("tello_ips")?,
            local_ip: r.ip("local_ip")?,
            state_port: r.port("state_port")?,
            tello_port: r.port("tello_port")?,
            rc_rate_hz: r.positive("rc_rate_hz")?,
            gains_file: r.path_in("gains_file", base_dir)?,
            takeoff_height_m: r.positive("takeoff_height_m")?,
            mocap_hover_s: r.positive("mocap_hover_s")?,
            mocap_land_s: r.positive("mocap_land_s")?,
            tello_lost_s: r.positive("tello_lost_s")?,
            battery_land_pct: r.non_negative("battery_land_pct")?,
            reply_timeout_s: r.positive("reply_timeout_s")?,
            motion_timeout_s: r.positive("motion_timeout_s")?,
            attempts: r.integer::<u32>("attempts", 1..)?,
            mocap: match r.table("mocap")? {
                Some(m) => MocapOptions::read(&m)?,
                None => MocapOptions::default(),
            },
        })
    }
}

impl MocapOptions {
    fn read(m: &OptionReader<'_>) -> Result<Self, BridgeOptionError> {
        m.reject_unknown(MOCAP_KEYS)?;
        Ok(Self {
            kind: m.choice(
                "kind",
                &[("natnet", MocapKind::NatNet), ("none", MocapKind::None)],
            )?,
            server: m.ipv4("server")?,
            local: m.ipv4("local")?,
            unicast: m.choice("connection", &[("multicast", false), ("unicast", true)])?,
            group: m.ipv4("group")?,
            data_port: m.port("data_port")?,
            command_port: m.port("command_port")?,
            z_up: m.choice(
                "up_axis",
                &[("y", false), ("z", true), ("Y", false), ("Z", true)],
            )?,
            body_ids: m.integers::<i32>("body_ids", ..)?,
        })
    }
}
