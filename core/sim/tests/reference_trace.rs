//! (b) From the MATLAB stream, the default scenario's initial states equal the original's bit
//! for bit, and the first 200 motion steps (states, upper and bottom commands) match the
//! original's trace to 1e-9 relative.

use coflyers_abi::host::PluginInstance;
use coflyers_sim::scenario::load_file;
use coflyers_sim::world::World;

fn root() -> String {
    format!("{}/../..", env!("CARGO_MANIFEST_DIR"))
}

fn csv_rows(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = coflyers_tests::data(format!("reference/{name}"))
        .display()
        .to_string();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn default_world() -> World {
    let scenario = load_file(format!("{}/configs/vasarhelyi.toml", root()).as_ref(), &[]).unwrap();
    let specs = vasarhelyi::PARAMS;
    World::new(&scenario, "vasarhelyi", &specs, &mut |values, capacity| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), values, capacity) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap()
}

fn close(ours: f64, theirs: f64) -> bool {
    (ours - theirs).abs() <= 1e-9 * theirs.abs().max(1e-3)
}

#[test]
fn initial_states_are_the_originals_bit_for_bit() {
    let world = default_world();
    let (_, rows) = csv_rows("vasarhelyi_default_initial_states.csv");
    let frame = world.trajectory().frame(0);
    assert_eq!(frame.len(), 64);
    for (a, r) in frame.iter().zip(&rows) {
        let ours = [a.position_m, a.velocity_mps].concat();
        for (k, (o, t)) in ours.iter().zip(&r[1..7]).enumerate() {
            assert_eq!(
                o.to_bits(),
                t.to_bits(),
                "drone {} column {k}: {o} vs {t}",
                r[0]
            );
        }
    }
}

#[test]
fn first_200_steps_match_the_original_trace() {
    let mut world = default_world();
    let (sh, states) = csv_rows("vasarhelyi_default_trace_states.csv");
    let (ch, commands) = csv_rows("vasarhelyi_default_trace_commands.csv");
    assert_eq!(sh[3], "x");
    assert_eq!(ch[3], "cu1");
    let mut worst: f64 = 0.0;
    let mut rows = [0.0; 17];
    for step in 1..=200usize {
        assert!(world.step().unwrap());
        for i in 0..64 {
            let s = &states[(step - 1) * 64 + i];
            let c = &commands[(step - 1) * 64 + i];
            assert_eq!((s[0] as usize, s[2] as usize), (step, i + 1));
            let n = world.motion().state_rows(i, &mut rows);
            assert_eq!(n, 17);
            for k in 0..17 {
                let (o, t) = (rows[k], s[3 + k]);
                worst = worst.max((o - t).abs() / t.abs().max(1e-3));
                assert!(
                    close(o, t),
                    "step {step} drone {} state {}: ours {o} original {t}",
                    i + 1,
                    sh[3 + k]
                );
            }
            let cu = world.commands()[i].rows();
            let cb = world.motion().bottom_rows(i);
            for k in 0..12 {
                assert!(
                    close(cu[k], c[3 + k]),
                    "step {step} drone {} cu{}: ours {} original {}",
                    i + 1,
                    k + 1,
                    cu[k],
                    c[3 + k]
                );
            }
            for k in 0..4 {
                assert!(
                    close(cb[k], c[15 + k]),
                    "step {step} drone {} cb{}: ours {} original {}",
                    i + 1,
                    k + 1,
                    cb[k],
                    c[15 + k]
                );
            }
        }
    }
    eprintln!("worst relative state error over 200 steps: {worst:e}");
}

#[test]
fn default_world_has_the_originals_1204_shills() {
    assert_eq!(default_world().shills().len(), 1204);
}

#[test]
fn overriding_the_ranges_with_their_own_values_changes_nothing() {
    use coflyers_sim::scenario::Override;
    let path = format!("{}/configs/vasarhelyi.toml", root());
    let plain = load_file(path.as_ref(), &[]).unwrap();
    let ov = [
        Override::parse("map.x_range=[-15, 15]").unwrap(),
        Override::parse("map.y_range=[-15, 15]").unwrap(),
    ];
    let same = load_file(path.as_ref(), &ov).unwrap();
    assert_eq!(plain.map, same.map);
    assert_eq!(plain.initial, same.initial);
}
