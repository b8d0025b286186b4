//! NatNet: the datagram header, a frame of data (versions 3.0, 3.1, 4.0, 4.1) and the server
//! info reply never panic on any bytes. (The bridge ignores NAT_MODELDEF: no decoder to fuzz.)
#![no_main]

use coflyers_mocap::natnet::wire::{
    DecodedFrame, NatNetVersion, decode_frame, decode_server_info, split_header,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, rest)) = data.split_first() else {
        return;
    };
    let _ = decode_server_info(rest);
    let Ok((_, payload)) = split_header(rest, selector & 1 != 0) else {
        return;
    };
    let version = NatNetVersion {
        major: 3 + (selector >> 1) % 2,
        minor: (selector >> 2) % 2,
    };
    let mut out = DecodedFrame::new();
    let _ = decode_frame(payload, version, &mut out);
});
