//! A CoFlyers `parameters.xml` through `coflyers import`: XML, MATLAB expressions, mapping,
//! and the generated scenario's loading.
#![no_main]

use coflyers_sim::import::{ImportOptions, import_str};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = import_str(text, "fuzz.xml", &ImportOptions::default());
    }
});
