//! The shipped sweep `configs/batch_unit_delay_noise.toml`: with the default Vásárhelyi
//! parameters under robotsim's unit model, order (phi_corr) falls as the communication delay and
//! the outer noise grow; the batch writes its heat map.

use std::path::Path;

use coflyers_abi::host::PluginInstance;
use coflyers_lab::batch::heatmap::{HEATMAP_FILE, heatmap};
use coflyers_lab::batch::{BatchConfig, Shard, run_batch};
use coflyers_lab::tune::Quiet;
use coflyers_sim::record::Averages;
use coflyers_sim::scenario::{Override, load_file};
use coflyers_sim::world::World;

fn evaluate(config: &BatchConfig, overrides: &[Override], seed: u64) -> Result<Averages, String> {
    let mut all = overrides.to_vec();
    all.push(Override::new("seed", seed as i64));
    let s = load_file(&config.scenario, &all).map_err(|e| e.to_string())?;
    let mut w = World::new(&s, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .map_err(|e| e.to_string())?;
    w.set_record_trajectory(false);
    w.run(&mut |_, _| {}).map_err(|e| e.to_string())?;
    Ok(w.averages())
}

#[test]
fn order_falls_as_delay_and_noise_grow() {
    let file = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/batch_unit_delay_noise.toml"
    ));
    let config = BatchConfig::from_file(file).unwrap();
    let result = run_batch(&config, &|o, s| evaluate(&config, o, s), Shard::ALL, &Quiet).unwrap();
    let corr = result
        .metric_names
        .iter()
        .position(|n| n == "phi_corr")
        .unwrap();
    // Grid 4 delays (fastest) × 3 noise levels.
    let phi = |d: usize, n: usize| result.rows[n * 4 + d].metrics[corr];
    let table: Vec<Vec<f64>> = (0..3)
        .map(|n| (0..4).map(|d| phi(d, n)).collect())
        .collect();
    println!("phi_corr, rows = noise, columns = delay: {table:?}");
    assert!(
        phi(0, 0) > 0.9,
        "ordered without delay and noise: {table:?}"
    );
    // More delay, less order (without noise); more noise, less order (without delay).
    assert!(phi(3, 0) < phi(0, 0) - 0.3, "{table:?}");
    assert!(phi(0, 2) < phi(0, 0) - 0.3, "{table:?}");
    assert!(phi(3, 2) < 0.5, "{table:?}");
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<(usize, f64)> = result.rows.iter().map(|r| (r.point, r.fitness)).collect();
    let path = dir.path().join(HEATMAP_FILE);
    assert_eq!(heatmap(&path, &config, &runs).unwrap(), Some(()));
    assert!(std::fs::metadata(&path).unwrap().len() > 1000);
}
