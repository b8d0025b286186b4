//! Importing the 12 shipped CoFlyers XML files (`tests/data/coflyers/xml`): each imports, the
//! TOML loads with our scenario loader, and the facts the spec gives for each file hold.

use std::path::{Path, PathBuf};

use coflyers_sim::import::{ImportOptions, Imported, import_file};
use coflyers_sim::motion::params::MotionModelKind;
use coflyers_sim::rng::SimRng;
use coflyers_sim::scenario::{InitialPositions, RngKind, load_str};

fn xml(name: &str) -> PathBuf {
    coflyers_tests::data("coflyers/xml").join(name)
}

fn import(name: &str) -> Imported {
    let opts = ImportOptions {
        stl_dir: Some("stl".into()),
        ..Default::default()
    };
    import_file(&xml(name), &opts).unwrap_or_else(|e| panic!("{name}: {e}"))
}

const ALL: [&str; 12] = [
    "parameters.xml",
    "parameters_PSO.xml",
    "parameters_couzin2002_dynamic_highly_parallel.xml",
    "parameters_couzin2002_dynamic_parallel.xml",
    "parameters_couzin2002_swarm.xml",
    "parameters_couzin2002_torus.xml",
    "parameters_obstacles.xml",
    "parameters_terrain.xml",
    "parameters_vicsek18_64.xml",
    "parameters_vicsek95_h_d_l_n.xml",
    "parameters_viscek95_h_d_h_n.xml",
    "parameters_viscek95_l_d_l_n.xml",
];

fn notes_mention(i: &Imported, what: &str) -> bool {
    i.notes.iter().any(|n| n.contains(what))
}

#[test]
fn every_shipped_xml_imports_and_loads() {
    let mut dir: Vec<String> = std::fs::read_dir(xml(""))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".xml"))
        .collect();
    dir.sort();
    let mut all = ALL.map(String::from).to_vec();
    all.sort();
    assert_eq!(dir, all, "the shipped XML files");
    for name in ALL {
        let i = import(name);
        // The text loads again to the same scenario, and positions can be drawn.
        let again = load_str(&i.toml, None, &[]).unwrap();
        assert_eq!(again, i.scenario, "{name}");
        let mut rng = SimRng::new(i.scenario.rng, i.scenario.seed);
        let p = i.scenario.initial_positions(&mut || rng.uniform()).unwrap();
        assert_eq!(p.len(), i.scenario.number, "{name}");
        assert!(i.toml.starts_with(&format!(
            "# Imported from the CoFlyers file `{name}` by `coflyers import`."
        )));
        // Every note is in the header too.
        for n in &i.notes {
            let first = n.split_whitespace().take(4).collect::<Vec<_>>().join(" ");
            assert!(
                i.toml.contains(&first),
                "{name}: note `{n}` not in the header"
            );
        }
        assert!(notes_mention(&i, "<visual>"), "{name}");
        assert!(notes_mention(&i, "<simulink>"), "{name}");
        assert_eq!((i.scenario.seed, i.scenario.rng), (0, RngKind::Matlab));
    }
}

#[test]
fn default_scenario_facts() {
    let i = import("parameters.xml");
    let s = &i.scenario;
    assert_eq!(s.name, "parameters");
    assert_eq!((s.number, s.time_max), (64, 401.0));
    assert_eq!(s.motion_model_type, MotionModelKind::Quadcopter);
    assert_eq!(s.swarm_algorithm_type, "vasarhelyi");
    // v_max = v_flock * 1.2 stays an expression, so an override of v_flock carries over.
    assert!(
        i.toml
            .contains(r#"v_max = "=swarm.vasarhelyi.v_flock * 1.2""#)
    );
    assert_eq!(s.swarm["vasarhelyi"]["v_max"], 0.2 * 1.2);
    let over = coflyers_sim::scenario::Override::parse("swarm.vasarhelyi.v_flock=0.5").unwrap();
    let s2 = load_str(&i.toml, None, &[over]).unwrap();
    assert_eq!(s2.swarm["vasarhelyi"]["v_max"], 0.5 * 1.2);
    assert_eq!(s2.evaluation.evaluation_0.v_flock, 0.5);
    // The %.12f write-out.
    assert_eq!(s.motion.quadcopter.euler_max, 0.261799387799);
    assert_eq!(s.sensor.resolution_rad, 0.017501908934);
    // Shill agents from the generator call's arguments.
    assert!(s.map.shill.activate);
    assert_eq!(
        (s.map.shill.spacing_m, s.map.shill.height_m, s.map.shill.dim),
        (0.1, 0.7, 2)
    );
    // The 8×8 grid, not rounded.
    let InitialPositions::Explicit { positions_m } = &s.initial else {
        panic!("{:?}", s.initial)
    };
    assert_eq!(positions_m[0], [-13.2, -6.3, 1.0]);
    assert_eq!(positions_m[63][1], 6.3);
    assert!(i.random_start.is_none());
}

#[test]
fn random_starts_become_uniform() {
    // Row by row rand(1,N): our `uniform` draws in the same order.
    let i = import("parameters_vicsek95_h_d_l_n.xml");
    assert_eq!(
        i.scenario.initial,
        InitialPositions::Uniform {
            min_m: [0.0, 0.0, 1.0],
            max_m: [10.0, 10.0, 1.0]
        }
    );
    let r = i.random_start.clone().unwrap();
    assert!(r.same_order);
    assert!(notes_mention(&i, "random start positions"));
    // rand(3,N)*15 fills column-major: same distribution, another order.
    let i = import("parameters_couzin2002_torus.xml");
    assert_eq!(
        i.scenario.initial,
        InitialPositions::Uniform {
            min_m: [0.0; 3],
            max_m: [15.0; 3]
        }
    );
    assert!(!i.random_start.unwrap().same_order);
    assert!(!i.scenario.map.activate && !i.scenario.map.shill.activate);
}

#[test]
fn obstacles_models_lidar_and_unmapped_settings() {
    let i = import("parameters_obstacles.xml");
    let s = &i.scenario;
    assert_eq!(s.swarm_algorithm_type, "crossing");
    assert_eq!(s.map.model.len(), 4);
    assert_eq!(s.map.model[0].stl, PathBuf::from("stl/cube.stl"));
    let inst = s.map.model[0].instances().unwrap();
    assert_eq!(
        (inst[0].position_m, inst[0].is_static, inst[0].id),
        ([0.0, 0.0, 1.5], false, 1)
    );
    assert_eq!(s.map.model[2].stl, PathBuf::from("stl/ring_rough.stl"));
    // The lidar is on with 2π/59 rounded to 12 decimals.
    assert!(s.sensor.activate);
    assert_eq!(s.sensor.resolution_rad, 0.106494666223);
    // A vector plugin setting cannot be a plugin parameter: a note, not silence.
    assert!(notes_mention(&i, "id_informed"));
    assert!(!s.swarm["crossing"].contains_key("id_informed"));
    assert_eq!(s.swarm["crossing"]["k"], 3.0);
    let InitialPositions::Explicit { positions_m } = &s.initial else {
        panic!()
    };
    assert_eq!(positions_m[5], [-2.4, 1.2, 0.0]);
}

#[test]
fn terrain_and_get_init_position() {
    let i = import("parameters_terrain.xml");
    let s = &i.scenario;
    let t = s.map.terrain.as_ref().unwrap();
    assert_eq!(t.png.as_deref(), Some(Path::new("canyon_snow_sub.png")));
    assert_eq!(
        (t.position_m, t.scale),
        ([-236.0, -185.0, 122.84], [1.0, 1.0, 0.01])
    );
    let InitialPositions::Explicit { positions_m } = &s.initial else {
        panic!()
    };
    let xs = positions_m.iter().map(|p| p[0]);
    let ys = positions_m.iter().map(|p| p[1]);
    assert_eq!(xs.clone().fold(f64::INFINITY, f64::min), -217.5);
    assert_eq!(xs.fold(f64::NEG_INFINITY, f64::max), -182.5);
    assert_eq!(ys.clone().fold(f64::INFINITY, f64::min), -22.5);
    assert_eq!(ys.fold(f64::NEG_INFINITY, f64::max), 12.5);
    assert!(positions_m.iter().all(|p| p[2] == 89.0));
    // 3 * 1.2 is not 3.6 in floating point: the rounded value is written, with the original's
    // expression as a comment.
    assert_eq!(s.swarm["vasarhelyi"]["v_max"], 3.6);
    assert_eq!(s.map.shill.height_m, 100.0);
}

#[test]
fn pso_settings_that_are_not_numbers_are_noted() {
    let i = import("parameters_PSO.xml");
    assert_eq!(i.scenario.swarm_algorithm_type, "pso");
    assert_eq!(i.scenario.evaluation_metric_type, "pso_eva");
    assert!(notes_mention(&i, "fit_f"));
    assert_eq!(i.scenario.map.model.len(), 1);
    let inst = i.scenario.map.model[0].instances().unwrap();
    assert_eq!((inst[0].position_m, inst[0].id), ([5.0, 5.0, 0.0], 0));
}
