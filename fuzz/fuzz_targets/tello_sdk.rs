//! Tello SDK text: state strings and command replies never panic on any bytes.
#![no_main]

use coflyers_bridge_tello::sdk::{decode_reply, looks_like_state, parse_state};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = looks_like_state(data);
    let _ = parse_state(data);
    let _ = decode_reply(data);
});
