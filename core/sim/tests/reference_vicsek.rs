//! (a) The Vicsek η = 0 scenario (`configs/vicsek95_h_d_l_n.toml`, MATLAB stream) against the
//! original's run: initial states bit for bit, the order parameter φ_v per upper step, the
//! time-averaged φ_v and the final states.

use coflyers_abi::host::PluginInstance;
use coflyers_sim::scenario::load_file;
use coflyers_sim::world::World;

fn root() -> String {
    format!("{}/../..", env!("CARGO_MANIFEST_DIR"))
}

fn csv_rows(name: &str) -> Vec<Vec<f64>> {
    let path = coflyers_tests::data(format!("reference/{name}"))
        .display()
        .to_string();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

fn vicsek_world() -> World {
    let path = format!("{}/configs/vicsek95_h_d_l_n.toml", root());
    let scenario = load_file(path.as_ref(), &[]).unwrap();
    World::new(
        &scenario,
        "vicsek1995",
        &vicsek1995::PARAMS,
        &mut |values, capacity| {
            // SAFETY: static vtable.
            unsafe { PluginInstance::create(vicsek1995::vtable(), values, capacity) }
                .map(|p| Box::new(p) as _)
                .map_err(|e| e.to_string())
        },
    )
    .unwrap()
}

#[test]
fn initial_states_are_the_originals_bit_for_bit() {
    let world = vicsek_world();
    let rows = csv_rows("vicsek95_h_d_l_n_initial_states.csv");
    let frame = world.trajectory().frame(0);
    assert_eq!((frame.len(), rows.len()), (300, 300));
    for (a, r) in frame.iter().zip(&rows) {
        let ours = [a.position_m, a.velocity_mps].concat();
        for (k, (o, t)) in ours.iter().zip(&r[1..7]).enumerate() {
            assert_eq!(
                o.to_bits(),
                t.to_bits(),
                "agent {} column {k}: {o} vs {t}",
                r[0]
            );
        }
    }
    // 300 x + 300 y (no z) + 900 velocity draws, then the t = 0 upper step's 300 Vicsek draws.
    assert_eq!(world.uniform_draws(), 300 + 300 + 900 + 300);
}

/// Tolerances (absolute). Measured (trig-free headings and motion model): |Δφ_v| within
/// EARLY_TOL over the first 200 steps and ≤ 6.8e-10 over all 4001 (rounding differences grow
/// slowly; the η = 0 flock is not chaotic), mean φ_v off by 1.2e-11, final positions by 4.4e-6 m.
const EARLY_STEPS: usize = 200;
const EARLY_TOL: f64 = 1e-11;
const TIGHT_STEPS: usize = 4001;
const MEAN_TOL: f64 = 1e-10;
const FINAL_STATE_TOL: f64 = 1e-4;

#[test]
fn order_parameter_and_final_states_match_the_original() {
    let mut world = vicsek_world();
    world.set_record_trajectory(false);
    world.run(&mut |_, _| {}).unwrap();
    let reference = csv_rows("vicsek95_h_d_l_n_timeseries.csv");
    let m = world.metrics();
    assert_eq!(m.names, ["phi_v"]);
    assert_eq!(m.len(), reference.len());
    let mut worst: f64 = 0.0;
    let mut first_off = None;
    for (k, r) in reference.iter().enumerate() {
        assert_eq!(r[0] as usize, k);
        let (ours, theirs) = (m.row(k)[0], r[3]);
        assert!((m.times_s[k] - r[1]).abs() < 1e-9, "step {k}: time label");
        let err = (ours - theirs).abs();
        if err > 1e-9 && first_off.is_none() {
            first_off = Some(k);
        }
        worst = worst.max(err);
        if k <= EARLY_STEPS {
            assert!(
                err <= EARLY_TOL,
                "step {k}: phi_v ours {ours} original {theirs}"
            );
        }
        if k < TIGHT_STEPS {
            assert!(err <= 1e-9, "step {k}: phi_v ours {ours} original {theirs}");
        }
    }
    eprintln!("phi_v: worst |error| {worst:e}, first step off by > 1e-9: {first_off:?}");
    let summary = csv_rows("vicsek95_h_d_l_n_summary.csv");
    let averages = world.averages();
    eprintln!(
        "mean phi_v: ours {} original {} (|diff| {:e})",
        averages.fitness,
        summary[0][1],
        (averages.fitness - summary[0][1]).abs()
    );
    assert!((averages.fitness - summary[0][1]).abs() <= MEAN_TOL);
    assert_eq!(averages.means[0].0, "phi_v");

    let finals = csv_rows("vicsek95_h_d_l_n_final_states_full.csv");
    let mut rows = [0.0; 6];
    let mut worst_state: f64 = 0.0;
    for (i, r) in finals.iter().enumerate() {
        world.motion().state_rows(i, &mut rows);
        for k in 0..6 {
            worst_state = worst_state.max((rows[k] - r[1 + k]).abs());
        }
    }
    eprintln!("final states: worst |error| {worst_state:e}");
    assert!(
        worst_state <= FINAL_STATE_TOL,
        "final states differ by {worst_state:e}"
    );
}
