//! Initial positions: the default formula reproduces the original's start bit for bit, and
//! every other kind places agents as documented.

use std::path::Path;

use coflyers_sim::scenario::{InitialPositions, Scenario, load_file};

fn default_scenario() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/vasarhelyi.toml");
    load_file(&path, &[]).unwrap()
}

/// Columns x, y, z of the original's t = 0 observation.
fn reference_positions() -> Vec<[f64; 3]> {
    let path = coflyers_tests::data("reference/vasarhelyi_default_initial_states.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (x, y, z) = (col("x"), col("y"), col("z"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [x, y, z].map(|c| f[c].parse::<f64>().unwrap())
        })
        .collect()
}

#[test]
fn default_formula_matches_the_original_bit_for_bit() {
    let s = default_scenario();
    let ours = s
        .initial_positions(&mut || panic!("a formula draws nothing"))
        .unwrap();
    let theirs = reference_positions();
    assert_eq!(theirs.len(), 64);
    assert_eq!(ours.len(), theirs.len());
    for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        assert_eq!(
            a.map(f64::to_bits),
            b.map(f64::to_bits),
            "agent {k}: {a:?} vs {b:?}"
        );
    }
    // Guard against a vacuous comparison: the grid really spans the documented range.
    assert_eq!(ours[0][0], -13.2);
    assert_eq!(ours[63], [-0.6000000000000003, 6.3, 1.0]);
}

#[test]
fn grid_is_row_by_row() {
    let s = Scenario {
        number: 5,
        initial: InitialPositions::Grid {
            columns: 2,
            spacing_m: 1.5,
            origin_m: [1.0, -1.0, 0.5],
        },
        ..default_scenario()
    };
    let p = s.initial_positions(&mut || unreachable!()).unwrap();
    assert_eq!(
        p,
        [
            [1.0, -1.0, 0.5],
            [2.5, -1.0, 0.5],
            [1.0, 0.5, 0.5],
            [2.5, 0.5, 0.5],
            [1.0, 2.0, 0.5]
        ]
    );
}

#[test]
fn uniform_draws_all_x_then_all_y_then_all_z() {
    let s = Scenario {
        number: 2,
        initial: InitialPositions::Uniform {
            // z spans a range: an axis with min == max takes no draws (tests/uniform_start.rs).
            min_m: [-10.0, 0.0, 1.0],
            max_m: [10.0, 4.0, 3.0],
        },
        ..default_scenario()
    };
    let draws = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
    let mut i = 0;
    let p = s
        .initial_positions(&mut || {
            i += 1;
            draws[i - 1]
        })
        .unwrap();
    assert_eq!(i, 6);
    // rand(1,N)*(b-a)+a, in that operation order.
    let m = |u: f64, a: f64, b: f64| u * (b - a) + a;
    assert_eq!(
        p[0],
        [m(0.1, -10.0, 10.0), m(0.3, 0.0, 4.0), m(0.5, 1.0, 3.0)]
    );
    assert_eq!(
        p[1],
        [m(0.2, -10.0, 10.0), m(0.4, 0.0, 4.0), m(0.6, 1.0, 3.0)]
    );
}

#[test]
fn explicit_positions_must_match_the_number() {
    let positions = vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
    let mut s = Scenario {
        number: 2,
        initial: InitialPositions::Explicit {
            positions_m: positions.clone(),
        },
        ..default_scenario()
    };
    assert_eq!(
        s.initial_positions(&mut || unreachable!()).unwrap(),
        positions
    );
    s.number = 3;
    let e = s
        .initial_positions(&mut || unreachable!())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("initial.positions_m: 2 positions for 3 agents (`number`)"),
        "{e}"
    );
}

#[test]
fn formula_uses_k_number_and_scenario_values() {
    let s = Scenario {
        number: 3,
        initial: InitialPositions::Formula {
            x: "k * map.z_range[1]".into(),
            y: "=number - k".into(),
            z: "swarm.vasarhelyi.height".into(),
        },
        ..default_scenario()
    };
    let p = s.initial_positions(&mut || unreachable!()).unwrap();
    assert_eq!(p, [[0.0, 3.0, 0.7], [2.0, 2.0, 0.7], [4.0, 1.0, 0.7]]);
}
