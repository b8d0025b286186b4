//! (a) One call of the Vasarhelyi plugin against the original (Octave) on 5 drones with the
//! default map's 1204 shill agents: every term active, agreement to 1e-12.

use coflyers_abi::host::PluginInstance;
use coflyers_abi::{AgentObservation, Capacity, ControlMode, RandomSource, UpperCommand};
use coflyers_sim::map::{Map, generate_shills};
use coflyers_sim::scenario::MapParams;

fn reference(name: &str) -> String {
    let path = coflyers_tests::data(format!("reference/{name}"))
        .display()
        .to_string();
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn unit_call_matches_octave() {
    let text = reference("unit_vasarhelyi_octave.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5);

    let map = Map::from_params(&MapParams::default()).unwrap();
    let shills = generate_shills(&map, &MapParams::default().shill);
    assert_eq!(shills.len(), 1204);
    let agents: Vec<AgentObservation> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| AgentObservation {
            id: i as u32,
            position_m: [r[col("x")], r[col("y")], r[col("z")]],
            velocity_mps: [r[col("vx")], r[col("vy")], r[col("vz")]],
            ..Default::default()
        })
        .collect();
    let defaults: Vec<f64> = vasarhelyi::PARAMS.iter().map(|p| p.default).collect();
    // SAFETY: static vtable.
    let mut inst = unsafe {
        PluginInstance::create(
            vasarhelyi::vtable(),
            &defaults,
            Capacity {
                max_agents: 5,
                max_shills: shills.len(),
            },
        )
    }
    .unwrap();
    let env = map.env_view(&shills);
    let mut out = vec![UpperCommand::default(); 5];
    inst.step(
        0.0,
        0.1,
        &agents,
        &env,
        None,
        RandomSource::none(),
        &mut out,
    )
    .unwrap();

    let names = [
        "cmd_px", "cmd_py", "cmd_pz", "cmd_pyaw", "cmd_vx", "cmd_vy", "cmd_vz", "cmd_vyaw",
        "cmd_ax", "cmd_ay", "cmd_az", "cmd_ayaw",
    ];
    let mut worst: f64 = 0.0;
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(out[i].mode, ControlMode(r[col("control_mode")] as u32));
        for (k, n) in names.iter().enumerate() {
            let (ours, theirs) = (out[i].rows()[k], r[col(n)]);
            let err = (ours - theirs).abs();
            worst = worst.max(err);
            assert!(
                err <= 1e-12,
                "drone {} {n}: ours {ours} original {theirs} (|diff| {err:e})",
                i + 1
            );
        }
    }
    eprintln!("worst |diff| vs Octave: {worst:e}");
}
