//! `[fleet.bridge_options]` of a `tello` fleet: every key read, flags override, unknown keys
//! and bad values are errors naming file, line, fleet and key.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use clap::Parser;
use coflyers_bridge_runtime::BridgeArgs;
use coflyers_bridge_tello::resolve::{TelloBridgeArgs, resolve};
use coflyers_mocap::{Connection, UpAxis};
use coflyers_wire::fleet::FleetFile;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: BridgeArgs<TelloBridgeArgs>,
}

fn load(dir: &std::path::Path, options: &str) -> (FleetFile, std::path::PathBuf) {
    let path = dir.join("fleet.toml");
    std::fs::write(
        &path,
        format!(
            "[[fleet]]\nname = \"t\"\nbridge = \"tello\"\nlink = \"iceoryx2\"\ndrones = \"4-5\"\n\
             [fleet.bridge_options]\n{options}"
        ),
    )
    .unwrap();
    (FleetFile::load(&path).unwrap(), path)
}

fn args(path: &std::path::Path, extra: &[&str]) -> TelloBridgeArgs {
    let mut v = vec!["x", path.to_str().unwrap(), "--fleet", "t"];
    v.extend_from_slice(extra);
    Cli::parse_from(v).args.device
}

#[test]
fn every_option_is_read_and_flags_override() {
    let dir = tempfile::tempdir().unwrap();
    let gains: String = (0..40).map(|i| format!("{}.5 // {i}\n", i + 1)).collect();
    std::fs::write(dir.path().join("gains.txt"), gains).unwrap();
    let (file, path) = load(
        dir.path(),
        "tello_ips = [\"192.168.200.2\", \"192.168.200.9\"]\nlocal_ip = \"192.168.200.15\"\n\
         state_port = 9890\ntello_port = 9889\nrc_rate_hz = 30\n\
         gains_file = \"gains.txt\"\ntakeoff_height_m = 0.9\n\
         mocap_hover_s = 0.3\nmocap_land_s = 1.5\ntello_lost_s = 2\n\
         battery_land_pct = 15\nreply_timeout_s = 0.7\nmotion_timeout_s = 12\nattempts = 4\n\
         [fleet.bridge_options.mocap]\nkind = \"natnet\"\nserver = \"192.168.200.1\"\n\
         local = \"192.168.200.15\"\nconnection = \"unicast\"\ndata_port = 1600\n\
         command_port = 1601\nup_axis = \"z\"\nbody_ids = [11, 12]\n",
    );
    let entry = file.fleet("t").unwrap();
    let r = resolve(&args(&path, &[]), entry, &file.base_dir(), 100.0).unwrap();
    assert_eq!(
        r.local,
        SocketAddr::new(IpAddr::V4(Ipv4Addr::new(192, 168, 200, 15)), 9890)
    );
    let d = &r.drones[1];
    assert_eq!(d.drone, 5);
    assert_eq!(d.tello_addr, "192.168.200.9:9889".parse().unwrap());
    assert_eq!(d.timing.rc_rate_hz, 30.0);
    assert_eq!(d.timing.attempts, 4);
    assert_eq!(d.timing.reply_timeout_s, 0.7);
    assert_eq!(d.timing.motion_timeout_s, 12.0);
    assert_eq!(d.gains.delta_t_s, 1.5);
    assert_eq!(d.gains.thrust_max_rc, 40.5);
    assert_eq!(d.takeoff_height_m, 0.9);
    assert_eq!(
        (d.mocap_hover_s, d.mocap_land_s, d.tello_lost_s),
        (0.3, 1.5, 2.0)
    );
    assert_eq!(d.battery_land_pct, 15.0);
    let m = r.natnet.unwrap();
    assert_eq!(m.connection, Connection::Unicast);
    assert_eq!((m.data_port, m.command_port), (1600, 1601));
    assert_eq!(m.up_axis, UpAxis::Z);
    assert_eq!(m.body_map, vec![(11, 4), (12, 5)]);
    // Flags win.
    let a = args(
        &path,
        &[
            "--tello-ip",
            "10.0.0.2",
            "--tello-ip",
            "10.0.0.3",
            "--state-port",
            "8890",
            "--mocap-data-port",
            "1511",
        ],
    );
    let r = resolve(&a, entry, &file.base_dir(), 100.0).unwrap();
    assert_eq!(r.drones[0].tello_addr, "10.0.0.2:9889".parse().unwrap());
    assert_eq!(r.local.port(), 8890);
    assert_eq!(r.natnet.unwrap().data_port, 1511);
}

#[test]
fn defaults_are_the_original_ports_multicast_y_up_and_shipped_gains() {
    let dir = tempfile::tempdir().unwrap();
    let (file, path) = load(
        dir.path(),
        "tello_ips = [\"192.168.200.2\", \"192.168.200.9\"]\n[fleet.bridge_options.mocap]\nserver = \"192.168.200.1\"\n",
    );
    let r = resolve(
        &args(&path, &[]),
        file.fleet("t").unwrap(),
        &file.base_dir(),
        100.0,
    )
    .unwrap();
    assert_eq!(r.local.port(), 8890);
    assert_eq!(r.drones[0].tello_addr.port(), 8889);
    assert_eq!(
        r.drones[0].gains,
        coflyers_bridge_tello::gains::Gains::default()
    );
    let m = r.natnet.unwrap();
    assert!(matches!(m.connection, Connection::Multicast { .. }));
    assert_eq!(m.up_axis, UpAxis::Y);
    assert_eq!(m.body_map, vec![(0, 4), (1, 5)]);
}

#[test]
fn unknown_keys_and_bad_values_name_file_line_fleet_and_key() {
    let dir = tempfile::tempdir().unwrap();
    for (opts, key) in [
        (
            "tello_ips = [\"10.0.0.2\", \"10.0.0.3\"]\nsilence_hove_s = 1\n",
            "bridge_options.silence_hove_s",
        ),
        (
            "tello_ips = [\"10.0.0.2\", \"10.0.0.3\"]\nstate_port = 70000\n",
            "bridge_options.state_port",
        ),
        (
            "tello_ips = [\"10.0.0.2\", \"nope\"]\n",
            "bridge_options.tello_ips",
        ),
        (
            "tello_ips = [\"10.0.0.2\", \"10.0.0.3\"]\n[fleet.bridge_options.mocap]\nupaxis = \"z\"\n",
            "bridge_options.mocap.upaxis",
        ),
        (
            "tello_ips = [\"10.0.0.2\", \"10.0.0.3\"]\n[fleet.bridge_options.mocap]\nconnection = \"broadcast\"\n",
            "bridge_options.mocap.connection",
        ),
    ] {
        let (file, path) = load(dir.path(), opts);
        let e = resolve(
            &args(&path, &[]),
            file.fleet("t").unwrap(),
            &file.base_dir(),
            100.0,
        )
        .unwrap_err();
        let e = format!("{e:#}");
        assert!(e.contains("fleet.toml:"), "{e}");
        assert!(e.contains(&format!("fleet[0].{key}")), "{e}");
        assert!(e.contains("fleet `t`"), "{e}");
    }
    // One IP for two drones.
    let (file, path) = load(
        dir.path(),
        "tello_ips = [\"10.0.0.2\"]\n[fleet.bridge_options.mocap]\nkind = \"none\"\n",
    );
    let e = resolve(
        &args(&path, &[]),
        file.fleet("t").unwrap(),
        &file.base_dir(),
        100.0,
    )
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("1 Tello IPs for 2 drones"),
        "{e:#}"
    );
}

#[test]
fn the_shipped_tello_fleet_files_resolve() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for (name, tellos) in [("fleet_tello4.toml", 4), ("fleet_mixed.toml", 2)] {
        let path = configs.join(name);
        let file = FleetFile::load(&path).unwrap();
        let entry = file.fleet("tello").unwrap();
        let args = Cli::parse_from(["x", path.to_str().unwrap(), "--fleet", "tello"]).args;
        let r = resolve(&args.device, entry, &file.base_dir(), 100.0)
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert_eq!(r.drones.len(), tellos, "{name}");
        assert_eq!(r.local.port(), 8890, "{name}");
        let natnet = r.natnet.unwrap_or_else(|| panic!("{name}: no mocap"));
        assert_eq!(natnet.up_axis, UpAxis::Y, "{name}");
        assert!(
            matches!(natnet.connection, Connection::Multicast { .. }),
            "{name}"
        );
        assert_eq!(r.drones[1].tello_addr.ip().to_string(), "192.168.200.9");
    }
}
