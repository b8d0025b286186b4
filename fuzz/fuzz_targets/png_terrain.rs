//! PNG bytes as `[map.terrain] png = "…"` reads them (declared size checked before decoding).
#![no_main]

use coflyers_sim::map::terrain::Terrain;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let file = std::env::temp_dir().join(format!("coflyers-fuzz-{}.png", std::process::id()));
    if std::fs::write(&file, data).is_err() {
        return;
    }
    if let Ok(t) = Terrain::from_png(&file, [0.0, 0.0, 0.0], [1.0, 1.0, 0.01]) {
        // Touch the heights so that a bad size would show up here, not later.
        let _ = t.rows() * t.cols();
    }
});
