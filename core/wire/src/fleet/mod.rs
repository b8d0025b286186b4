//! The fleet file: which drone ids live behind which bridge, over which link.
//!
//! ```toml
//! [commander]                 # optional
//! name = "lab"                # control socket name
//!
//! [[fleet]]
//! name = "virtual"            # unique; letters, digits, `_` and `-`
//! bridge = "sim"              # sim | tello | px4 | coflyers (an unmodified CoFlyers bridge)
//! link = "iceoryx2"           # iceoryx2 | udp | coflyers-udp
//! drones = "5-9"              # ranges and lists: "0-4", "0,2,5-7" (or an array of ids)
//! [fleet.bridge_options]      # free table handed to the bridge
//! ```
//!
//! `link = "udp"` (our authenticated framing) needs `commander_addr` (the commander's socket for
//! this fleet), `bridge_addr` (the bridge's socket, the allow-listed peer) and `key_file`
//! (relative to the fleet file). `link = "coflyers-udp"` (the original's package, spec §2)
//! needs `local_ip` (the commander's address), `peer_ips` (one, or one per drone in ascending id
//! order), `angles` (`radians` | `degrees`) and `battery` (`fraction` | `percent` | `volts` with
//! `battery_empty_v` and `battery_full_v` | `ignore`); `state_base_port` (21000) and
//! `battery_base_port` (20000) are optional. As in the original, drone `i` (its global id) uses
//! the commander ports `state_base_port + 2i` and `battery_base_port + 2i` and the bridge port
//! `state_base_port + 2i + 1`.
//!
//! The original's mixed mode (`sim_quad = 2`: real drones `0..number_real`, virtual ones after
//! them) is two `[[fleet]]` tables, e.g. a `tello` fleet and a `sim` fleet. Every error names the
//! file, the line and the dotted key; port collisions between fleets (silent in the original,
//! spec §7.10) are load errors naming both fleets.

mod error;
mod ids;
mod open;
pub mod options;
mod parse;
mod spans;
mod validate;

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};

use serde::Serialize;

/// The wire units of a `coflyers-udp` link (one definition, in the package codec).
pub use crate::package::{AngleUnit, BatteryUnit};
pub use error::{FleetError, Place, PortUse};
pub use ids::{check_ids, parse_drone_list};
pub use open::{open_bridge_link, open_commander_link};

/// A parsed and validated fleet file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FleetFile {
    /// The file it was read from (the label given to [`FleetFile::from_str`]).
    pub origin: PathBuf,
    /// The `[commander]` table (defaults when absent).
    pub commander: CommanderSection,
    /// The `[[fleet]]` tables, in file order.
    pub fleets: Vec<FleetEntry>,
}

/// `[commander]`: settings of the commander process itself.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CommanderSection {
    /// Name of the control socket; `None` lets the commander choose.
    pub name: Option<String>,
}

/// One `[[fleet]]`: a bridge process and the drones behind it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FleetEntry {
    /// Unique name (also names the iceoryx2 services `coflyers/<name>/…`).
    pub name: String,
    /// Which bridge program serves the fleet.
    pub bridge: BridgeKind,
    /// Transport between the commander and the bridge, with its settings.
    pub link: LinkSpec,
    /// Global drone ids, ascending, at most [`crate::message::MAX_FLEET_DRONES`].
    pub drones: Vec<u32>,
    /// `[fleet.bridge_options]`, handed to the bridge as it is.
    pub bridge_options: toml::Table,
    /// Where the entry was written (file label, 1-based line of its `[[fleet]]`, index).
    pub origin: EntryOrigin,
}

/// Where a [`FleetEntry`] came from, to name places in the bridges' own errors.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct EntryOrigin {
    /// File label.
    pub source: String,
    /// Index in the file's `fleet` array.
    pub index: usize,
    /// Line of every key of the entry, relative to it (`drones`, `bridge_options.rate_hz`).
    #[serde(skip)]
    pub lines: BTreeMap<String, usize>,
    /// Line of the `[[fleet]]` header.
    pub line: Option<usize>,
}

impl FleetEntry {
    /// The place of `key` inside this entry, e.g. `bridge_options.rate_hz` →
    /// `fleets.toml:12: fleet[1].bridge_options.rate_hz`.
    pub fn place(&self, key: &str) -> Place {
        Place {
            source: self.origin.source.clone(),
            line: spans::nearest_line(&self.origin.lines, key).or(self.origin.line),
            key: format!("fleet[{}].{key}", self.origin.index),
        }
    }

    /// True if the fleet serves drone `id`.
    pub fn serves(&self, id: u32) -> bool {
        self.drones.binary_search(&id).is_ok()
    }
}

/// Which bridge program serves a fleet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BridgeKind {
    /// `coflyers-bridge-sim`: virtual drones flown by a coflyers-sim motion model.
    Sim,
    /// Tello drones under motion capture.
    Tello,
    /// PX4 (SITL or real) over MAVLink.
    Px4,
    /// An unmodified CoFlyers bridge (ROS `udp_node`, the Tello Windows bridge, ...).
    Coflyers,
    /// Crazyflies over CRTP (Crazyradio, or CRTP over UDP for CrazySim / the emulator).
    Crazyflie,
}

impl BridgeKind {
    /// Spelling in the fleet file.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::Tello => "tello",
            Self::Px4 => "px4",
            Self::Coflyers => "coflyers",
            Self::Crazyflie => "crazyflie",
        }
    }
}

/// The transport of one fleet, with its settings.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum LinkSpec {
    /// iceoryx2 shared memory (bridge on the same machine); services `coflyers/<fleet>/…`.
    Iceoryx2,
    /// Our authenticated framing over UDP, one socket per side.
    Udp {
        /// The commander's socket for this fleet (it binds here; the bridge sends here).
        commander_addr: SocketAddr,
        /// The bridge's socket (it binds here; the commander's allow-listed peer).
        bridge_addr: SocketAddr,
        /// Pre-shared key file as written (relative paths are relative to the fleet file; see
        /// [`LinkSpec::key_path`]).
        key_file: PathBuf,
    },
    /// The original CoFlyers UDP package, one port pair per drone (spec §2).
    CoflyersUdp {
        /// The commander's own address (it binds its per-drone sockets here).
        local_ip: IpAddr,
        /// Bridge address: one for every drone, or one per drone in ascending id order.
        peer_ips: Vec<IpAddr>,
        /// Commander state port of drone i is `state_base_port + 2i`; the bridge's is `+ 1`.
        state_base_port: u16,
        /// Commander battery port of drone i is `battery_base_port + 2i`.
        battery_base_port: u16,
        /// Unit of the angles the bridge sends.
        angles: AngleUnit,
        /// Unit of the battery value the bridge sends.
        battery: BatteryUnit,
    },
}

impl LinkSpec {
    /// Spelling in the fleet file.
    pub const fn as_str(&self) -> &'static str {
        match self {
            Self::Iceoryx2 => "iceoryx2",
            Self::Udp { .. } => "udp",
            Self::CoflyersUdp { .. } => "coflyers-udp",
        }
    }

    /// The key file of a `udp` link resolved against `base_dir` (the fleet file's directory);
    /// `None` for other links.
    pub fn key_path(&self, base_dir: &Path) -> Option<PathBuf> {
        match self {
            Self::Udp { key_file, .. } => Some(base_dir.join(key_file)),
            _ => None,
        }
    }

    /// The bridge address of the `k`-th drone (ascending id order) of a `coflyers-udp` link.
    pub fn peer_ip(&self, k: usize) -> Option<IpAddr> {
        match self {
            Self::CoflyersUdp { peer_ips, .. } if peer_ips.len() == 1 => Some(peer_ips[0]),
            Self::CoflyersUdp { peer_ips, .. } => peer_ips.get(k).copied(),
            _ => None,
        }
    }
}

impl FleetFile {
    /// Reads, parses and validates the fleet file at `path`, and checks that every key file
    /// it names exists.
    pub fn load(path: &Path) -> Result<Self, FleetError> {
        let text = std::fs::read_to_string(path).map_err(|source| FleetError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let file = Self::from_str(&text, path)?;
        validate::key_files(&file)?;
        Ok(file)
    }

    /// Parses and validates fleet-file `text`; `origin` names it in errors and is the base of
    /// relative paths. Does not touch the file system.
    pub fn from_str(text: &str, origin: &Path) -> Result<Self, FleetError> {
        let doc = spans::Doc::parse(text, &origin.display().to_string())?;
        let file = parse::fleet_file(&doc, origin)?;
        validate::across_fleets(&file, &doc)?;
        Ok(file)
    }

    /// The directory relative paths in the file are resolved against.
    pub fn base_dir(&self) -> PathBuf {
        match self.origin.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    /// Every drone id of every fleet, ascending.
    pub fn drone_ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self
            .fleets
            .iter()
            .flat_map(|f| f.drones.iter().copied())
            .collect();
        ids.sort_unstable();
        ids
    }

    /// The fleet that serves drone `id`.
    pub fn fleet_of(&self, id: u32) -> Option<&FleetEntry> {
        self.fleets.iter().find(|f| f.serves(id))
    }

    /// The fleet called `name`.
    pub fn fleet(&self, name: &str) -> Option<&FleetEntry> {
        self.fleets.iter().find(|f| f.name == name)
    }

    /// The fleet called `name`, or an error naming the file and the fleets it has.
    pub fn require(&self, name: &str) -> Result<&FleetEntry, FleetError> {
        self.fleet(name).ok_or_else(|| FleetError::NoFleet {
            file: self.origin.clone(),
            name: name.to_string(),
            known: self.names().iter().map(|n| n.to_string()).collect(),
        })
    }

    /// The fleet names, in file order (for messages).
    pub fn names(&self) -> Vec<&str> {
        self.fleets.iter().map(|f| f.name.as_str()).collect()
    }
}
