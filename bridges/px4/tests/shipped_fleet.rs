//! The shipped PX4 fleet file (README: PX4 vehicles) resolves to the SITL numbering and the
//! Gazebo spawn grid it documents.

use clap::Parser;
use coflyers_bridge_px4::options::Px4Options;
use coflyers_bridge_px4::resolve::{Px4BridgeArgs, vehicle_configs};
use coflyers_bridge_runtime::BridgeArgs;
use coflyers_wire::fleet::FleetFile;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: BridgeArgs<Px4BridgeArgs>,
}

#[test]
fn fleet_px4_sitl4_gives_ports_14540_up_sysids_from_1_and_a_3_m_grid() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/fleet_px4_sitl4.toml");
    let file = FleetFile::load(&path).unwrap();
    let entry = file.require("px4").unwrap();
    let args = Cli::parse_from(["x", path.to_str().unwrap(), "--fleet", "px4"])
        .args
        .device;
    let options = Px4Options::from_entry(entry).unwrap();
    let v = vehicle_configs(entry, &args, &options, &file.base_dir()).unwrap();
    assert_eq!(v.len(), 4);
    let expected_spawn = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [3.0, 3.0]];
    for (k, c) in v.iter().enumerate() {
        assert_eq!(c.drone, k as u32);
        assert_eq!(c.address, format!("udpin:127.0.0.1:{}", 14540 + k));
        assert_eq!(c.target_system, 1 + k as u8);
        assert_eq!(c.takeoff_height_m, 2.0);
        let s = c.spawn.offset_m;
        assert_eq!([s[0], s[1]], expected_spawn[k], "vehicle {k}");
    }
}
