//! The `coflyers sim` command end to end: a shortened default flight writes every output, and
//! bad input fails with a message naming the place.

use std::path::{Path, PathBuf};
use std::process::Command;

fn coflyers() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_coflyers"));
    c.current_dir(format!("{}/../..", env!("CARGO_MANIFEST_DIR")));
    c
}

fn only_run_dir(out: &Path) -> PathBuf {
    let dirs: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.into_iter().next().unwrap()
}

#[test]
fn sim_writes_a_complete_run_directory() {
    let out = tempfile::tempdir().unwrap();
    let status = coflyers()
        .args([
            "sim",
            "configs/vasarhelyi.toml",
            "--quiet",
            "--set",
            "time_max=4",
            "--set",
            "number=16",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("fitness F ="), "{stdout}");
    let dir = only_run_dir(out.path());
    assert!(
        dir.file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("vasarhelyi-")
    );
    for f in [
        "scenario.toml",
        "metrics.csv",
        "summary.json",
        "trajectory.csv",
        "trajectory.mcap",
        "top_view.png",
        "metrics.png",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(meta.len() > 0, "{f} is empty");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["n_agents"], 16);
    assert_eq!(summary["motion_steps"], 1600);
    assert!(summary["fitness"].as_f64().unwrap().is_finite());
    // 4 s at 0.1 s upper period: t = 0 plus 40 ticks.
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 1 + 41);
    // The resolved config reloads and reproduces the override.
    let resolved = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    assert!(resolved.contains("number = 16"), "{resolved}");
}

#[test]
fn bad_scenarios_name_the_place() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(format!(
        "{}/../../configs/vasarhelyi.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        text.replacen("number = 64", "number = 64\nnumbr = 3", 1),
    )
    .unwrap();
    let o = coflyers()
        .arg("sim")
        .arg(&bad)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml") && err.contains("numbr"), "{err}");

    let o = coflyers()
        .args([
            "sim",
            "configs/vasarhelyi.toml",
            "--quiet",
            "--set",
            "swarm.vasarhelyi.v_flok=0.3",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("v_flok"), "{err}");

    let o = coflyers()
        .args([
            "sim",
            "configs/vasarhelyi.toml",
            "--quiet",
            "--set",
            "swarm.vasarhelyi.v_flock=-1",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("swarm.vasarhelyi.v_flock") && err.contains("outside"),
        "{err}"
    );
}

#[test]
fn an_interrupted_run_keeps_its_partial_results() {
    use std::io::{BufRead, BufReader};
    let out = tempfile::tempdir().unwrap();
    let mut child = coflyers()
        .args([
            "sim",
            "configs/vasarhelyi.toml",
            "--quiet",
            "--set",
            "time_max=100000",
            "--set",
            "number=8",
            "--out",
        ])
        .arg(out.path())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    assert!(line.starts_with("flying 8 drones"), "{line}");
    // The handler is installed before that line is printed.
    // SAFETY: plain kill(2) on our own child.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "an interrupted run must not report success"
    );
    assert!(rest.contains("interrupted at t ="), "{rest}");
    let dir = only_run_dir(out.path());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["extra"]["completed"], false);
    assert!(
        summary["extra"]["error"]
            .as_str()
            .unwrap()
            .contains("interrupted")
    );
    assert!(summary["motion_steps"].as_u64().unwrap() < 40_000_000);
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(
        metrics.lines().count() >= 2,
        "the t = 0 evaluation at least"
    );
}

#[test]
fn an_unusable_out_fails_before_the_flight() {
    // `--out` naming a regular file: it used to be found only after the whole run.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, "x").unwrap();
    let o = coflyers()
        .args(["sim", "configs/vasarhelyi.toml", "--quiet", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("flying"), "the flight started: {err}");
    assert!(
        err.contains("creating a run directory under") && err.contains("not-a-dir"),
        "{err}"
    );
}

#[test]
fn hostile_values_fail_with_the_key_and_no_run() {
    for (set, want) in [
        (
            "time_max=0.001",
            "time_max: 0.001 s is shorter than one motion step",
        ),
        (
            "sample_time_motion=1e-300",
            "motion steps, above the limit of 5e7",
        ),
        ("time_max=1e300", "motion steps, above the limit of 5e7"),
        (
            "number=1000000000",
            "number: 1000000000 agents, above the limit of 100000",
        ),
        ("number=9223372036854775807", "above the limit of 100000"),
        (
            "motion.quadcopter.mass=-1",
            "motion.quadcopter.mass: must be greater than 0",
        ),
        (
            "sample_time_control_upper=0.101",
            "is not a whole number of motion steps",
        ),
    ] {
        let out = tempfile::tempdir().unwrap();
        let o = coflyers()
            .args([
                "sim",
                "configs/vasarhelyi.toml",
                "--quiet",
                "--set",
                set,
                "--out",
            ])
            .arg(out.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{set}: {err}");
        assert!(
            err.contains(want) && !err.contains("flying"),
            "{set}: {err}"
        );
        assert!(
            std::fs::read_dir(out.path()).unwrap().next().is_none(),
            "{set}: no run directory for a refused scenario"
        );
    }
}

#[test]
fn ctrl_c_stops_a_long_run_within_a_few_steps() {
    // 5e7 motion steps of 2000 drones: the stop request used to be read every 1/1000 of the run
    // (50 000 steps, minutes here); now every 1024 steps whatever the length.
    use std::io::{BufRead, BufReader};
    let out = tempfile::tempdir().unwrap();
    let mut child = coflyers()
        .args(["sim", "configs/vasarhelyi.toml", "--quiet"])
        .args(["--set", "time_max=125000", "--set", "number=2000"])
        .args(["--set", "time_interval_save=100", "--out"])
        .arg(out.path())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    assert!(line.contains("(50000000 motion steps)"), "{line}");
    // SAFETY: plain kill(2) on our own child.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    assert!(!child.wait().unwrap().success());
    let dir = only_run_dir(out.path());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let steps = summary["motion_steps"].as_u64().unwrap();
    assert!(steps < 50_000, "stopped only after {steps} steps");
}
