//! The CoFlyers UDP package decoder: never panics; what decodes re-encodes to a package that
//! decodes to the same value.
#![no_main]

use coflyers_wire::package::codec::{MAX_DATAGRAM_LEN, decode, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(p) = decode(data) else { return };
    let mut out = [0u8; MAX_DATAGRAM_LEN];
    let n = encode(&p, &mut out).expect("a decoded package re-encodes");
    let q = decode(&out[..n]).expect("a re-encoded package decodes");
    assert_eq!(p.seq, q.seq);
    assert_eq!(p.message_type(), q.message_type());
    assert_eq!(p.len, q.len);
    let (a, b) = (&p.payload[..p.len as usize], &q.payload[..q.len as usize]);
    assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
});
