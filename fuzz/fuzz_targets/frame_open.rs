//! The authenticated frame: opening arbitrary datagrams never panics (the MAC check comes
//! first, so the fuzzer mostly exercises the header checks; the body decoder is reached
//! through the `frame_body` seeds, which are sealed with this key).
#![no_main]

use coflyers_wire::frame::{Key, Opener};
use coflyers_wire::link::LinkTiming;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let key = Key::from_bytes(b"coflyers fuzz key, 32 bytes long!!").expect("key");
    let mut opener = Opener::new(key, &LinkTiming::default());
    // Any time: the age check must not overflow either.
    let now = data
        .get(..8)
        .map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap()));
    let _ = opener.open(data, now);
});
