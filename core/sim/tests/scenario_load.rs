//! Loading configs/vasarhelyi.toml, overrides, and the TOML round trip.

use std::path::{Path, PathBuf};

use coflyers_sim::motion::params::{MotionModelKind, MotionParams};
use coflyers_sim::scenario::{
    ConfigError, InitialPositions, Override, RngKind, Scenario, load_file, load_str,
};

fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/vasarhelyi.toml")
}

fn load(overrides: &[&str]) -> Result<Scenario, ConfigError> {
    let overrides: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    load_file(&config(), &overrides)
}

#[test]
fn default_scenario_has_the_original_values() {
    let s = load(&[]).unwrap();
    assert_eq!(s.name, "vasarhelyi");
    assert_eq!(s.number, 64);
    assert_eq!(s.time_max, 401.0);
    assert_eq!(
        (
            s.sample_time_motion,
            s.sample_time_control_upper,
            s.sample_time_control_bottom
        ),
        (0.0025, 0.1, 0.0025)
    );
    assert_eq!(s.time_interval_save, 1.0);
    assert_eq!((s.seed, s.rng), (0, RngKind::Matlab));
    assert_eq!(s.motion_model_type, MotionModelKind::Quadcopter);
    assert_eq!(s.swarm_algorithm_type, "vasarhelyi");
    assert_eq!(s.evaluation_metric_type, "evaluation_0");
    assert!(matches!(s.initial, InitialPositions::Formula { .. }));
    assert_eq!(s.noise.velocity_noise, 0.0);

    let v = &s.swarm["vasarhelyi"];
    let expected = [
        ("r_com", 8.0),
        ("v_flock", 0.2),
        ("r_rep_0", 1.68958),
        ("p_rep", 0.95398),
        ("r_frict_0", 5.6507),
        ("c_frict", 0.31105),
        ("v_frict", 0.05056),
        ("p_frict", 2.6554),
        ("a_frict", 0.28243),
        ("r_shill_0", 0.31146),
        ("v_shill", 0.60997),
        ("p_shill", 9.4705),
        ("a_shill", 0.45071),
        ("v_max", 1.2 * 0.2),
        ("dim", 2.0),
        ("height", 0.7),
        ("dr_shill", 0.1),
    ];
    assert_eq!(v.len(), expected.len(), "{v:?}");
    for (name, value) in expected {
        assert_eq!(v[name], value, "{name}");
    }

    let e = &s.evaluation.evaluation_0;
    assert_eq!((e.v_flock, e.r_coll, e.a_tol), (0.2, 0.4, 0.00003));
    assert!(s.map.activate && !s.map.activate_periodic_boundary);
    assert_eq!(s.map.x_range, Some([-15.0, 15.0]));
    assert_eq!(s.map.y_range, Some([-15.0, 15.0]));
    assert_eq!(s.map.z_range, Some([0.0, 2.0]));
    assert!(s.map.shill.activate);
    assert_eq!(
        (s.map.shill.spacing_m, s.map.shill.height_m, s.map.shill.dim),
        (0.1, 0.7, 2)
    );
    // The motion tables are written out with the original's values, which are the defaults.
    assert_eq!(s.motion, MotionParams::default());
}

#[test]
fn origin_records_file_and_lines() {
    let s = load(&[]).unwrap();
    let text = std::fs::read_to_string(config()).unwrap();
    let line_of = |prefix: &str| text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1;
    assert_eq!(s.origin.file.as_deref(), Some(config().as_path()));
    assert_eq!(s.origin.lines["number"], line_of("number ="));
    assert_eq!(
        s.origin.lines["swarm.vasarhelyi.v_max"],
        line_of("v_max = \"=")
    );
    assert_eq!(s.origin.lines["map.shill.dim"], line_of("dim = \"="));
    assert_eq!(
        s.origin.describe("swarm.vasarhelyi.v_flock"),
        format!(
            "{}:{}: swarm.vasarhelyi.v_flock",
            config().display(),
            line_of("v_flock = 0.2")
        )
    );
}

#[test]
fn override_is_applied_before_derived_values() {
    let s = load(&["swarm.vasarhelyi.v_flock=0.3"]).unwrap();
    let v = &s.swarm["vasarhelyi"];
    assert_eq!(v["v_flock"], 0.3);
    assert!((v["v_max"] - 0.36).abs() < 1e-15, "{}", v["v_max"]);
    assert_eq!(v["v_max"], 1.2 * 0.3);
    assert_eq!(s.evaluation.evaluation_0.v_flock, 0.3);
    // The overridden key no longer points at the file's line.
    assert!(!s.origin.lines.contains_key("swarm.vasarhelyi.v_flock"));
    assert!(s.origin.lines.contains_key("swarm.vasarhelyi.v_max"));
}

#[test]
fn overrides_of_every_kind() {
    let s = load(&[
        "number=9",
        "rng=fast",
        "map.x_range=[-20, 20]",
        "map.shill.dim=3",
        "swarm.vasarhelyi.dr_shill==2 * 0.25",
        "time_interval_save=0.5",
        "noise.velocity_noise=0.01",
        "swarm.vasarhelyi.new_param=1",
    ])
    .unwrap();
    assert_eq!((s.number, s.rng), (9, RngKind::Fast));
    assert_eq!(s.map.x_range, Some([-20.0, 20.0]));
    assert_eq!(s.map.shill.dim, 3);
    // spacing_m follows the overridden dr_shill (an expression override).
    assert_eq!(s.map.shill.spacing_m, 0.5);
    assert_eq!(s.time_interval_save, 0.5);
    assert_eq!(s.noise.velocity_noise, 0.01);
    assert_eq!(s.swarm["vasarhelyi"]["new_param"], 1.0);
    let p = s.initial_positions(&mut || unreachable!()).unwrap();
    // The formula follows both number (3 columns) and x_range[0].
    assert_eq!(p[4], [1.0 * 1.8 + -20.0 + 1.8, (1.0 - 1.0) * 1.8, 1.0]);
}

#[test]
fn expressions_in_arrays_and_integer_fields() {
    let s = load(&[
        "map.x_range=[-20, \"=-map.x_range[0]\"]",
        "number==2^3",
        "motion.quadcopter.inertia==[1, 2, 3] * 1e-4",
    ])
    .unwrap();
    assert_eq!(s.map.x_range, Some([-20.0, 20.0]));
    assert_eq!(s.number, 8);
    assert_eq!(s.motion.quadcopter.inertia, [1e-4, 2.0 * 1e-4, 3.0 * 1e-4]);
    // An integer field rejects a fractional expression value.
    let e = load(&["map.shill.dim==5/2"]).unwrap_err().to_string();
    assert_eq!(
        e,
        "--set: map.shill.dim: expected a non-negative integer, found a float 2.5"
    );
}

#[test]
fn a_schema_setting_absent_from_the_file_can_be_overridden() {
    let text = "name = \"t\"\nnumber = 2\ntime_max = 1\nsample_time_motion = 0.1\n\
                sample_time_control_upper = 0.1\nsample_time_control_bottom = 0.1\n\
                motion_model_type = \"point_mass\"\nswarm_algorithm_type = \"x\"\n\
                evaluation_metric_type = \"evaluation_0\"\n\
                [initial]\nkind = \"explicit\"\npositions_m = [[0, 0, 0], [1, 0, 0]]\n";
    let o = [
        Override::parse("motion.point_mass.v_max=3").unwrap(),
        Override::parse("seed=7").unwrap(),
    ];
    let s = load_str(text, None, &o).unwrap();
    assert_eq!(s.motion.point_mass.v_max, 3.0);
    assert_eq!(s.seed, 7);
}

#[test]
fn override_of_an_unknown_key_is_an_error() {
    let err = load(&["swarm.vasarhelyi.v_flock=0.3", "map.shill.spacing=1"]).unwrap_err();
    assert!(matches!(err, ConfigError::Override { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.starts_with("--set map.shill.spacing=1: unknown key `map.shill.spacing`"),
        "{msg}"
    );

    let err = load(&["motion.quadcopter.masss=1"])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("unknown key `motion.quadcopter.masss`"),
        "{err}"
    );
}

#[test]
fn override_parsing() {
    let o = Override::parse("swarm.vasarhelyi.v_flock=0.3").unwrap();
    assert_eq!(
        (o.key.as_str(), o.value.clone()),
        ("swarm.vasarhelyi.v_flock", toml::Value::Float(0.3))
    );
    assert_eq!(
        Override::parse("number=64").unwrap().value,
        toml::Value::Integer(64)
    );
    assert_eq!(
        Override::parse("map.activate=false").unwrap().value,
        toml::Value::Boolean(false)
    );
    assert_eq!(
        Override::parse("rng=matlab").unwrap().value,
        toml::Value::String("matlab".into())
    );
    assert_eq!(
        Override::parse("name=\"a b\"").unwrap().value,
        toml::Value::String("a b".into())
    );
    assert_eq!(
        Override::parse("a.b==1+2").unwrap().value,
        toml::Value::String("=1+2".into())
    );
    let arr = Override::parse("map.x_range=[-1, 1]").unwrap().value;
    assert_eq!(
        arr,
        toml::Value::Array(vec![toml::Value::Integer(-1), toml::Value::Integer(1)])
    );
    let t = Override::parse("map.shill={ dim = 3 }").unwrap().value;
    assert_eq!(t.get("dim"), Some(&toml::Value::Integer(3)));
    let err = Override::parse("no_equals_sign").unwrap_err().to_string();
    assert_eq!(err, "--set no_equals_sign: expected `key=value`");
    assert!(Override::parse("a..b=1").is_err());
    assert!(Override::parse("a.b=").is_err());
}

#[test]
fn round_trip_through_toml() {
    for overrides in [
        &[][..],
        &["swarm.vasarhelyi.v_flock=0.3", "map.z_range=[]", "seed=42"][..],
    ] {
        let s = load(overrides).unwrap();
        let text = s.to_toml_string();
        assert!(!text.contains("\"="), "expressions are resolved:\n{text}");
        let mut back = load_str(&text, Some(Path::new("resolved.toml")), &[]).unwrap();
        back.origin = s.origin.clone();
        assert_eq!(back, s, "{text}");
    }
    let s = load(&["map.z_range=[]"]).unwrap();
    assert_eq!(s.map.z_range, None);
    assert!(s.to_toml_string().contains("z_range = []"));
}

#[test]
fn round_trip_of_every_initial_kind() {
    let base = load(&[]).unwrap();
    let kinds = [
        InitialPositions::Grid {
            columns: 8,
            spacing_m: 1.8,
            origin_m: [-13.2, -6.3, 1.0],
        },
        InitialPositions::Uniform {
            min_m: [-15.0, -15.0, 1.0],
            max_m: [15.0, 15.0, 1.0],
        },
        InitialPositions::Explicit {
            positions_m: (0..64).map(|k| [k as f64, 0.5, -0.0]).collect(),
        },
    ];
    for initial in kinds {
        let s = Scenario {
            initial,
            ..base.clone()
        };
        let mut back = load_str(&s.to_toml_string(), None, &[]).unwrap();
        back.origin = s.origin.clone();
        assert_eq!(back, s);
    }
}
