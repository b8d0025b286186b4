//! `coflyers new-plugin` makes a crate that builds on its own, loads as a plugin and flies.

use std::process::Command;

#[test]
fn a_generated_plugin_builds_loads_and_flies() {
    let root = format!("{}/../..", env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("my_flock");
    let o = Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .arg("new-plugin")
        .arg("my_flock")
        .arg("--dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("Cargo.toml").exists() && dir.join("src/lib.rs").exists());
    // A second time refuses to overwrite.
    let again = Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .arg("new-plugin")
        .arg("my_flock")
        .arg("--dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!again.status.success());

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let build = Command::new(cargo)
        .args(["build", "--release", "--offline", "--quiet"])
        .current_dir(&dir)
        .env("CARGO_TARGET_DIR", tmp.path().join("target"))
        .output()
        .unwrap();
    assert!(
        build.status.success(),
        "{}",
        String::from_utf8_lossy(&build.stderr)
    );
    let so = tmp.path().join("target/release").join(format!(
        "{}my_flock{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    let lib = coflyers_host::LoadedLibrary::load(&so).unwrap();
    assert_eq!(coflyers_abi::host::plugin_name(lib.vtable()), "my_flock");
    assert_eq!(coflyers_abi::host::plugin_params(lib.vtable()).len(), 2);

    let out = tmp.path().join("runs");
    let o = Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(&root)
        .args([
            "sim",
            "configs/vasarhelyi.toml",
            "--quiet",
            "--set",
            "time_max=2",
            "--set",
            "number=4",
        ])
        .args(["--set", "swarm.my_flock.v_flock=0.3", "--plugin"])
        .arg(&so)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = std::fs::read_dir(&out)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["extra"]["plugin"], "my_flock");
    assert_eq!(summary["extra"]["plugin_dynamic"], true);
}
