//! The PX4 bridge's own arguments and the vehicles' configurations: one [`VehicleConfig`] per
//! drone (PX4 SITL instance i on udpin port `base_port + i`, system id `sysid_base + i`, or
//! what the fleet's [`Px4Options`] say).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use coflyers_wire::fleet::FleetEntry;

use crate::frames::SpawnOffset;
use crate::options::{Px4Options, SpawnGrid};
use crate::vehicle::{Signing, VehicleConfig};

/// The PX4 bridge's own arguments (after the runtime's common ones). Every option not given
/// here comes from the fleet's `[fleet.bridge_options]`, then the default.
#[derive(Args, Debug, Clone, Default)]
pub struct Px4BridgeArgs {
    /// Address we listen on for the vehicles' MAVLink (default 127.0.0.1); overrides every
    /// vehicle's `address`.
    #[arg(long)]
    pub host: Option<String>,
    /// UDP port of the fleet's first vehicle; vehicle i uses base_port + i (default 14540);
    /// overrides every vehicle's `port`.
    #[arg(long)]
    pub base_port: Option<u16>,
    /// MAVLink system id of the first vehicle; vehicle i has sysid_base + i (default 1);
    /// overrides every vehicle's `sysid`.
    #[arg(long)]
    pub sysid_base: Option<u8>,
    /// Place vehicle i at the CoFlyers Gazebo spawn grid (spec §3.1), whatever the file says.
    #[arg(long)]
    pub coflyers_grid: bool,
    /// Takeoff height when the command gives none, m (default 2).
    #[arg(long)]
    pub takeoff_height_m: Option<f64>,
    /// MAVLink 2 signing key file (64 hex digits, mode 0600): sign every message and accept
    /// only validly signed ones (default: `bridge_options.signing_key_file`, else unsigned).
    #[arg(long)]
    pub signing_key_file: Option<PathBuf>,
}

/// The vehicles' configurations for `entry`: command line, then `bridge_options`, then the
/// SITL defaults (vehicle i: `udpin:127.0.0.1:14540+i`, sysid 1+i, spawn at the origin).
pub fn vehicle_configs(
    entry: &FleetEntry,
    args: &Px4BridgeArgs,
    options: &Px4Options,
    base_dir: &Path,
) -> Result<Vec<VehicleConfig>> {
    let key_file = args
        .signing_key_file
        .clone()
        .or_else(|| options.signing_key_file.as_ref().map(|f| base_dir.join(f)));
    let key = match &key_file {
        Some(path) => Some(
            read_signing_key(path)
                .with_context(|| format!("fleet `{}`: MAVLink signing key", entry.name))?,
        ),
        None => None,
    };
    let host = args
        .host
        .clone()
        .or_else(|| options.host.clone())
        .unwrap_or_else(|| "127.0.0.1".into());
    let base_port = args.base_port.or(options.base_port).unwrap_or(14540);
    let sysid_base = args.sysid_base.or(options.sysid_base).unwrap_or(1);
    let grid = if args.coflyers_grid {
        Some(SpawnGrid::COFLYERS)
    } else {
        options.spawn_grid
    };
    let mut out: Vec<VehicleConfig> = Vec::with_capacity(entry.drones.len());
    for (i, &drone) in entry.drones.iter().enumerate() {
        let i16 = u16::try_from(i).context("vehicle index")?;
        let per = options.vehicles.get(i).cloned().unwrap_or_default();
        let mut c = VehicleConfig::sitl(drone, i16);
        let port = match (args.base_port, per.port) {
            (None, Some(p)) => p,
            _ => base_port.checked_add(i16).with_context(|| {
                format!(
                    "fleet `{}`: port of vehicle {i} (drone {drone}) overflows",
                    entry.name
                )
            })?,
        };
        let address = match (&args.host, &per.address) {
            (None, Some(a)) => a.clone(),
            _ => host.clone(),
        };
        c.address = if address.contains(':') {
            format!("udpin:[{address}]:{port}")
        } else {
            format!("udpin:{address}:{port}")
        };
        c.target_system = match (args.sysid_base, per.sysid) {
            (None, Some(s)) => s,
            _ => u8::try_from(i)
                .ok()
                .and_then(|k| sysid_base.checked_add(k))
                .with_context(|| {
                    format!(
                        "fleet `{}`: system id of vehicle {i} (drone {drone}) overflows 255",
                        entry.name
                    )
                })?,
        };
        c.spawn = match (args.coflyers_grid, per.spawn_enu_m, grid) {
            (false, Some(p), _) => SpawnOffset::new(p),
            (_, _, Some(g)) => g.offset(i as u32),
            _ => SpawnOffset::default(),
        };
        c.signing = key.map(|key| Signing {
            key,
            link_id: i as u8,
            allow_unsigned: options.signing_allow_unsigned.unwrap_or(false),
        });
        if let Some(h) = args.takeoff_height_m.or(options.takeoff_height_m) {
            c.takeoff_height_m = h;
        }
        if !(c.takeoff_height_m.is_finite() && c.takeoff_height_m > 0.0) {
            bail!(
                "fleet `{}`: takeoff height {} m: must be > 0",
                entry.name,
                c.takeoff_height_m
            );
        }
        if let Some(o) = out.iter().find(|o| o.address == c.address) {
            bail!(
                "fleet `{}`: drones {} and {drone} both listen on `{}`",
                entry.name,
                o.drone,
                c.address
            );
        }
        if let Some(o) = out.iter().find(|o| o.target_system == c.target_system) {
            bail!(
                "fleet `{}`: drones {} and {drone} both have system id {}",
                entry.name,
                o.drone,
                c.target_system
            );
        }
        out.push(c);
    }
    Ok(out)
}

/// Reads a MAVLink 2 signing key: 64 hex digits in a file only its owner may read.
pub fn read_signing_key(path: &Path) -> Result<[u8; 32]> {
    use std::os::unix::fs::PermissionsExt;
    let meta = std::fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    let mode = meta.permissions().mode() & 0o7777;
    if mode & 0o077 != 0 {
        bail!(
            "{}: mode {mode:o} lets group or others read the key: chmod 600 it",
            path.display()
        );
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    Signing::parse_hex_key(&text)
        .with_context(|| format!("{}: expected 64 hex digits (a 32-byte key)", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use coflyers_wire::fleet::FleetFile;

    fn args(extra: impl FnOnce(&mut Px4BridgeArgs)) -> Px4BridgeArgs {
        let mut a = Px4BridgeArgs {
            host: None,
            base_port: None,
            sysid_base: None,
            coflyers_grid: false,
            takeoff_height_m: None,
            signing_key_file: None,
        };
        extra(&mut a);
        a
    }

    fn configs(options: &str, a: &Px4BridgeArgs) -> Result<Vec<VehicleConfig>> {
        let text = format!(
            "[[fleet]]\nname = \"p\"\nbridge = \"px4\"\nlink = \"iceoryx2\"\ndrones = \"5-7\"\n[fleet.bridge_options]\n{options}"
        );
        let file = FleetFile::from_str(&text, std::path::Path::new("px4.toml"))?;
        let entry = &file.fleets[0];
        vehicle_configs(
            entry,
            a,
            &Px4Options::from_entry(entry)?,
            std::path::Path::new("/nonexistent"),
        )
    }

    #[test]
    fn defaults_are_the_sitl_numbering() {
        let c = configs("", &args(|_| {})).unwrap();
        let got: Vec<_> = c
            .iter()
            .map(|c| (c.drone, c.address.as_str(), c.target_system))
            .collect();
        assert_eq!(
            got,
            [
                (5, "udpin:127.0.0.1:14540", 1),
                (6, "udpin:127.0.0.1:14541", 2),
                (7, "udpin:127.0.0.1:14542", 3)
            ]
        );
        assert!(c.iter().all(|c| c.spawn == SpawnOffset::default()));
    }

    #[test]
    fn the_file_sets_vehicles_and_the_command_line_wins() {
        let file = "host = \"127.0.0.2\"\nbase_port = 15000\nsysid_base = 20\ntakeoff_height_m = 1.5\n\
                    spawn_grid = { columns = 2, spacing_m = 3.0, origin_m = [0, 0, 0] }\n\
                    [[fleet.bridge_options.vehicle]]\n\
                    [[fleet.bridge_options.vehicle]]\nport = 16000\nsysid = 40\nspawn_enu_m = [9.0, 9.0, 0.0]\n\
                    [[fleet.bridge_options.vehicle]]\naddress = \"127.0.0.3\"\n";
        let c = configs(file, &args(|_| {})).unwrap();
        assert_eq!(c[0].address, "udpin:127.0.0.2:15000");
        assert_eq!(c[0].target_system, 20);
        assert_eq!(
            (c[1].address.as_str(), c[1].target_system),
            ("udpin:127.0.0.2:16000", 40)
        );
        assert_eq!(c[2].address, "udpin:127.0.0.3:15002");
        assert_eq!(c[1].spawn.offset_m, [9.0, 9.0, 0.0]);
        assert_eq!(c[2].spawn.offset_m, [0.0, 3.0, 0.0]);
        assert_eq!(c[0].takeoff_height_m, 1.5);
        // Command-line flags override the file, per-vehicle values included.
        let c = configs(
            file,
            &args(|a| {
                a.base_port = Some(14600);
                a.sysid_base = Some(2);
                a.coflyers_grid = true;
                a.takeoff_height_m = Some(3.0);
            }),
        )
        .unwrap();
        assert_eq!(c[1].address, "udpin:127.0.0.2:14601");
        assert_eq!(c[1].target_system, 3);
        assert_eq!(c[1].spawn, SpawnGrid::COFLYERS.offset(1));
        assert_eq!(c[2].takeoff_height_m, 3.0);
    }

    #[test]
    fn the_signing_key_file_is_read_relative_to_the_fleet_file_and_must_be_private() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("px4.key");
        std::fs::write(&path, format!("{}\n", "a5".repeat(32))).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let text = "[[fleet]]\nname = \"p\"\nbridge = \"px4\"\nlink = \"iceoryx2\"\ndrones = \"5-6\"\n[fleet.bridge_options]\nsigning_key_file = \"px4.key\"\n";
        let file = FleetFile::from_str(text, &dir.path().join("px4.toml")).unwrap();
        let entry = &file.fleets[0];
        let o = Px4Options::from_entry(entry).unwrap();
        let e = vehicle_configs(entry, &args(|_| {}), &o, &file.base_dir()).unwrap_err();
        let e = format!("{e:#}");
        assert!(e.contains("px4.key") && e.contains("chmod 600"), "{e}");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        let c = vehicle_configs(entry, &args(|_| {}), &o, &file.base_dir()).unwrap();
        let s = c[1].signing.as_ref().expect("signing");
        assert_eq!((s.key, s.link_id, s.allow_unsigned), ([0xa5; 32], 1, false));
        assert!(!format!("{s:?}").contains("a5"), "the key leaks into Debug");
        std::fs::write(&path, "abc").unwrap();
        let e = format!(
            "{:#}",
            vehicle_configs(entry, &args(|_| {}), &o, &file.base_dir()).unwrap_err()
        );
        assert!(e.contains("64 hex digits"), "{e}");
    }

    #[test]
    fn collisions_are_errors_naming_the_drones() {
        let e = configs(
            "[[fleet.bridge_options.vehicle]]\nport = 14541\n[[fleet.bridge_options.vehicle]]\n[[fleet.bridge_options.vehicle]]\n",
            &args(|_| {}),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("drones 5 and 6 both listen on `udpin:127.0.0.1:14541`"),
            "{e}"
        );
        let e = configs("sysid_base = 254\n", &args(|_| {}))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fleet `p`") && e.contains("overflows 255"),
            "{e}"
        );
    }
}
