//! Tuning with synthetic objectives: convergence to a known optimum, determinism across thread
//! counts, resume after an interruption, and TUNE-file errors that name the place.

use std::path::Path;
use std::sync::Mutex;

use coflyers_lab::tune::{
    ParamProblem, Quiet, Statistic, TuneConfig, TuneError, TuneOptions, TuneOutcome, tune,
};
use coflyers_sim::record::Averages;
use coflyers_sim::scenario::Override;

const TUNE: &str = r#"
scenario = "scenario.toml"
seed = 3
repeats = 2
repeat_seed = 10
max_generations = 40
[[parameters]]
name = "swarm.x.a"
lower = -2.0
upper = 2.0
[[parameters]]
name = "swarm.x.b"
lower = 0.0
upper = 10.0
"#;

fn config(text: &str) -> TuneConfig {
    TuneConfig::from_str(text, Path::new("/tmp/t/tune.toml")).unwrap()
}

fn value(o: &[Override], key: &str) -> f64 {
    let v = &o.iter().rev().find(|o| o.key == key).unwrap().value;
    v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap()
}

/// (a − 0.7)² + (b − 3)², plus a seed-dependent offset that every candidate shares.
fn objective(o: &[Override], seed: u64) -> Result<Averages, String> {
    let (a, b) = (value(o, "swarm.x.a"), value(o, "swarm.x.b"));
    Ok(Averages {
        fitness: (a - 0.7).powi(2) + (b - 3.0).powi(2) + 1e-3 * (seed - 10) as f64,
        means: vec![],
    })
}

fn run_in(threads: usize, c: &TuneConfig, dir: &Path, options: TuneOptions) -> TuneOutcome {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| tune(c, &objective, dir, options, &Quiet))
        .unwrap()
}

#[test]
fn converges_to_the_analytic_optimum_and_uses_distinct_repeat_seeds() {
    let c = config(TUNE);
    assert_eq!(c.population, 4 + (3.0 * 2f64.ln()).floor() as usize);
    let seen = Mutex::new(std::collections::BTreeSet::new());
    let eval = |o: &[Override], seed: u64| {
        seen.lock().unwrap().insert(seed);
        objective(o, seed)
    };
    let dir = tempfile::tempdir().unwrap();
    let out = tune(&c, &eval, dir.path(), TuneOptions::default(), &Quiet).unwrap();
    assert!(out.finished);
    let best = out.history.best().unwrap();
    assert!((best.params[0] - 0.7).abs() < 1e-3, "{:?}", best.params);
    assert!((best.params[1] - 3.0).abs() < 1e-3, "{:?}", best.params);
    assert_eq!(best.fitness.len(), 2);
    assert_eq!(best.statistic, Statistic::Mean.of(&best.fitness));
    assert_eq!(*seen.lock().unwrap(), [10, 11].into());
    assert_eq!(out.history.evaluations(), 40 * c.population * 2);
    for f in [
        "checkpoint.json",
        "history.csv",
        "overlay.toml",
        "convergence.png",
    ] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let overlay = coflyers_lab::tune::overlay::read(&dir.path().join("overlay.toml")).unwrap();
    assert_eq!(overlay.len(), 2);
    assert_eq!(overlay[0].key, "swarm.x.a");
    assert_eq!(overlay[0].value.as_float(), Some(best.params[0]));
    let csv = std::fs::read_to_string(dir.path().join("history.csv")).unwrap();
    assert!(csv.starts_with(
        "generation,candidate,evaluations,swarm.x.a,swarm.x.b,fitness_0,fitness_1,mean,best_so_far\n"
    ));
    assert_eq!(csv.lines().count(), 1 + 40 * c.population);
}

#[test]
fn one_and_two_threads_give_the_same_run() {
    let c = config(&TUNE.replace("max_generations = 40", "max_generations = 8"));
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let a = run_in(1, &c, d1.path(), TuneOptions::default());
    let b = run_in(2, &c, d2.path(), TuneOptions::default());
    assert_eq!(a.history, b.history);
    let read = |d: &Path| std::fs::read(d.join("history.csv")).unwrap();
    assert_eq!(read(d1.path()), read(d2.path()));
}

#[test]
fn an_interrupted_run_resumes_to_the_same_result() {
    let c = config(&TUNE.replace("max_generations = 40", "max_generations = 9"));
    let (full, part) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let a = run_in(2, &c, full.path(), TuneOptions::default());
    let stop = TuneOptions {
        resume: false,
        stop_after: Some(4),
    };
    let first = run_in(2, &c, part.path(), stop);
    assert!(!first.finished);
    assert_eq!(first.history.generations.len(), 4);
    let resume = TuneOptions {
        resume: true,
        stop_after: None,
    };
    let b = run_in(1, &c, part.path(), resume);
    assert!(b.finished);
    assert_eq!(a.history, b.history);
    for f in ["history.csv", "overlay.toml", "checkpoint.json"] {
        let read = |d: &Path| std::fs::read(d.join(f)).unwrap();
        assert_eq!(read(full.path()), read(part.path()), "{f}");
    }
    // A checkpoint of another TUNE file is refused.
    let other = config(&TUNE.replace("seed = 3", "seed = 4"));
    let err = tune(&other, &objective, part.path(), resume, &Quiet).unwrap_err();
    assert!(matches!(err, TuneError::Resume { .. }), "{err}");
}

fn error(text: &str) -> String {
    TuneConfig::from_str(text, Path::new("tune.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_tune_files_name_the_place() {
    let e = error("scenario = \"s.toml\"\nmax_generations = 3\nparameters = []\n");
    assert!(e.starts_with("tune.toml:3: parameters: "), "{e}");
    assert!(e.contains("empty"), "{e}");
    let swapped = TUNE.replace("lower = 0.0\nupper = 10.0", "lower = 10.0\nupper = 1.0");
    let e = error(&swapped);
    assert!(e.starts_with("tune.toml:13: parameters[1].lower: "), "{e}");
    let e = error(&TUNE.replace("repeats = 2", "repeats = 0"));
    assert!(e.starts_with("tune.toml:4: repeats: "), "{e}");
    let e = error(&TUNE.replace("repeats = 2", "repeats = 2\nstatistic = \"mode\""));
    assert!(e.starts_with("tune.toml:5:"), "{e}");
    let e = error(&TUNE.replace("seed = 3", "seeds = 3"));
    assert!(e.starts_with("tune.toml:3:") && e.contains("seeds"), "{e}");

    // Problems found against the scenario/plugin are reported at the key they concern.
    let c = config(TUNE);
    let e = c
        .check_params(|name, _, hi| match name {
            "swarm.x.b" if hi > 5.0 => Err(ParamProblem::Upper("above the declared 5".into())),
            _ => Ok(()),
        })
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "/tmp/t/tune.toml:14: parameters[1].upper: above the declared 5"
    );
    let e = c
        .check_params(|name, _, _| Err(ParamProblem::Name(format!("no `{name}`"))))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "/tmp/t/tune.toml:8: parameters[0].name (swarm.x.a): no `swarm.x.a`"
    );
}

#[test]
fn the_shipped_tune_file_has_the_originals_eleven_parameters() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tune_vasarhelyi.toml");
    let c = TuneConfig::from_file(&path).unwrap();
    let expected = [
        ("r_rep_0", 0.2, 2.0),
        ("p_rep", 0.01, 1.0),
        ("r_frict_0", 0.1, 10.0),
        ("c_frict", 0.01, 0.5),
        ("v_frict", 0.01, 0.2),
        ("p_frict", 0.1, 10.0),
        ("a_frict", 0.01, 1.0),
        ("r_shill_0", 0.01, 1.0),
        ("v_shill", 0.01, 2.0),
        ("p_shill", 0.01, 10.0),
        ("a_shill", 0.01, 1.0),
    ];
    assert_eq!(c.parameters.len(), 11);
    for (p, (name, lo, hi)) in c.parameters.iter().zip(expected) {
        assert_eq!(p.name, format!("swarm.vasarhelyi.{name}"));
        assert_eq!((p.lower, p.upper), (lo, hi), "{name}");
    }
    assert_eq!(c.population, 11);
    assert!(c.scenario.ends_with("configs/vasarhelyi.toml"));
}

#[test]
fn overlays_round_trip_and_accept_nested_tables() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("overlay.toml");
    let values = vec![
        ("swarm.vasarhelyi.p_rep".to_string(), 0.123456789012345),
        ("noise.velocity_noise".to_string(), 1e-7),
    ];
    coflyers_lab::tune::overlay::write(&p, &["a comment".into()], &values).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(
        text.starts_with("# a comment\n\"swarm.vasarhelyi.p_rep\" = 0.123456789012345\n"),
        "{text}"
    );
    let back = coflyers_lab::tune::overlay::read(&p).unwrap();
    let mut pairs: Vec<(String, f64)> = back
        .iter()
        .map(|o| (o.key.clone(), o.value.as_float().unwrap()))
        .collect();
    let mut sorted = values.clone();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    pairs.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(pairs, sorted);
    std::fs::write(
        &p,
        "[swarm.vasarhelyi]\nr_rep_0 = 1.5\n[map]\nx_range = [-10, 10]\n",
    )
    .unwrap();
    let mut keys: Vec<String> = coflyers_lab::tune::overlay::read(&p)
        .unwrap()
        .into_iter()
        .map(|o| o.key)
        .collect();
    keys.sort();
    assert_eq!(keys, ["map.x_range", "swarm.vasarhelyi.r_rep_0"]);
    std::fs::write(&p, "a = \n").unwrap();
    let e = coflyers_lab::tune::overlay::read(&p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("overlay.toml:1:"), "{e}");
}

#[test]
fn tune_sizes_are_bounded_before_allocating() {
    use coflyers_lab::limits::{MAX_GENERATIONS, MAX_POPULATION, MAX_REPEATS};
    let e = error(&TUNE.replace("repeats = 2", "repeats = 2\npopulation = 10000000000"));
    assert_eq!(
        e,
        format!("tune.toml:5: population: must be in 1..={MAX_POPULATION}, found 10000000000")
    );
    let e = error(&TUNE.replace("repeats = 2", "repeats = 9223372036854775807"));
    assert_eq!(
        e,
        format!("tune.toml:4: repeats: must be in 1..={MAX_REPEATS}, found 9223372036854775807")
    );
    let e = error(&TUNE.replace("max_generations = 40", "max_generations = 100000000000"));
    assert_eq!(
        e,
        format!(
            "tune.toml:6: max_generations: must be in 1..={MAX_GENERATIONS}, found 100000000000"
        )
    );
}
