mod common;

use coflyers_lab::{LabError, RunSummary, RunTiming, summary};

fn timing() -> RunTiming {
    RunTiming {
        simulated_time_s: 40.0,
        motion_steps: 4000,
        upper_steps: 400,
        wall_time_s: 2.0,
    }
}

#[test]
fn new_derives_throughput_and_metric_map() {
    let s = RunSummary::new("flock", 7, 64, &common::averages(), timing());
    assert_eq!(s.scenario, "flock");
    assert_eq!(
        (s.seed, s.n_agents, s.motion_steps, s.upper_steps),
        (7, 64, 4000, 400)
    );
    assert_eq!(s.fitness, 0.125);
    assert_eq!(s.motion_steps_per_s, 2000.0);
    assert_eq!(s.drone_steps_per_s, 2000.0 * 64.0);
    assert_eq!(s.metrics.len(), 3);
    assert_eq!(s.metrics["phi_corr"], 0.7);
    let zero = RunSummary::new(
        "x",
        0,
        1,
        &common::averages(),
        RunTiming {
            wall_time_s: 0.0,
            ..timing()
        },
    );
    assert!(zero.motion_steps_per_s.is_nan() && zero.drone_steps_per_s.is_nan());
}

#[test]
fn json_has_every_field_and_round_trips() {
    let mut s = RunSummary::new("flock", 42, 3, &common::averages(), timing());
    s.extra.insert(
        "plugin".into(),
        serde_json::json!({ "name": "vasarhelyi", "version": "0.1.0" }),
    );
    s.extra
        .insert("note".into(), serde_json::json!("synthetic"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(summary::FILE_NAME);
    s.write(&path).unwrap();

    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(v["scenario"], "flock");
    assert_eq!(v["seed"], 42);
    assert_eq!(v["n_agents"], 3);
    assert_eq!(v["simulated_time_s"], 40.0);
    assert_eq!(v["motion_steps"], 4000);
    assert_eq!(v["upper_steps"], 400);
    assert_eq!(v["fitness"], 0.125);
    assert_eq!(v["metrics"]["phi_vel"], 1.1);
    assert_eq!(v["metrics"]["min_dist_m"], 3.0);
    assert_eq!(v["wall_time_s"], 2.0);
    assert_eq!(v["motion_steps_per_s"], 2000.0);
    assert_eq!(v["drone_steps_per_s"], 6000.0);
    assert_eq!(v["extra"]["plugin"]["name"], "vasarhelyi");
    assert_eq!(RunSummary::read(&path).unwrap(), s);
    assert_eq!(common::dir_entries(dir.path()), [summary::FILE_NAME]);
}

#[test]
fn non_finite_numbers_are_null_and_read_back_as_nan() {
    let mut averages = common::averages();
    averages.fitness = f64::NAN;
    averages.means[0].1 = f64::INFINITY;
    let s = RunSummary::new(
        "flock",
        1,
        3,
        &averages,
        RunTiming {
            wall_time_s: 0.0,
            ..timing()
        },
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(summary::FILE_NAME);
    s.write(&path).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert!(
        v["fitness"].is_null()
            && v["metrics"]["phi_vel"].is_null()
            && v["motion_steps_per_s"].is_null()
    );
    let back = RunSummary::read(&path).unwrap();
    assert!(
        back.fitness.is_nan()
            && back.metrics["phi_vel"].is_nan()
            && back.drone_steps_per_s.is_nan()
    );
    assert_eq!(back.metrics["phi_corr"], 0.7);
}

#[test]
fn failed_write_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir").join(summary::FILE_NAME);
    let s = RunSummary::new("flock", 1, 3, &common::averages(), timing());
    assert!(matches!(s.write(&missing), Err(LabError::Io { .. })));

    // A directory in the way of the rename: the write fails and nothing is left behind.
    let blocked = dir.path().join(summary::FILE_NAME);
    std::fs::create_dir(&blocked).unwrap();
    std::fs::write(blocked.join("keep"), b"x").unwrap();
    assert!(s.write(&blocked).is_err());
    assert_eq!(common::dir_entries(dir.path()), [summary::FILE_NAME]);
    assert!(blocked.join("keep").is_file());
}
