//! Fleet files: any text gives a fleet or an error, never a panic.
#![no_main]

use std::path::Path;

use coflyers_wire::fleet::FleetFile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = FleetFile::from_str(text, Path::new("/nonexistent/fuzz/fleet.toml"));
});
