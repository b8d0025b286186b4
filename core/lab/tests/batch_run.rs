//! Batch sweeps with a synthetic evaluation: grid order, thread-count independence, shards
//! that merge into the unsharded table, merge errors, and BATCH-file errors naming the place.

use std::path::{Path, PathBuf};

use coflyers_lab::batch::results_csv::{write_results, write_timings};
use coflyers_lab::batch::{BatchConfig, BatchResult, Layout, Shard, linspace, merge, run_batch};
use coflyers_lab::tune::Quiet;
use coflyers_sim::record::Averages;
use coflyers_sim::scenario::Override;

const BATCH: &str = r#"
scenario = "s.toml"
repeats = 2
seed = 5
[[axes]]
name = "noise.velocity_noise"
linspace = [0, 0.5, 4]
[[axes]]
name = "number"
values = [4, 9, 16]
"#;

fn config(text: &str) -> BatchConfig {
    BatchConfig::from_str(text, Path::new("/tmp/b/batch.toml")).unwrap()
}

fn value(o: &[Override], key: &str) -> f64 {
    let v = &o.iter().find(|o| o.key == key).unwrap().value;
    v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap()
}

fn objective(o: &[Override], seed: u64) -> Result<Averages, String> {
    let (noise, n) = (value(o, "noise.velocity_noise"), value(o, "number"));
    Ok(Averages {
        fitness: noise * n + seed as f64 / 3.0,
        means: vec![("phi_a".into(), noise.sin()), ("phi_b".into(), n.sqrt())],
    })
}

fn run(threads: usize, c: &BatchConfig, shard: Shard) -> BatchResult {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run_batch(c, &objective, shard, &Quiet))
        .unwrap()
}

fn results_file(dir: &Path, name: &str, c: &BatchConfig, r: &BatchResult) -> PathBuf {
    let p = dir.join(name);
    write_results(&p, c, r).unwrap();
    p
}

#[test]
fn linspace_is_matlabs_and_the_first_axis_varies_fastest() {
    let v = linspace(0.0, 0.5, 26);
    assert_eq!((v.len(), v[0], v[25]), (26, 0.0, 0.5));
    assert_eq!(v[1], 0.5 / 25.0);
    assert_eq!(linspace(0.01, 1.01, 26)[25], 1.01);
    let c = config(BATCH);
    assert_eq!(c.layout, Layout::Grid(vec![4, 3]));
    assert_eq!(c.total_runs(), 24);
    assert_eq!(c.points[0], [0.0, 4.0]);
    assert_eq!(c.points[1], [0.5 / 3.0, 4.0]);
    assert_eq!(c.points[4], [0.0, 9.0]);
    assert_eq!(c.points[11], [0.5, 16.0]);
    let r = run(2, &c, Shard::ALL);
    let seeds: Vec<(usize, usize, u64)> = r
        .rows
        .iter()
        .map(|r| (r.point, r.repeat, r.seed))
        .take(3)
        .collect();
    assert_eq!(seeds, [(0, 0, 5), (0, 1, 6), (1, 0, 5)]);
}

#[test]
fn one_and_two_threads_write_the_same_csv() {
    let c = config(BATCH);
    let dir = tempfile::tempdir().unwrap();
    let a = results_file(dir.path(), "a.csv", &c, &run(1, &c, Shard::ALL));
    let b = results_file(dir.path(), "b.csv", &c, &run(2, &c, Shard::ALL));
    let text = std::fs::read_to_string(&a).unwrap();
    assert_eq!(text, std::fs::read_to_string(&b).unwrap());
    assert!(
        text.starts_with(
            "run,point,repeat,seed,noise.velocity_noise,number,fitness,phi_a,phi_b\n0,0,0,5,0,4,"
        ),
        "{text}"
    );
    assert_eq!(text.lines().count(), 25);
}

#[test]
fn shards_merge_into_the_unsharded_csv_and_bad_sets_are_refused() {
    let c = config(BATCH);
    let dir = tempfile::tempdir().unwrap();
    let whole = results_file(dir.path(), "whole.csv", &c, &run(2, &c, Shard::ALL));
    let shards: Vec<PathBuf> = (1..=5)
        .map(|k| {
            let s = Shard { index: k, count: 5 };
            let r = run(1, &c, s);
            assert!(r.rows.iter().all(|row| row.run % 5 == k - 1));
            write_timings(&dir.path().join(format!("t{k}.csv")), &r).unwrap();
            results_file(dir.path(), &format!("s{k}.csv"), &c, &r)
        })
        .collect();
    let out = dir.path().join("merged.csv");
    // Any order of the shard files.
    let mut reversed = shards.clone();
    reversed.reverse();
    assert_eq!(merge(&out, &reversed, Some(24)).unwrap(), 24);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&whole).unwrap());

    let e = merge(&out, &shards[..4], Some(24)).unwrap_err().to_string();
    assert_eq!(e, "merge: 4 of 24 runs missing: 4, 9, 14, 19");
    let e = merge(
        &out,
        &[shards[0].clone(), shards[1].clone(), shards[0].clone()],
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("runs present more than once: 0 (") && e.contains("20 ("),
        "{e}"
    );
    let e = merge(&out, std::slice::from_ref(&whole), Some(20))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run 20") && e.contains("beyond the expected 20"),
        "{e}"
    );
    let timings = std::fs::read_to_string(dir.path().join("t2.csv")).unwrap();
    assert!(timings.starts_with("run,wall_s\n1,"), "{timings}");
}

#[test]
fn an_explicit_list_runs_in_its_order() {
    let c = config(
        "scenario = \"s.toml\"\n[points]\nnames = [\"number\", \"noise.velocity_noise\"]\nvalues = [[9, 0.1], [4, 0.3]]\n",
    );
    assert_eq!(c.layout, Layout::List);
    let r = run(2, &c, Shard::ALL);
    assert_eq!(r.rows.len(), 2);
    assert_eq!(r.rows[1].params, [4.0, 0.3]);
    assert!((r.rows[1].fitness - 1.2).abs() < 1e-12);
}

fn error(text: &str) -> String {
    BatchConfig::from_str(text, Path::new("batch.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_batch_files_name_the_place() {
    let e = error(&BATCH.replace("values = [4, 9, 16]", "values = []"));
    assert!(
        e.starts_with("batch.toml:10: axes[1].values: no values"),
        "{e}"
    );
    let e = error(&BATCH.replace("[0, 0.5, 4]", "[0, 0.5, 0]"));
    assert!(e.starts_with("batch.toml:7: axes[0].linspace: "), "{e}");
    let e = error("scenario = \"s.toml\"\naxes = []\n");
    assert!(
        e.starts_with("batch.toml:2: axes: the grid has no axes"),
        "{e}"
    );
    let e = error("scenario = \"s.toml\"\n");
    assert!(e.starts_with("batch.toml:1: axes: no points"), "{e}");
    let e = error(&BATCH.replace(
        "linspace = [0, 0.5, 4]",
        "linspace = [0, 0.5, 4]\nvalues = [1]",
    ));
    assert!(
        e.starts_with("batch.toml:6: axes[0].name: give exactly one"),
        "{e}"
    );
    let e = error(&BATCH.replace("name = \"number\"", "name = \"noise.velocity_noise\""));
    assert!(
        e.starts_with("batch.toml:9: axes[1].name (noise.velocity_noise): "),
        "{e}"
    );
    let e = error("scenario = \"s.toml\"\n[points]\nnames = [\"a\"]\nvalues = [[1], [2, 3]]\n");
    assert!(
        e.starts_with("batch.toml:4: points.values[1]: 2 values for 1 names"),
        "{e}"
    );
    let c = config(BATCH);
    let e = c
        .check_params(|name, values| {
            if name == "number" && values.contains(&16.0) {
                Err("too many".into())
            } else {
                Ok(())
            }
        })
        .unwrap_err()
        .to_string();
    assert_eq!(e, "/tmp/b/batch.toml:9: axes[1].name (number): too many");
}

#[test]
fn the_shipped_sweep_is_the_originals_26_by_26_grid() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/batch_noise_upper.toml");
    let c = BatchConfig::from_file(&path).unwrap();
    assert_eq!(
        c.names,
        ["noise.velocity_noise", "sample_time_control_upper"]
    );
    assert_eq!(c.layout, Layout::Grid(vec![26, 26]));
    assert_eq!((c.points.len(), c.repeats), (676, 1));
    assert_eq!(c.points[1], [0.02, 0.01]);
    assert_eq!(c.points[26][1], 0.01 + 1.0 / 25.0);
    assert_eq!(c.points[675], [0.5, 1.01]);
    assert!(c.scenario.ends_with("configs/vasarhelyi.toml"));
}

#[test]
fn batch_sizes_are_bounded_before_allocating() {
    use coflyers_lab::limits::{MAX_BATCH_POINTS, MAX_BATCH_RUNS, MAX_REPEATS};
    // The probe's linspace of 1e11 values aborted on the allocation.
    let e = error(&BATCH.replace("[0, 0.5, 4]", "[0, 0.5, 100000000000]"));
    assert_eq!(
        e,
        format!(
            "batch.toml:7: axes[0].linspace: 100000000000 values, above the limit of {MAX_BATCH_POINTS} points"
        )
    );
    // Axes within the limit whose product is not.
    let e = error(&BATCH.replace("[0, 0.5, 4]", "[0, 0.5, 1000000]"));
    assert_eq!(
        e,
        format!(
            "batch.toml:5: axes: a grid of 1000000 × 3 points, above the limit of {MAX_BATCH_POINTS}"
        )
    );
    let e = error(&BATCH.replace("repeats = 2", "repeats = 1000000000000"));
    assert_eq!(
        e,
        format!("batch.toml:3: repeats: must be in 1..={MAX_REPEATS}, found 1000000000000")
    );
    let e = error(
        &BATCH
            .replace("[0, 0.5, 4]", "[0, 0.5, 1000]")
            .replace("repeats = 2", "repeats = 10000"),
    );
    assert_eq!(
        e,
        format!(
            "batch.toml:3: repeats: 3000 points × 10000 repeats = 30000000 runs, above the limit of {MAX_BATCH_RUNS}"
        )
    );
}
