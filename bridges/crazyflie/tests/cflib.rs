//! The emulator checked by an independent client: cflib 0.1.34 from PyPI over its `udp://`
//! driver (tests/peers/cflib_check.py drives it and prints what it observes).

use std::collections::HashMap;
use std::process::Command;

use serde_json::Value;

use crate::common::emu::{Emulator, PEERS, vec3};

fn near(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn cflib_flies_the_emulator() {
    let py = coflyers_testkit::python::python_with("cflib", "cflib==0.1.34");
    let emu = Emulator::start(1, &[]);
    let cache = tempfile::tempdir().expect("tempdir");
    let control = format!("127.0.0.1:{}", emu_control_port(&emu));
    let out = Command::new(&py)
        .arg(format!("{PEERS}/cflib_check.py"))
        .args([
            "--uri",
            &format!("udp://{}", emu.cfs[0]),
            "--control",
            &control,
            "--cache",
        ])
        .arg(cache.path())
        .output()
        .expect("running cflib_check.py");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "cflib_check failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let checks: HashMap<String, Value> = text
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("JSON line"))
        .map(|v| (v["check"].as_str().expect("check").to_string(), v))
        .collect();
    let c = |name: &str| {
        checks
            .get(name)
            .unwrap_or_else(|| panic!("no {name} in\n{text}"))
    };

    let conn = c("connected");
    assert_eq!(conn["protocol"], 12);
    assert!(
        conn["log_toc"].as_u64().unwrap() >= 20 && conn["has_x"] == true,
        "{conn}"
    );
    assert!(conn["param_toc"].as_u64().unwrap() >= 8, "{conn}");
    // cflib's toccache wrote both TOCs, keyed by CRC
    assert_eq!(std::fs::read_dir(cache.path()).unwrap().count(), 2);

    let p = c("params");
    assert_eq!(
        (
            p["before"].as_str(),
            p["after"].as_str(),
            p["emu_estimator"].as_u64()
        ),
        (Some("1"), Some("2"), Some(2)),
        "{p}"
    );
    assert!(
        (p["std"].as_f64().unwrap() - 0.02).abs() < 1e-6
            && (p["emu_std"].as_f64().unwrap() - 0.02).abs() < 1e-6,
        "{p}"
    );
    assert!(
        p["ro_error"]
            .as_str()
            .is_some_and(|e| e.contains("read-only")),
        "{p}"
    );

    let s = c("supervisor");
    assert_eq!(
        (
            s["can_fly"].as_bool(),
            s["flying"].as_bool(),
            s["locked"].as_bool()
        ),
        (Some(true), Some(false), Some(false)),
        "{s}"
    );

    let e = c("extpos_ground");
    assert!(
        near(vec3(&e["est"]), vec3(&e["sent"]), 1e-4),
        "the estimate follows extpos: {e}"
    );

    let t = c("hl_takeoff");
    assert!(
        (vec3(&t["pos"])[2] - 0.5).abs() < 0.05 && t["flying"] == true,
        "{t}"
    );
    let g = c("hl_go_to");
    assert!(
        near(vec3(&g["pos"]), vec3(&g["target"]), 0.05) && g["flying_bit"] == true,
        "{g}"
    );
    assert!(
        near(vec3(&g["est"]), vec3(&g["target"]), 0.05),
        "SyncLogger state estimate: {g}"
    );
    let l = c("hl_land");
    assert!(
        l["motors"] == false && vec3(&l["pos"])[2] < 0.02 && l["planner"] == "idle",
        "{l}"
    );

    let ps = c("position_setpoint");
    assert!(
        near(vec3(&ps["pos"]), vec3(&ps["target"]), 0.05) && ps["last"] == "position",
        "{ps}"
    );
    let v = c("velocity_setpoint");
    let dx = vec3(&v["pos"])[0] - v["x0"].as_f64().unwrap();
    assert!(
        dx > 0.25 && (vec3(&v["vel"])[0] - 0.4).abs() < 0.05 && v["last"] == "velocity",
        "{v}"
    );
    let h = c("extpos_hold");
    let moved = vec3(&h["pos"])[0] - vec3(&h["hold"])[0];
    assert!(
        (moved + 0.2).abs() < 0.05,
        "a +0.2 m extpos moves the held drone -0.2 m: {h}"
    );
    let w = c("watchdog");
    let events: Vec<&str> = w["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        w["motors"] == false
            && events.ends_with(&["watchdog_level", "watchdog_shutdown", "motors_off"]),
        "{w}"
    );

    let f = c("full_state");
    assert!(
        (vec3(&f["pos"])[2] - 0.3).abs() < 0.05 && f["last"] == "full_state",
        "{f}"
    );
    let st = c("stop_setpoint");
    assert!(st["motors"] == false && vec3(&st["pos"])[2] < 0.01, "{st}");
    let em = c("emergency");
    assert!(
        em["locked"] == true && em["locked_bit"] == true && em["can_fly"] == false,
        "{em}"
    );
    let counts = &c("done")["emu_counts"];
    assert_eq!(
        (counts["malformed"].as_u64(), counts["unsupported"].as_u64()),
        (Some(0), Some(0)),
        "{counts}"
    );
}

fn emu_control_port(emu: &Emulator) -> u16 {
    emu.control_port()
}
