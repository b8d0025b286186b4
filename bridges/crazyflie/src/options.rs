//! `[fleet.bridge_options]` of a `crazyflie` fleet (the runtime's own keys — `rate_hz`,
//! `silence_hover_s`, `silence_land_s`, `stop_timeout_s` — come on top):
//!
//! ```toml
//! [fleet.bridge_options]
//! uris = ["radio://0/80/2M/E7E7E7E701", "radio://0/80/2M/E7E7E7E702"]  # one per drone, ascending id
//!                                 # or udp://127.0.0.1:19850 (CrazySim, the emulator)
//! estimator = "kalman"            # kalman | complementary | keep (default kalman)
//! controller = "pid"              # pid | mellinger | indi | brescianini | keep (default pid)
//! extpos_std_m = 0.005            # locSrv.extPosStdDev (default: the firmware's)
//! state_rate_hz = 50              # log-block rate, 10..100
//! toc_cache = "toc-cache"         # relative to the fleet file; default ~/.cache/coflyers/crazyflie
//! takeoff_speed_mps = 0.5         # land_speed_mps = 0.4
//! mocap_land_s = 0.5              # mocap loss → land
//! extpose = false                 # send the orientation too
//! link_lost_s = 0.5               # radio / UDP silence → reported lost
//! battery_land_v = 3.3            # with battery_samples = 10 readings in a row → land
//! connect_timeout_s = 5           # per connection phase
//! [fleet.bridge_options.mocap]    # the same keys as the Tello bridge's
//! kind = "natnet"                 # natnet | none (the Crazyflies position themselves)
//! server = "192.168.1.10"   local = "192.168.1.20"   connection = "multicast"   # | unicast
//! group = "239.255.42.99"   data_port = 1511   command_port = 1510   up_axis = "y"
//! body_ids = [1, 2]               # one per drone; default 0..n-1
//! ```
//!
//! The mocap table repeats the Tello bridge's keys and their NatNet resolution: both belong in
//! `coflyers-mocap` (one reader for every bridge) once that crate reads fleet options.

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use coflyers_mocap::natnet::{DEFAULT_COMMAND_PORT, DEFAULT_DATA_PORT, DEFAULT_MULTICAST_GROUP};
use coflyers_mocap::{Connection, NatNetConfig, UpAxis};
use coflyers_wire::fleet::FleetEntry;
use coflyers_wire::fleet::options::OptionReader;

/// The bridge's option keys (the runtime adds its own).
pub const KEYS: &[&str] = &[
    "uris",
    "estimator",
    "controller",
    "extpos_std_m",
    "state_rate_hz",
    "toc_cache",
    "takeoff_speed_mps",
    "land_speed_mps",
    "mocap_land_s",
    "extpose",
    "link_lost_s",
    "battery_land_v",
    "battery_samples",
    "connect_timeout_s",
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

/// Every option, resolved with its default.
#[derive(Debug, Clone, PartialEq)]
pub struct CrazyflieOptions {
    /// One URI per drone, in ascending drone id.
    pub uris: Vec<String>,
    /// `stabilizer.estimator` to write (None: keep the firmware's).
    pub estimator: Option<u8>,
    /// `stabilizer.controller` to write (None: keep).
    pub controller: Option<u8>,
    /// `locSrv.extPosStdDev` to write.
    pub extpos_std_m: Option<f64>,
    /// Log-block rate, Hz.
    pub state_rate_hz: f64,
    /// TOC cache directory.
    pub toc_cache: Option<PathBuf>,
    /// Takeoff climb speed, m/s.
    pub takeoff_speed_mps: f64,
    /// Landing speed, m/s.
    pub land_speed_mps: f64,
    /// Mocap loss → land, s.
    pub mocap_land_s: f64,
    /// Send extpose.
    pub extpose: bool,
    /// Link silence → lost, s.
    pub link_lost_s: f64,
    /// Low-battery voltage, V.
    pub battery_land_v: f64,
    /// Readings in a row.
    pub battery_samples: u32,
    /// Per-phase connection timeout, s.
    pub connect_timeout_s: f64,
    /// The mocap (None: `kind = "none"`).
    pub natnet: Option<NatNetConfig>,
}

fn default_cache() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("coflyers/crazyflie"))
}

impl CrazyflieOptions {
    /// Reads `entry.bridge_options`; `uris` (from the command line) replaces the fleet file's.
    pub fn from_entry(
        entry: &FleetEntry,
        base_dir: &Path,
        uris: &[String],
        program: &str,
    ) -> Result<Self> {
        let r = OptionReader::new(entry, program);
        let n = entry.drones.len();
        let uris = if uris.is_empty() {
            r.strings("uris")?.with_context(|| {
                format!(
                    "{}: fleet `{}`: no uris (one per drone) in bridge_options or --uri",
                    entry.place("bridge_options"),
                    entry.name
                )
            })?
        } else {
            uris.to_vec()
        };
        if uris.len() != n {
            bail!(
                "{}: fleet `{}`: {} URIs for {n} drones (one per drone, ascending id)",
                entry.place("bridge_options.uris"),
                entry.name,
                uris.len()
            );
        }
        for (i, u) in uris.iter().enumerate() {
            if !(u.starts_with("udp://") || u.starts_with("radio://")) {
                return Err(r
                    .error(
                        &format!("uris[{i}]"),
                        format!(
                            "`{u}` is neither udp://HOST:PORT nor radio://N/CHANNEL/RATE/ADDRESS"
                        ),
                    )
                    .into());
            }
        }
        let estimator = r
            .choice(
                "estimator",
                &[
                    ("kalman", Some(2u8)),
                    ("complementary", Some(1)),
                    ("keep", None),
                ],
            )?
            .unwrap_or(Some(2));
        let controller = r
            .choice(
                "controller",
                &[
                    ("pid", Some(1u8)),
                    ("mellinger", Some(2)),
                    ("indi", Some(3)),
                    ("brescianini", Some(4)),
                    ("keep", None),
                ],
            )?
            .unwrap_or(Some(1));
        let state_rate_hz = r.positive("state_rate_hz")?.unwrap_or(50.0);
        if !(10.0..=100.0).contains(&state_rate_hz) {
            return Err(r
                .error(
                    "state_rate_hz",
                    format!("must lie in 10..100 Hz, found {state_rate_hz}"),
                )
                .into());
        }
        let mocap = match r.table("mocap")? {
            Some(m) => natnet(&m, entry)?,
            None => bail!(
                "{}: fleet `{}`: no [bridge_options.mocap] (kind = \"none\" if the Crazyflies position themselves)",
                entry.place("bridge_options"),
                entry.name
            ),
        };
        Ok(CrazyflieOptions {
            uris,
            estimator,
            controller,
            extpos_std_m: r.positive("extpos_std_m")?,
            state_rate_hz,
            toc_cache: r.path_in("toc_cache", base_dir)?.or_else(default_cache),
            takeoff_speed_mps: r.positive("takeoff_speed_mps")?.unwrap_or(0.5),
            land_speed_mps: r.positive("land_speed_mps")?.unwrap_or(0.4),
            mocap_land_s: r.positive("mocap_land_s")?.unwrap_or(0.5),
            extpose: r.bool("extpose")?.unwrap_or(false),
            link_lost_s: r.positive("link_lost_s")?.unwrap_or(0.5),
            battery_land_v: r.positive("battery_land_v")?.unwrap_or(3.3),
            battery_samples: r.integer::<u32>("battery_samples", 1..)?.unwrap_or(10),
            connect_timeout_s: r.positive("connect_timeout_s")?.unwrap_or(5.0),
            natnet: mocap,
        })
    }
}

fn natnet(m: &OptionReader<'_>, entry: &FleetEntry) -> Result<Option<NatNetConfig>> {
    m.reject_unknown(MOCAP_KEYS)?;
    if m.choice("kind", &[("natnet", true), ("none", false)])? == Some(false) {
        return Ok(None);
    }
    let server = m.ipv4("server")?.with_context(|| {
        format!(
            "{}: fleet `{}`: no mocap server",
            entry.place("bridge_options.mocap"),
            entry.name
        )
    })?;
    let mut c = NatNetConfig::new(server, m.ipv4("local")?.unwrap_or(Ipv4Addr::UNSPECIFIED));
    c.connection = if m
        .choice("connection", &[("multicast", false), ("unicast", true)])?
        .unwrap_or(false)
    {
        Connection::Unicast
    } else {
        Connection::Multicast {
            group: m.ipv4("group")?.unwrap_or(DEFAULT_MULTICAST_GROUP),
        }
    };
    c.data_port = m.port("data_port")?.unwrap_or(DEFAULT_DATA_PORT);
    c.command_port = m.port("command_port")?.unwrap_or(DEFAULT_COMMAND_PORT);
    c.up_axis = m
        .choice(
            "up_axis",
            &[
                ("y", UpAxis::Y),
                ("z", UpAxis::Z),
                ("Y", UpAxis::Y),
                ("Z", UpAxis::Z),
            ],
        )?
        .unwrap_or(UpAxis::Y);
    let n = entry.drones.len();
    let ids: Vec<i32> = m
        .integers::<i32>("body_ids", ..)?
        .unwrap_or_else(|| (0..n as i32).collect());
    if ids.len() != n {
        return Err(m
            .error("body_ids", format!("{} body ids for {n} drones", ids.len()))
            .into());
    }
    c.body_map = ids.into_iter().zip(entry.drones.iter().copied()).collect();
    Ok(Some(c))
}
