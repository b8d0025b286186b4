//! End to end: the shipped `configs/terrain.toml` (Vásárhelyi over the built-in canyon) keeps
//! every agent above the terrain for the whole flight, because the plugin turns the terrain
//! the world hands it into shill agents; the same flight with the terrain withheld from the
//! plugin flies into the canyon walls.

use coflyers_abi::AgentObservation;
use coflyers_abi::host::PluginInstance;
use coflyers_sim::map::{Map, Terrain};
use coflyers_sim::scenario::{Override, Scenario, load_file};
use coflyers_sim::world::World;

fn scenario(time_max: u32) -> Scenario {
    let path = format!("{}/../../configs/terrain.toml", env!("CARGO_MANIFEST_DIR"));
    let ov = [Override::parse(&format!("time_max={time_max}")).unwrap()];
    load_file(path.as_ref(), &ov).unwrap()
}

fn world(s: &Scenario) -> World {
    World::new(s, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap()
}

/// What a flight did relative to the terrain, counted from a start time on.
struct Flight {
    /// Lowest clearance (agent z − height of the cell under it), m.
    clearance_m: f64,
    /// Agent-steps below the terrain, and all agent-steps counted.
    below: usize,
    counted: usize,
    /// The swarm's mean x at the start and its largest value, m.
    x_start_m: f64,
    x_max_m: f64,
}

/// Flies `w` to the end, checking every agent after every motion step from `from_s` on.
fn fly(w: &mut World, terrain: &Terrain, from_s: f64) -> Flight {
    let n = w.scenario().number;
    let mut agents = vec![AgentObservation::default(); n];
    let mean_x = |a: &[AgentObservation]| a.iter().map(|a| a.position_m[0]).sum::<f64>() / n as f64;
    w.motion().observe(&mut agents);
    let x0 = mean_x(&agents);
    let mut f = Flight {
        clearance_m: f64::INFINITY,
        below: 0,
        counted: 0,
        x_start_m: x0,
        x_max_m: x0,
    };
    loop {
        let more = w.step().unwrap();
        w.motion().observe(&mut agents);
        if w.time_s() >= from_s {
            for a in &agents {
                let [x, y, z] = a.position_m;
                let h = terrain
                    .height_at_m(x, y)
                    .unwrap_or_else(|| panic!("an agent left the terrain at ({x}, {y})"));
                f.clearance_m = f.clearance_m.min(z - h);
                f.below += usize::from(z < h);
                f.counted += 1;
            }
        }
        f.x_max_m = f.x_max_m.max(mean_x(&agents));
        if !more {
            break;
        }
    }
    f
}

#[test]
fn the_swarm_follows_the_canyon_above_the_terrain() {
    let s = scenario(401);
    let mut w = world(&s);
    let terrain = w.map().terrain().expect("the canyon is loaded").clone();
    let f = fly(&mut w, &terrain, 0.0);
    assert_eq!(w.faults(), 0);
    assert!(
        f.clearance_m > 0.0,
        "an agent went {} m below the terrain",
        -f.clearance_m
    );
    // It flew along the canyon, not stuck at the start.
    assert!(
        f.x_max_m - f.x_start_m > 150.0,
        "mean x {} → at most {}",
        f.x_start_m,
        f.x_max_m
    );
}

#[test]
fn without_terrain_shills_the_swarm_hits_the_canyon_walls() {
    let s = scenario(200);
    let terrain = Map::from_params(&s.map).unwrap().terrain().unwrap().clone();
    let mut blind = s.clone();
    blind.map.terrain = None;
    let mut w = world(&blind);
    assert!(w.map().terrain().is_none());
    let f = fly(&mut w, &terrain, 0.0);
    assert!(f.clearance_m < 0.0, "lowest clearance {} m", f.clearance_m);
}

#[test]
fn over_the_originals_canyon_image_the_terrain_shills_keep_the_swarm_out() {
    // The original's 16-bit canyon_snow_sub.png (test data in tests/data), placed as its
    // parameters_terrain.xml places it.
    let png = coflyers_tests::data("coflyers/terrain/canyon_snow_sub.png")
        .display()
        .to_string();
    let mut s = scenario(401);
    let t = s.map.terrain.as_mut().unwrap();
    t.builtin = None;
    t.rows = None;
    t.cols = None;
    t.png = Some(png.into());
    let mut w = world(&s);
    let terrain = w.map().terrain().expect("the image is loaded").clone();
    assert_eq!((terrain.rows(), terrain.cols()), (321, 515));
    // The original's start grid reaches into the canyon's side: its corner agent starts 8.3 m
    // below the image's terrain (89 m over a 97.3 m cell at (−182.5, −22.5)); the climb to
    // 100 m takes it out, so counting starts at 10 s.
    let start = terrain.height_at_m(-182.5, -22.5).unwrap();
    assert!(start > 89.0, "{start}");
    let f = fly(&mut w, &terrain, 10.0);
    // The shills are soft (Vásárhelyi's braking curve, not a hard wall): on this rougher
    // terrain an agent grazes a steep cell now and then, for well under 1 ‰ of the
    // agent-steps, whereas the same flight with the terrain withheld spends most of its time
    // inside the canyon walls.
    let mut blind = s.clone();
    blind.map.terrain = None;
    let b = fly(&mut world(&blind), &terrain, 10.0);
    let share = |f: &Flight| f.below as f64 / f.counted as f64;
    assert!(
        share(&f) < 2e-3,
        "{} of {} agent-steps below",
        f.below,
        f.counted
    );
    assert!(
        share(&b) > 0.5,
        "blind: {} of {} agent-steps below",
        b.below,
        b.counted
    );
}
