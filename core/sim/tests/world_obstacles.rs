//! A dynamic obstacle moves while the world flies (the shipped hook: id 1 along x at 0.1 m/s),
//! and its faces reach the plugin's environment and the drawing scene.

use coflyers_abi::host::PluginInstance;
use coflyers_sim::scenario::{Override, load_str};
use coflyers_sim::world::World;

#[test]
fn the_moving_cube_moves_in_the_world() {
    let root = format!("{}/../..", env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(format!("{root}/configs/vasarhelyi.toml")).unwrap();
    text.push_str(&format!(
        "\n[[map.model]]\nstl = \"{}\"\nposition_m = [0, 0, 1]\nscale = [1, 1, 1]\nstatic = false\nid = 1\n",
        coflyers_tests::data("coflyers/stl/cube.stl").display()
    ));
    let ov = [
        Override::parse("time_max=2").unwrap(),
        Override::parse("number=4").unwrap(),
    ];
    let s = load_str(&text, None, &ov).unwrap();
    let mut w = World::new(&s, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        // SAFETY: static vtable.
        unsafe { PluginInstance::create(vasarhelyi::vtable(), v, c) }
            .map(|p| Box::new(p) as _)
            .map_err(|e| e.to_string())
    })
    .unwrap();
    let centre_x = |w: &World| {
        let f = w.scene().faces;
        assert_eq!(f.len(), 12, "the scene holds the cube, not the walls");
        f.iter()
            .map(|f| f.a_m[0] + f.b_m[0] + f.c_m[0])
            .sum::<f64>()
            / 36.0
    };
    let x0 = centre_x(&w);
    w.run(&mut |_, _| {}).unwrap();
    let moved = centre_x(&w) - x0;
    assert!((moved - 0.2).abs() < 1e-6, "moved {moved} m in 2 s");
}
