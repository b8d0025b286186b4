//! STL bytes, as `[[map.model]] stl = "…"` reads them: parsing, then (for a mesh that parses)
//! the whole model pipeline of a map: outward normals, placement, the face index, shills.
#![no_main]

use coflyers_sim::map::Map;
use coflyers_sim::scenario::{MapParams, ModelParams};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz.stl");
    if coflyers_sim::map::stl::parse_stl(data, path).is_err() {
        return;
    }
    // The map reads the model from a file: one per process, in memory-backed /dev/shm.
    let file = std::env::temp_dir().join(format!("coflyers-fuzz-{}.stl", std::process::id()));
    if std::fs::write(&file, data).is_err() {
        return;
    }
    let params = MapParams {
        model: vec![ModelParams::new(&file, [0.0, 0.0, 1.0])],
        ..MapParams::default()
    };
    let _ = Map::from_params(&params);
});
