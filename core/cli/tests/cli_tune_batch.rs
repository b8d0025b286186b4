//! `coflyers tune`, `coflyers batch` and `coflyers batch merge` end to end on a cheap scenario
//! (4 quadcopters, a few seconds): overlay round trip, thread-count independence, shards,
//! resume, and bad files that fail naming the place.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn coflyers(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coflyers"))
        .current_dir(format!("{}/../..", env!("CARGO_MANIFEST_DIR")))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails(out: Output) -> String {
    assert!(
        !out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn only_dir(out: &Path) -> PathBuf {
    let dirs: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.into_iter().next().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/vasarhelyi.toml");

fn tune_file(dir: &Path, generations: usize, params: &str) -> PathBuf {
    let p = dir.join("tune.toml");
    let text = format!(
        "scenario = \"{SCENARIO}\"\nrepeats = 2\nseed = 9\npopulation = 4\nmax_generations = {generations}\n\
         set = {{ time_max = 3, number = 4 }}\n{params}"
    );
    std::fs::write(&p, text).unwrap();
    p
}

const TWO_PARAMS: &str = "[[parameters]]\nname = \"swarm.vasarhelyi.v_flock\"\nlower = 0.05\nupper = 0.5\n\
    [[parameters]]\nname = \"swarm.vasarhelyi.r_rep_0\"\nlower = 0.2\nupper = 2.0\n";

#[test]
fn tune_writes_an_overlay_that_sim_reproduces_and_resumes_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tune_file(tmp.path(), 4, TWO_PARAMS);
    let (full, part) = (tmp.path().join("full"), tmp.path().join("part"));
    ok(coflyers(&[
        "tune",
        s(&file),
        "-q",
        "--threads",
        "2",
        "--out",
        s(&full),
    ]));
    let stdout = ok(coflyers(&[
        "tune",
        s(&file),
        "-q",
        "--threads",
        "1",
        "--stop-after",
        "2",
        "--out",
        s(&part),
    ]));
    assert!(stdout.contains("continue with --resume"), "{stdout}");
    let part_dir = only_dir(&part);
    assert_eq!(
        std::fs::read_to_string(part_dir.join("history.csv"))
            .unwrap()
            .lines()
            .count(),
        1 + 2 * 4
    );
    ok(coflyers(&[
        "tune",
        s(&file),
        "-q",
        "--resume",
        s(&part_dir),
    ]));
    let full_dir = only_dir(&full);
    for f in ["history.csv", "overlay.toml", "checkpoint.json"] {
        let a = std::fs::read(full_dir.join(f)).unwrap();
        assert_eq!(a, std::fs::read(part_dir.join(f)).unwrap(), "{f}");
    }
    assert!(full_dir.join("convergence.png").is_file());
    assert!(part_dir.join("convergence.png").is_file());

    // The best candidate's first repeat ran with seed 0: `sim --overlay` flies it again.
    let history = std::fs::read_to_string(full_dir.join("history.csv")).unwrap();
    let best_line = history
        .lines()
        .skip(1)
        .min_by(|a, b| {
            let stat = |l: &str| l.split(',').nth(7).unwrap().parse::<f64>().unwrap();
            stat(a).total_cmp(&stat(b))
        })
        .unwrap();
    let fitness_0: f64 = best_line.split(',').nth(5).unwrap().parse().unwrap();
    let sim_out = tmp.path().join("sim");
    let stdout = ok(coflyers(&[
        "sim",
        SCENARIO,
        "-q",
        "--overlay",
        s(&full_dir.join("overlay.toml")),
        "--set",
        "time_max=3",
        "--set",
        "number=4",
        "--seed",
        "0",
        "--out",
        s(&sim_out),
    ]));
    let f: f64 = stdout
        .lines()
        .next()
        .unwrap()
        .trim_start_matches("fitness F = ")
        .parse()
        .unwrap();
    assert!(
        (f - fitness_0).abs() < 5e-7,
        "sim {f} vs tune {fitness_0}\n{best_line}"
    );
}

fn batch_file(dir: &Path, axes: &str) -> PathBuf {
    let p = dir.join("batch.toml");
    let text = format!(
        "scenario = \"{SCENARIO}\"\nrepeats = 2\nset = {{ time_max = 2, number = 4 }}\n{axes}"
    );
    std::fs::write(&p, text).unwrap();
    p
}

const AXES: &str = "[[axes]]\nname = \"noise.velocity_noise\"\nlinspace = [0, 0.4, 3]\n\
    [[axes]]\nname = \"sample_time_control_upper\"\nvalues = [0.05, 0.1]\n";

#[test]
fn batch_is_thread_count_independent_and_shards_merge_back() {
    let tmp = tempfile::tempdir().unwrap();
    let file = batch_file(tmp.path(), AXES);
    let d = |n: &str| tmp.path().join(n);
    ok(coflyers(&[
        "batch",
        s(&file),
        "-q",
        "--threads",
        "1",
        "--dir",
        s(&d("t1")),
    ]));
    ok(coflyers(&[
        "batch",
        s(&file),
        "-q",
        "--threads",
        "2",
        "--dir",
        s(&d("t2")),
    ]));
    let t1 = std::fs::read_to_string(d("t1").join("results.csv")).unwrap();
    assert_eq!(
        t1,
        std::fs::read_to_string(d("t2").join("results.csv")).unwrap()
    );
    assert_eq!(t1.lines().count(), 1 + 12);
    assert!(
        t1.starts_with(
            "run,point,repeat,seed,noise.velocity_noise,sample_time_control_upper,fitness,phi_corr"
        ),
        "{t1}"
    );
    assert!(d("t1").join("heatmap.png").is_file());
    assert!(d("t1").join("timings.csv").is_file());

    let mut shards = Vec::new();
    for k in 1..=3 {
        let dir = d(&format!("shard{k}"));
        ok(coflyers(&[
            "batch",
            s(&file),
            "-q",
            "--shard",
            &format!("{k}/3"),
            "--dir",
            s(&dir),
        ]));
        shards.push(dir.join("results.csv"));
    }
    let merged = d("merged.csv");
    let mut args = vec!["batch", "merge", s(&merged)];
    args.extend(shards.iter().map(|p| s(p)));
    args.extend(["--config", s(&file)]);
    ok(coflyers(&args));
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), t1);
    assert!(d("heatmap.png").is_file());
    let e = fails(coflyers(&[
        "batch",
        "merge",
        s(&merged),
        s(&shards[0]),
        s(&shards[2]),
        "--config",
        s(&file),
    ]));
    assert!(e.contains("4 of 12 runs missing: 1, 4, 7, 10"), "{e}");
}

#[test]
fn bad_tune_and_batch_files_name_the_place() {
    let tmp = tempfile::tempdir().unwrap();
    let unknown = TWO_PARAMS.replace("r_rep_0", "r_rep_zero");
    let file = tune_file(tmp.path(), 2, &unknown);
    let e = fails(coflyers(&[
        "tune",
        s(&file),
        "-q",
        "--out",
        s(&tmp.path().join("o")),
    ]));
    assert!(
        e.contains("tune.toml:12: parameters[1].name (swarm.vasarhelyi.r_rep_zero): "),
        "{e}"
    );
    assert!(e.contains("has no parameter `r_rep_zero`"), "{e}");

    let outside = TWO_PARAMS.replace("upper = 0.5", "upper = 200");
    let file = tune_file(tmp.path(), 2, &outside);
    let e = fails(coflyers(&[
        "tune",
        s(&file),
        "-q",
        "--out",
        s(&tmp.path().join("o")),
    ]));
    assert!(e.contains("tune.toml:10: parameters[0].upper: "), "{e}");
    assert!(e.contains("outside the declared range [0, 100]"), "{e}");

    let scenario_key = TWO_PARAMS.replace("swarm.vasarhelyi.v_flock", "noise.velocity_nois");
    let file = tune_file(tmp.path(), 2, &scenario_key);
    let e = fails(coflyers(&[
        "tune",
        s(&file),
        "-q",
        "--out",
        s(&tmp.path().join("o")),
    ]));
    assert!(
        e.contains("tune.toml:8: parameters[0].name (noise.velocity_nois): "),
        "{e}"
    );

    let file = batch_file(
        tmp.path(),
        &AXES.replace("values = [0.05, 0.1]", "values = []"),
    );
    let e = fails(coflyers(&[
        "batch",
        s(&file),
        "-q",
        "--dir",
        s(&tmp.path().join("b")),
    ]));
    assert!(e.contains("batch.toml:9: axes[1].values: no values"), "{e}");
    let file = batch_file(
        tmp.path(),
        &AXES
            .replace("sample_time_control_upper", "swarm.vasarhelyi.dim")
            .replace("[0.05, 0.1]", "[2, 4]"),
    );
    let e = fails(coflyers(&[
        "batch",
        s(&file),
        "-q",
        "--dir",
        s(&tmp.path().join("b")),
    ]));
    assert!(
        e.contains("batch.toml:8: axes[1].name (swarm.vasarhelyi.dim): "),
        "{e}"
    );
    assert!(e.contains("must be 2 or 3, found 4"), "{e}");
    assert!(
        !tmp.path().join("b").exists(),
        "no output directory for an invalid file"
    );
}
