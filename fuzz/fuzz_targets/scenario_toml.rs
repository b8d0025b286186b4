//! A scenario TOML through the loader: spans, overrides, expressions, validation.
#![no_main]

use coflyers_sim::scenario::{Override, load_str};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // The first line may be an override (`key=value`), so overrides are fuzzed too.
    let (first, rest) = text.split_once('\n').unwrap_or(("", text));
    let overrides: Vec<Override> = Override::parse(first).into_iter().collect();
    let _ = load_str(rest, None, &overrides);
});
