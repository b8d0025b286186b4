//! Control rates in motion steps (spec §4.5): ceil(period / dt), robust to division rounding.

use std::path::Path;

use coflyers_sim::scenario::{Scenario, load_file, steps_per_period};

#[test]
fn ratios_round_up_but_not_on_rounding_noise() {
    assert_eq!(steps_per_period(0.1, 0.0025), 40);
    assert_eq!(steps_per_period(0.09, 0.0025), 36);
    assert_eq!(steps_per_period(0.091, 0.0025), 37);
    assert_eq!(steps_per_period(0.29, 0.0025), 116);
    assert_eq!(steps_per_period(0.0025, 0.0025), 1);
    // The division lands just above 7, where a plain ceil would give 8.
    assert!(std::hint::black_box(0.0175_f64) / 0.0025 > 7.0);
    assert_eq!(steps_per_period(0.0175, 0.0025), 7);
    assert_eq!(steps_per_period(0.1, 0.1), 1);
    assert_eq!(steps_per_period(0.3, 0.1), 3);
    assert_eq!(steps_per_period(0.7, 0.1), 7);
    // A ratio that is off an integer by far more than rounding noise still rounds up.
    assert_eq!(steps_per_period(0.1000001, 0.0025), 41);
}

fn default_scenario() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/vasarhelyi.toml");
    load_file(&path, &[]).unwrap()
}

#[test]
fn effective_sample_times_of_the_default_scenario() {
    // The original's reference run: rate_upper 40, rate_bottom 1.
    assert_eq!(
        default_scenario().effective_sample_times(),
        (0.1, 0.0025, 40, 1)
    );
}

#[test]
fn control_periods_are_raised_to_the_motion_step() {
    let s = Scenario {
        sample_time_control_upper: 0.001,
        sample_time_control_bottom: 0.002,
        ..default_scenario()
    };
    assert_eq!(s.effective_sample_times(), (0.0025, 0.0025, 1, 1));
    let s = Scenario {
        sample_time_control_upper: 0.091,
        ..default_scenario()
    };
    assert_eq!(s.effective_sample_times(), (0.091, 0.0025, 37, 1));
}
