//! The imported XMLs equal the hand-written configs written from them, field by field, apart
//! from the documented differences:
//! - `name` (the import names a scenario after its file);
//! - numbers the original rounds at run time (`%.12f` write-out): the import writes the
//!   rounded value (e.g. `euler_max` 15π/180 → 0.261799387799, Couzin's `alpha` 135° →
//!   2.356194490192), the hand-written files the exact expression; compared after rounding;
//! - the algorithms and motion models that the scenario does not select: the XML defines them
//!   with its own values (e.g. the Vicsek files' quadcopter with zero ki/kd, the Couzin files'
//!   unused Vicsek1995 and PSO), the hand-written files leave them out (defaults);
//! - plugin switches the original does not have (`periodic_neighbours`, `compat_original`),
//!   which the hand-written files set to the plugin's default 0;
//! - configs/pso.toml flies the built-in cylinder mesh (`builtin:cylinder`) where the XML names
//!   `cylinder_rough.stl`, and sets the PSO plugin's own `height` (its default, 1 m), which the
//!   original's PSO does not have;
//! - the initial positions are compared as positions (the hand-written vasarhelyi.toml writes
//!   the grid as formulas, the import as explicit positions): bit for bit.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use coflyers_sim::import::{ImportOptions, import_file, round12};
use coflyers_sim::rng::SimRng;
use coflyers_sim::scenario::{Scenario, load_file};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn xml(name: &str) -> PathBuf {
    coflyers_tests::data("coflyers/xml").join(name)
}

/// Hand-written plugin keys with no counterpart in the original.
const ONLY_OURS: [&str; 2] = ["periodic_neighbours", "compat_original"];

fn flatten(v: &toml::Value, key: String, out: &mut BTreeMap<String, toml::Value>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if key.is_empty() {
                    k.clone()
                } else {
                    format!("{key}.{k}")
                };
                flatten(v, key, out);
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                flatten(v, format!("{key}[{i}]"), out);
            }
            if a.is_empty() {
                out.insert(key, toml::Value::Array(Vec::new()));
            }
        }
        v => {
            out.insert(key, v.clone());
        }
    }
}

fn fields(s: &Scenario) -> BTreeMap<String, toml::Value> {
    let mut out = BTreeMap::new();
    flatten(&toml::Value::try_from(s).unwrap(), String::new(), &mut out);
    out
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The fields that differ (beyond the documented differences), as `key: hand vs imported`.
fn differences(hand: &Scenario, imported: &Scenario) -> Vec<String> {
    differences_but(hand, imported, &[])
}

/// [`differences`], also skipping the keys `skip`.
fn differences_but(hand: &Scenario, imported: &Scenario, skip: &[&str]) -> Vec<String> {
    let selected_swarm = format!("swarm.{}.", hand.swarm_algorithm_type);
    let selected_motion = format!("motion.{}.", hand.motion_model_type.as_str());
    let compared = |k: &str| {
        !(k == "name"
            || k.starts_with("initial.")
            || (k.starts_with("swarm.") && !k.starts_with(&selected_swarm))
            || (k.starts_with("motion.") && !k.starts_with(&selected_motion))
            || ONLY_OURS
                .iter()
                .any(|o| k == format!("{selected_swarm}{o}"))
            || skip.contains(&k))
    };
    let (h, i) = (fields(hand), fields(imported));
    let mut diffs = Vec::new();
    let keys: std::collections::BTreeSet<&String> = h.keys().chain(i.keys()).collect();
    for k in keys.into_iter().filter(|k| compared(k)) {
        let same = match (h.get(k), i.get(k)) {
            (Some(a), Some(b)) => match (number(a), number(b)) {
                (Some(x), Some(y)) => round12(x) == y,
                _ => a == b,
            },
            _ => false,
        };
        if !same {
            diffs.push(format!("{k}: {:?} vs {:?}", h.get(k), i.get(k)));
        }
    }
    diffs
}

fn positions(s: &Scenario) -> Vec<[f64; 3]> {
    let mut rng = SimRng::new(s.rng, s.seed);
    s.initial_positions(&mut || rng.uniform()).unwrap()
}

fn check(config: &str, xml_name: &str) {
    check_but(config, xml_name, &[]);
}

fn check_but(config: &str, xml_name: &str, skip: &[&str]) {
    let hand = load_file(&root().join("configs").join(config), &[]).unwrap();
    let imported = import_file(&xml(xml_name), &ImportOptions::default())
        .unwrap()
        .scenario;
    let diffs = differences_but(&hand, &imported, skip);
    assert!(
        diffs.is_empty(),
        "{config} vs {xml_name}:\n{}",
        diffs.join("\n")
    );
    let (a, b) = (positions(&hand), positions(&imported));
    assert_eq!(a.len(), b.len());
    for (k, (p, q)) in a.iter().zip(&b).enumerate() {
        assert!(
            p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{config}: agent {k} starts at {p:?} by hand, {q:?} imported"
        );
    }
    // The hand-written extras are the plugin's defaults (0), or the original's rules (1).
    for o in ONLY_OURS {
        if let Some(v) = hand.swarm[&hand.swarm_algorithm_type].get(o) {
            let original_rules = o == "compat_original" && *v == 1.0;
            assert!(*v == 0.0 || original_rules, "{config}: {o} = {v}");
        }
    }
}

#[test]
fn vasarhelyi_equals_parameters_xml() {
    check("vasarhelyi.toml", "parameters.xml");
}

#[test]
fn vicsek95_equal_their_xmls() {
    check("vicsek95_h_d_l_n.toml", "parameters_vicsek95_h_d_l_n.xml");
    check("vicsek95_h_d_h_n.toml", "parameters_viscek95_h_d_h_n.xml");
    check("vicsek95_l_d_l_n.toml", "parameters_viscek95_l_d_l_n.xml");
}

#[test]
fn couzin2002_equal_their_xmls() {
    for regime in [
        "swarm",
        "torus",
        "dynamic_parallel",
        "dynamic_highly_parallel",
    ] {
        check(
            &format!("couzin2002_{regime}.toml"),
            &format!("parameters_couzin2002_{regime}.xml"),
        );
    }
}

#[test]
fn pso_equals_its_xml() {
    check_but(
        "pso.toml",
        "parameters_PSO.xml",
        &["map.model[0].stl", "swarm.pso.height"],
    );
}

/// The comparison is not vacuous: a changed value is found.
#[test]
fn a_difference_is_reported() {
    let hand = load_file(&root().join("configs/vasarhelyi.toml"), &[]).unwrap();
    let mut imported = import_file(&xml("parameters.xml"), &ImportOptions::default())
        .unwrap()
        .scenario;
    imported
        .swarm
        .get_mut("vasarhelyi")
        .unwrap()
        .insert("p_rep".into(), 1.0);
    imported.map.shill.spacing_m = 0.2;
    let d = differences(&hand, &imported);
    assert_eq!(d.len(), 2, "{d:?}");
    assert!(d[0].starts_with("map.shill.spacing_m"), "{d:?}");
    assert!(d[1].starts_with("swarm.vasarhelyi.p_rep"), "{d:?}");
}

/// Runs `s` for its (shortened) duration with the built-in plugin `plugin`; the trajectory
/// and metric bits.
fn run(s: &Scenario, plugin: &str) -> (Vec<u64>, Vec<u64>) {
    use coflyers_abi::host::PluginInstance;
    use coflyers_sim::world::World;
    let (params, vt): (&[coflyers_abi::ParamSpec], _) = match plugin {
        "vasarhelyi" => (&vasarhelyi::PARAMS, vasarhelyi::vtable()),
        "vicsek1995" => (&vicsek1995::PARAMS, vicsek1995::vtable()),
        _ => (&couzin2002::PARAMS, couzin2002::vtable()),
    };
    let mut world = World::new(s, plugin, params, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vt, v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap();
    world.run(&mut |_, _| {}).unwrap();
    let traj = world
        .trajectory()
        .states
        .iter()
        .flat_map(|a| [a.position_m, a.velocity_mps].concat())
        .map(f64::to_bits)
        .collect();
    let metrics = world.metrics().values.iter().map(|v| v.to_bits()).collect();
    (traj, metrics)
}

/// The imported scenarios fly exactly as the hand-written ones (same trajectory and metrics,
/// bit for bit, over a shortened run).
#[test]
fn imported_scenarios_fly_like_the_hand_written_ones() {
    use coflyers_sim::scenario::{Override, load_str};
    let cases = [
        ("vasarhelyi.toml", "parameters.xml", "time_max=1"),
        (
            "vicsek95_h_d_h_n.toml",
            "parameters_viscek95_h_d_h_n.xml",
            "time_max=5",
        ),
        (
            "couzin2002_torus.toml",
            "parameters_couzin2002_torus.xml",
            "time_max=5",
        ),
    ];
    for (config, xml_name, shorter) in cases {
        let ov = [Override::parse(shorter).unwrap()];
        let hand = load_file(&root().join("configs").join(config), &ov).unwrap();
        let text = import_file(&xml(xml_name), &ImportOptions::default())
            .unwrap()
            .toml;
        let imported = load_str(&text, None, &ov).unwrap();
        let plugin = hand.swarm_algorithm_type.clone();
        let (a, b) = (run(&hand, &plugin), run(&imported, &plugin));
        assert!(!a.0.is_empty() && !a.1.is_empty(), "{config}");
        assert!(
            a == b,
            "{config}: the imported {xml_name} flies differently"
        );
    }
}
