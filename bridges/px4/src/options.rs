//! `[fleet.bridge_options]` of a `px4` fleet: where each vehicle is, which system id it has and
//! where its local frame sits in the world; the command line overrides every value.
//!
//! ```toml
//! [fleet.bridge_options]
//! host = "127.0.0.1"        # address we listen on (udpin) for every vehicle
//! base_port = 14540         # vehicle i (i-th drone of the fleet) on base_port + i
//! sysid_base = 1            # vehicle i has MAVLink system id sysid_base + i
//! takeoff_height_m = 2.0    # TAKEOFF without a height
//! rate_hz = 50              # loop rate, [20, 1000] (the runtime's common keys, as
//! silence_hover_s = 0.5     # commander silence → hold   silence_hover_s, silence_land_s
//! silence_land_s = 3.0      # commander silence → land   and stop_timeout_s)
//! spawn_grid = "coflyers"   # or { columns = 4, spacing_m = 2.0, origin_m = [0, 0, 0] }
//! signing_key_file = "px4.key"   # MAVLink 2 signing: 64 hex digits, mode 0600, relative to
//!                                # the fleet file; every vehicle link signs and checks
//! signing_allow_unsigned = false # also accept unsigned messages from the vehicles
//!
//! [[fleet.bridge_options.vehicle]]   # optional: one per drone, in the fleet's drone order
//! drone = 0                 # optional check: the drone this entry is for
//! address = "0.0.0.0"       # listen address of this vehicle (default: host)
//! port = 14550              # default: base_port + i
//! sysid = 7                 # default: sysid_base + i
//! spawn_enu_m = [0.0, 3.0, 0.0]   # default: the spawn grid
//! ```

use coflyers_wire::fleet::FleetEntry;
use coflyers_wire::fleet::options::{BridgeOptionError, OptionReader};

use crate::frames::SpawnOffset;

/// Where vehicle i's local origin sits in the world: column `i mod columns`, row
/// `i / columns`, `spacing_m` apart along east and north from `origin_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpawnGrid {
    /// Vehicles per row (along east).
    pub columns: u32,
    /// Distance between neighbours, m.
    pub spacing_m: f64,
    /// World ENU position of vehicle 0, m.
    pub origin_m: [f64; 3],
}

impl SpawnGrid {
    /// The original CoFlyers Gazebo grid (spec §3.1): 4 columns 2.42 m apart from (−28, −4.84).
    pub const COFLYERS: SpawnGrid = SpawnGrid {
        columns: 4,
        spacing_m: 2.42,
        origin_m: [-28.0, -4.84, 0.0],
    };

    /// Vehicle `index`'s spawn offset.
    pub fn offset(&self, index: u32) -> SpawnOffset {
        let c = self.columns.max(1);
        let (col, row) = (f64::from(index % c), f64::from(index / c));
        let o = self.origin_m;
        SpawnOffset::new([
            o[0] + col * self.spacing_m,
            o[1] + row * self.spacing_m,
            o[2],
        ])
    }
}

/// One `[[fleet.bridge_options.vehicle]]` entry; absent fields come from the fleet-level keys.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VehicleOptions {
    /// Listen address (host only) for this vehicle.
    pub address: Option<String>,
    /// UDP port we listen on for this vehicle.
    pub port: Option<u16>,
    /// The vehicle's MAVLink system id.
    pub sysid: Option<u8>,
    /// Where its local origin sits in the world, ENU, m.
    pub spawn_enu_m: Option<[f64; 3]>,
}

/// The bridge options of a `coflyers-bridge-px4` fleet (all optional).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Px4Options {
    /// Listen address for every vehicle.
    pub host: Option<String>,
    /// Port of the first vehicle.
    pub base_port: Option<u16>,
    /// System id of the first vehicle.
    pub sysid_base: Option<u8>,
    /// Takeoff height when a TAKEOFF gives none, m.
    pub takeoff_height_m: Option<f64>,
    /// Spawn grid of the vehicles without an explicit `spawn_enu_m`.
    pub spawn_grid: Option<SpawnGrid>,
    /// Per-vehicle entries, in the fleet's drone order (empty: none given).
    pub vehicles: Vec<VehicleOptions>,
    /// MAVLink 2 signing key file, as written (relative to the fleet file's directory).
    pub signing_key_file: Option<String>,
    /// Accept unsigned messages from the vehicles while signing.
    pub signing_allow_unsigned: Option<bool>,
}

/// The PX4 bridge's own keys (the runtime reads [`coflyers_bridge_runtime::COMMON_KEYS`]).
pub const KEYS: &[&str] = &[
    "host",
    "base_port",
    "sysid_base",
    "takeoff_height_m",
    "spawn_grid",
    "vehicle",
    "signing_key_file",
    "signing_allow_unsigned",
];
const VEHICLE_KEYS: &[&str] = &["drone", "address", "port", "sysid", "spawn_enu_m"];
const GRID_KEYS: &[&str] = &["columns", "spacing_m", "origin_m"];

/// `[east, north, up]` in m, finite.
fn vec3(r: &OptionReader<'_>, key: &str) -> Result<Option<[f64; 3]>, BridgeOptionError> {
    let Some(v) = r.get(key) else {
        return Ok(None);
    };
    let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let x = match v.as_array().map(Vec::as_slice) {
        Some([e, n, u]) => [number(e), number(n), number(u)],
        _ => [None; 3],
    };
    match x {
        [Some(e), Some(n), Some(u)] if [e, n, u].iter().all(|c| c.is_finite()) => {
            Ok(Some([e, n, u]))
        }
        _ => Err(r.error(key, "expected [east, north, up] in m")),
    }
}

impl Px4Options {
    /// Reads `entry.bridge_options`; every error names the file, line, fleet and key.
    pub fn from_entry(entry: &FleetEntry) -> Result<Self, BridgeOptionError> {
        let r = OptionReader::new(entry, "coflyers-bridge-px4");
        let keys: Vec<&str> = KEYS
            .iter()
            .chain(coflyers_bridge_runtime::COMMON_KEYS)
            .copied()
            .collect();
        r.reject_unknown(&keys)?;
        let mut vehicles = Vec::new();
        if let Some(tables) = r.tables("vehicle")? {
            if tables.len() != entry.drones.len() {
                return Err(r.error(
                    "vehicle",
                    format!(
                        "{} vehicle entries for {} drones: give one per drone, in the fleet's drone order",
                        tables.len(),
                        entry.drones.len()
                    ),
                ));
            }
            for (t, &drone) in tables.iter().zip(&entry.drones) {
                vehicles.push(VehicleOptions::read(t, drone)?);
            }
        }
        Ok(Self {
            host: r.string("host")?.map(str::to_string),
            base_port: r.port("base_port")?,
            sysid_base: r.integer::<u8>("sysid_base", 1..=255)?,
            takeoff_height_m: r.positive("takeoff_height_m")?,
            spawn_grid: SpawnGrid::read(&r, "spawn_grid")?,
            vehicles,
            signing_key_file: r.path_string("signing_key_file")?.map(str::to_string),
            signing_allow_unsigned: r.bool("signing_allow_unsigned")?,
        })
    }
}

impl SpawnGrid {
    /// `"coflyers"`, `"origin"` or a table `{ columns, spacing_m, origin_m }` under `key`.
    fn read(r: &OptionReader<'_>, key: &str) -> Result<Option<Self>, BridgeOptionError> {
        let expected = format!(
            "\"coflyers\", \"origin\" or a table {{ {} }}",
            GRID_KEYS.join(", ")
        );
        let origin = SpawnGrid {
            columns: 1,
            spacing_m: 0.0,
            origin_m: [0.0; 3],
        };
        match r.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => match s.as_str() {
                "coflyers" => Ok(Some(SpawnGrid::COFLYERS)),
                "origin" => Ok(Some(origin)),
                other => Err(r.error(key, format!("unknown grid `{other}` (expected {expected})"))),
            },
            Some(toml::Value::Table(_)) => {
                let Some(t) = r.table(key)? else {
                    return Ok(None);
                };
                t.reject_unknown(GRID_KEYS)?;
                Ok(Some(SpawnGrid {
                    columns: t.integer::<u32>("columns", 1..)?.unwrap_or(origin.columns),
                    spacing_m: t.non_negative("spacing_m")?.unwrap_or(origin.spacing_m),
                    origin_m: vec3(&t, "origin_m")?.unwrap_or(origin.origin_m),
                }))
            }
            Some(_) => Err(r.error(key, format!("expected {expected}"))),
        }
    }
}

impl VehicleOptions {
    /// One `[[fleet.bridge_options.vehicle]]` table, the entry of `drone`.
    fn read(t: &OptionReader<'_>, drone: u32) -> Result<Self, BridgeOptionError> {
        t.reject_unknown(VEHICLE_KEYS)?;
        if let Some(d) = t.integer::<u32>("drone", ..)?
            && d != drone
        {
            return Err(t.error(
                "drone",
                format!(
                    "this entry is for drone {drone} (entries follow the fleet's drone order), not {d}"
                ),
            ));
        }
        Ok(Self {
            address: t.string("address")?.map(str::to_string),
            port: t.port("port")?,
            sysid: t.integer::<u8>("sysid", 1..=255)?,
            spawn_enu_m: vec3(t, "spawn_enu_m")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use coflyers_wire::fleet::FleetFile;

    fn load(options: &str) -> Result<Px4Options, BridgeOptionError> {
        let text = format!(
            "[[fleet]]\nname = \"p\"\nbridge = \"px4\"\nlink = \"iceoryx2\"\ndrones = \"3-4\"\n[fleet.bridge_options]\n{options}"
        );
        let file =
            FleetFile::from_str(&text, std::path::Path::new("px4.toml")).expect("fleet file");
        Px4Options::from_entry(&file.fleets[0])
    }

    #[test]
    fn every_key_is_read() {
        let o = load(
            "host = \"0.0.0.0\"\nbase_port = 15000\nsysid_base = 10\ntakeoff_height_m = 1.5\nrate_hz = 40\nsilence_hover_s = 1\nsilence_land_s = 4.5\nspawn_grid = { columns = 2, spacing_m = 3.0, origin_m = [1, 2, 0] }\n\
             [[fleet.bridge_options.vehicle]]\ndrone = 3\nport = 15100\n\
             [[fleet.bridge_options.vehicle]]\naddress = \"127.0.0.2\"\nsysid = 42\nspawn_enu_m = [5.0, -1.0, 0.5]\n",
        )
        .unwrap();
        assert_eq!(o.host.as_deref(), Some("0.0.0.0"));
        assert_eq!((o.base_port, o.sysid_base), (Some(15000), Some(10)));
        assert_eq!(o.takeoff_height_m, Some(1.5));
        let g = o.spawn_grid.unwrap();
        assert_eq!(g.offset(3).offset_m, [4.0, 5.0, 0.0]);
        assert_eq!(o.vehicles.len(), 2);
        assert_eq!(o.vehicles[0].port, Some(15100));
        assert_eq!(o.vehicles[1].sysid, Some(42));
        assert_eq!(o.vehicles[1].spawn_enu_m, Some([5.0, -1.0, 0.5]));
        assert_eq!(o.vehicles[1].address.as_deref(), Some("127.0.0.2"));
    }

    #[test]
    fn the_coflyers_grid_is_the_spec_grid() {
        let o = load("spawn_grid = \"coflyers\"\n").unwrap();
        for i in 0..8 {
            assert_eq!(
                o.spawn_grid
                    .unwrap()
                    .offset(i)
                    .offset_m
                    .map(|x| (x * 1e6).round()),
                SpawnOffset::coflyers_grid(i)
                    .offset_m
                    .map(|x| (x * 1e6).round())
            );
        }
    }

    #[test]
    fn errors_name_file_line_fleet_and_key() {
        let e = load("base_port = 14540\nbogus = 1\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fleet `p`")
                && e.contains("px4.toml:8")
                && e.contains("bridge_options.bogus"),
            "{e}"
        );
        let e = load("[[fleet.bridge_options.vehicle]]\nport = 1\n[[fleet.bridge_options.vehicle]]\nprot = 2\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bridge_options.vehicle[1].prot") && e.contains("px4.toml:10"),
            "{e}"
        );
        let e = load("[[fleet.bridge_options.vehicle]]\nport = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 vehicle entries for 2 drones"), "{e}");
        let e = load("sysid_base = 300\n").unwrap_err().to_string();
        assert!(e.contains("sysid_base") && e.contains("1..=255"), "{e}");
        let e = load("spawn_grid = { columns = 2, pitch = 1 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bridge_options.spawn_grid.pitch"), "{e}");
        let e =
            load("[[fleet.bridge_options.vehicle]]\ndrone = 4\n[[fleet.bridge_options.vehicle]]\n")
                .unwrap_err()
                .to_string();
        assert!(
            e.contains("vehicle[0].drone") && e.contains("for drone 3"),
            "{e}"
        );
    }
}
