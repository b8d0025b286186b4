//! (b) Every shipped Vicsek and Couzin scenario, flown shortened from its own seed and with its
//! own rules, lands in the regime its name promises (means over the settled part of the flight;
//! for Couzin both the polarisation p_group and the angular momentum m_group).

mod flights;

use coflyers_sim::scenario::Override;

/// Couzin flights: 150 s, judged over t ≥ 100 s.
const COUZIN_S: f64 = 150.0;
const COUZIN_SETTLED_S: f64 = 100.0;

/// (p_group, m_group) of `configs/<config>.toml` as shipped (its own `compat_original`),
/// shortened to [`COUZIN_S`].
fn couzin(config: &str) -> (f64, f64) {
    let overrides = [Override::new("time_max", COUZIN_S)];
    let mut world = flights::world(config, &overrides, flights::couzin());
    let m = flights::settled_means(&mut world, COUZIN_SETTLED_S);
    eprintln!("{config}: p_group {:.3}, m_group {:.3}", m[0], m[1]);
    (m[0], m[1])
}

#[test]
fn couzin_swarm_is_neither_aligned_nor_milling() {
    // The original's swarm: p ≈ 0.07, m ≈ 0.11.
    let (p, m) = couzin("couzin2002_swarm");
    assert!(p < 0.3, "p_group {p}");
    assert!(m < 0.3, "m_group {m}");
}

#[test]
fn couzin_torus_mills() {
    let (p, m) = couzin("couzin2002_torus");
    assert!(p < 0.3, "p_group {p}");
    assert!(m > 0.85, "m_group {m}");
}

#[test]
fn couzin_parallel_groups_are_polarised() {
    let (p_dynamic, m_dynamic) = couzin("couzin2002_dynamic_parallel");
    let (p_highly, m_highly) = couzin("couzin2002_dynamic_highly_parallel");
    assert!(p_dynamic > 0.8, "dynamic parallel: p_group {p_dynamic}");
    assert!(p_highly > 0.95, "highly parallel: p_group {p_highly}");
    assert!(p_highly > p_dynamic);
    assert!(
        m_dynamic < 0.3 && m_highly < 0.3,
        "m_group {m_dynamic}, {m_highly}"
    );
}

/// Vicsek flights: 200 s, judged over t ≥ 100 s (φ_v).
fn vicsek(config: &str) -> f64 {
    let overrides = [Override::new("time_max", 200.0)];
    let mut world = flights::world(config, &overrides, flights::vicsek());
    let phi = flights::settled_means(&mut world, 100.0)[0];
    eprintln!("{config}: phi_v {phi:.3}");
    phi
}

#[test]
fn vicsek_order_falls_with_noise() {
    let low_noise = vicsek("vicsek95_h_d_l_n");
    let high_noise = vicsek("vicsek95_h_d_h_n");
    let low_density = vicsek("vicsek95_l_d_l_n");
    // Measured: 1.000, 0.920, 0.834. The point-mass-with-rotation turn limit (0.07 rad per
    // step) filters the heading noise, so even eta = 2 rad leaves a fairly ordered flock.
    assert!(low_noise > 0.95, "h_d_l_n: {low_noise}");
    assert!(
        high_noise < low_noise - 0.05,
        "h_d_h_n {high_noise} vs h_d_l_n {low_noise}"
    );
    assert!(
        low_density < low_noise - 0.05,
        "l_d_l_n {low_density} vs h_d_l_n {low_noise}"
    );
}

#[test]
fn vasarhelyi_3d_flocks_in_its_box() {
    use coflyers_abi::host::PluginInstance;
    use coflyers_sim::scenario::load_file;
    use coflyers_sim::world::World;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/vasarhelyi_3d.toml"
    );
    let s = load_file(path.as_ref(), &[]).unwrap();
    let mut w = World::new(&s, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap();
    w.run(&mut |_, _| {}).unwrap();
    let m = w.metrics();
    let (k, rows) = (m.names.len(), m.times_s.len());
    let col = |name: &str| m.names.iter().position(|n| n == name).unwrap();
    let settled: Vec<&[f64]> = (rows / 2..rows)
        .map(|r| &m.values[r * k..(r + 1) * k])
        .collect();
    let mean = |c: usize| settled.iter().map(|r| r[c]).sum::<f64>() / settled.len() as f64;
    let (corr, coll) = (mean(col("phi_corr")), mean(col("phi_coll")));
    eprintln!("vasarhelyi_3d: phi_corr {corr:.3}, phi_coll {coll:.4}");
    assert!(corr > 0.8, "phi_corr {corr}");
    assert!(coll < 0.01, "phi_coll {coll}");
    // Truly 3-D: the final heights spread, and every agent stays inside the box.
    let n = s.number;
    let last = &w.trajectory().states[w.trajectory().states.len() - n..];
    let (lo, hi) = last.iter().fold((f64::MAX, f64::MIN), |(lo, hi), a| {
        (lo.min(a.position_m[2]), hi.max(a.position_m[2]))
    });
    assert!(hi - lo > 1.0, "heights {lo}..{hi}");
    for a in last {
        let p = a.position_m;
        assert!(
            p[0].abs() < 15.0 && p[1].abs() < 15.0 && p[2] > 0.0 && p[2] < 10.0,
            "{p:?}"
        );
    }
}
