//! `[fleet.bridge_options]` of a sim fleet.

use std::path::Path;

use coflyers_bridge_sim::BridgeOptions;
use coflyers_wire::fleet::FleetFile;

fn options(extra: &str) -> Result<BridgeOptions, String> {
    let text = format!(
        "[[fleet]]\nname = \"v\"\nbridge = \"sim\"\nlink = \"iceoryx2\"\ndrones = \"0-2\"\n[fleet.bridge_options]\n{extra}"
    );
    let file = FleetFile::from_str(&text, Path::new("lab/f.toml")).unwrap();
    BridgeOptions::from_entry(&file.fleets[0], &file.base_dir()).map_err(|e| e.to_string())
}

#[test]
fn every_option() {
    let o = options(
        "scenario = \"s.toml\"\nset = [\"seed=3\", \"motion_model_type=point_mass\"]\nrate_hz = 50\nairborne = true\nsilence_hover_s = 0.25\nsilence_land_s = 2\nbattery_flight_s = 600\n",
    )
    .unwrap();
    assert_eq!(o.scenario.as_deref(), Some(Path::new("lab/s.toml")));
    assert_eq!(o.set, ["seed=3", "motion_model_type=point_mass"]);
    assert_eq!(o.airborne, Some(true));
    assert_eq!(o.battery_flight_s, Some(600.0));
    assert_eq!(options("").unwrap(), BridgeOptions::default());
}

#[test]
fn bad_options_name_the_place() {
    for (extra, needle) in [
        (
            "rate = 3\n",
            "lab/f.toml:7: fleet[0].bridge_options.rate (fleet `v`): unknown bridge option",
        ),
        (
            "battery_flight_s = \"fast\"\n",
            "lab/f.toml:7: fleet[0].bridge_options.battery_flight_s (fleet `v`): expected a number",
        ),
        (
            "battery_flight_s = -1\n",
            "bridge_options.battery_flight_s (fleet `v`): must be greater than 0, found -1",
        ),
        (
            "airborne = 1\n",
            "bridge_options.airborne (fleet `v`): expected true or false",
        ),
        (
            "scenario = 3\n",
            "bridge_options.scenario (fleet `v`): expected a path string",
        ),
        (
            "set = [1]\n",
            "bridge_options.set (fleet `v`): expected an array",
        ),
    ] {
        let e = options(extra).unwrap_err();
        assert!(e.contains(needle), "{extra}: {e}");
    }
}
