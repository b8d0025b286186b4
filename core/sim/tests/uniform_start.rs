//! The uniform start skips the draws of an axis with min == max (the original's `zeros(1,N)+1`
//! row), so the stream stays aligned with the original's.

use coflyers_sim::scenario::{InitialPositions, load_file};

#[test]
fn fixed_axis_takes_no_draws() {
    let path = format!(
        "{}/../../configs/vicsek95_l_d_l_n.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut scenario = load_file(path.as_ref(), &[]).unwrap();
    assert_eq!(
        scenario.initial,
        InitialPositions::Uniform {
            min_m: [0.0, 0.0, 1.0],
            max_m: [30.0, 30.0, 1.0]
        }
    );
    let mut draws = 0;
    let mut next = || {
        draws += 1;
        (draws % 7) as f64 / 7.0
    };
    let p = scenario.initial_positions(&mut next).unwrap();
    assert_eq!(draws, 600);
    // x takes draws 1..=300, y 301..=600.
    assert_eq!(p[0], [30.0 / 7.0, 30.0 * (301 % 7) as f64 / 7.0, 1.0]);
    assert!(p.iter().all(|q| q[2] == 1.0));

    scenario.initial = InitialPositions::Uniform {
        min_m: [0.0; 3],
        max_m: [1.0, 1.0, 2.0],
    };
    let mut draws = 0;
    scenario
        .initial_positions(&mut || {
            draws += 1;
            0.5
        })
        .unwrap();
    assert_eq!(draws, 900);
}
