//! `[fleet.bridge_options]` of a crazyflie fleet: the shipped fleet file resolves, every bad
//! value is an error naming file, line, fleet and key.

use std::path::Path;

use coflyers_bridge_crazyflie::options::CrazyflieOptions;
use coflyers_mocap::{Connection, UpAxis};
use coflyers_wire::fleet::{BridgeKind, FleetFile};

const PROGRAM: &str = "coflyers-bridge-crazyflie";

fn parse(opts: &str, mocap: &str) -> Result<CrazyflieOptions, String> {
    let text = format!(
        "[[fleet]]\nname = \"cf\"\nbridge = \"crazyflie\"\nlink = \"iceoryx2\"\ndrones = \"0-1\"\n\
         [fleet.bridge_options]\n{opts}\n[fleet.bridge_options.mocap]\n{mocap}\n"
    );
    let file = FleetFile::from_str(&text, Path::new("f.toml")).map_err(|e| e.to_string())?;
    CrazyflieOptions::from_entry(&file.fleets[0], Path::new("/base"), &[], PROGRAM)
        .map_err(|e| format!("{e:#}"))
}

const URIS: &str = "uris = [\"udp://127.0.0.1:19850\", \"radio://0/80/2M/E7E7E7E702\"]";

#[test]
fn the_shipped_fleet_file_resolves() {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/fleet_crazyflie4.toml"
    ));
    let file = FleetFile::load(path).unwrap();
    let entry = file.require("cf").unwrap();
    assert_eq!(entry.bridge, BridgeKind::Crazyflie);
    let o = CrazyflieOptions::from_entry(entry, &file.base_dir(), &[], PROGRAM).unwrap();
    assert_eq!(o.uris.len(), 4);
    assert_eq!(
        (o.estimator, o.controller, o.extpos_std_m),
        (Some(2), Some(1), Some(0.005))
    );
    let n = o.natnet.expect("natnet");
    assert_eq!(n.body_map, vec![(1, 0), (2, 1), (3, 2), (4, 3)]);
    assert_eq!(
        (n.up_axis, n.connection),
        (
            UpAxis::Y,
            Connection::Multicast {
                group: "239.255.42.99".parse().unwrap()
            }
        )
    );
}

#[test]
fn defaults_and_choices() {
    let o = parse(
        &format!("{URIS}\nestimator = \"keep\"\ncontroller = \"mellinger\"\ntoc_cache = \"c\""),
        "kind = \"none\"",
    )
    .unwrap();
    assert_eq!((o.estimator, o.controller), (None, Some(2)));
    assert_eq!(o.toc_cache.as_deref(), Some(Path::new("/base/c")));
    assert!(o.natnet.is_none());
    assert_eq!(
        (o.state_rate_hz, o.mocap_land_s, o.battery_land_v),
        (50.0, 0.5, 3.3)
    );
}

#[test]
fn bad_values_name_file_line_fleet_and_key() {
    let e = parse("uris = [\"udp://127.0.0.1:1\"]", "kind = \"none\"").unwrap_err();
    assert!(
        e.contains("f.toml") && e.contains("1 URIs for 2 drones"),
        "{e}"
    );
    let e = parse("uris = [\"udp://a:1\", \"tcp://b\"]", "kind = \"none\"").unwrap_err();
    assert!(
        e.contains("f.toml:7")
            && e.contains("uris[1]")
            && e.contains("fleet `cf`")
            && e.contains("tcp://b"),
        "{e}"
    );
    let e = parse(&format!("{URIS}\nestimator = \"ekf\""), "kind = \"none\"").unwrap_err();
    assert!(
        e.contains("f.toml:8") && e.contains("bridge_options.estimator"),
        "{e}"
    );
    let e = parse(&format!("{URIS}\nstate_rate_hz = 500"), "kind = \"none\"").unwrap_err();
    assert!(e.contains("f.toml:8") && e.contains("10..100"), "{e}");
    let e = parse(URIS, "kind = \"natnet\"").unwrap_err();
    assert!(e.contains("no mocap server"), "{e}");
    let e = parse(
        URIS,
        "kind = \"natnet\"\nserver = \"10.0.0.1\"\nbody_ids = [1]",
    )
    .unwrap_err();
    assert!(
        e.contains("bridge_options.mocap.body_ids") && e.contains("1 body ids for 2 drones"),
        "{e}"
    );
    let e = parse(URIS, "kind = \"none\"\nspeed = 3").unwrap_err();
    assert!(e.contains("mocap.speed") && e.contains("unknown"), "{e}");
}
