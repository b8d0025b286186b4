//! The CRTP codec: strict on every length, never panicking on any bytes.

use coflyers_bridge_crazyflie::commands;
use coflyers_bridge_crazyflie::crtp::{DecodeError, MAX_PAYLOAD, Packet, port};
use coflyers_bridge_crazyflie::message::{Incoming, decode};
use coflyers_bridge_crazyflie::state::charge_from_voltage;

#[test]
fn packet_lengths_are_checked() {
    assert_eq!(Packet::decode(&[]), Err(DecodeError::Empty));
    assert_eq!(Packet::decode(&[0u8; 32]), Err(DecodeError::TooLong(32)));
    let pk = Packet::decode(&[0x5E, 1, 2]).expect("a log packet");
    assert_eq!(
        (pk.port, pk.channel, pk.payload()),
        (port::LOG, 2, &[1u8, 2][..])
    );
    assert!(Packet::new(16, 0, &[]).is_none() && Packet::new(0, 4, &[]).is_none());
    assert!(Packet::new(0, 0, &[0; MAX_PAYLOAD + 1]).is_none());
}

#[test]
fn encode_then_decode_is_the_same_packet() {
    let pk = commands::position([1.0, -2.0, 0.5], 90.0);
    let mut buf = [0u8; MAX_PAYLOAD + 1];
    let n = pk.encode(&mut buf);
    assert_eq!(buf[0], 0x7C, "port 7, link bits set, channel 0");
    assert_eq!(Packet::decode(&buf[..n]), Ok(pk));
    assert_eq!(&buf[1..6], &[7, 0, 0, 0x80, 0x3F]);
}

#[test]
fn truncated_answers_are_errors() {
    let cases: &[(u8, u8, &[u8])] = &[
        (port::PLATFORM, 1, &[]),
        (port::PLATFORM, 1, &[0]),
        (port::PLATFORM, 1, &[0, 12, 0]),
        (port::LOG, 0, &[3, 5, 0, 1, 2, 3]),
        (port::LOG, 0, &[2, 0]),
        (port::LOG, 0, &[2, 0, 0, 7, b'a', 0, b'b']),
        (port::LOG, 0, &[2, 0, 0, 7, 0, b'b', 0]),
        (port::LOG, 0, &[2, 0, 0, 7, b'a', 0, b'b', 0, b'c']),
        (port::LOG, 1, &[6, 1]),
        (port::LOG, 1, &[6, 1, 0, 0]),
        (port::LOG, 2, &[1, 0, 0]),
        (port::PARAM, 1, &[1, 0]),
        (port::PARAM, 2, &[1]),
        (port::SUPERVISOR, 0, &[0x8C, 1]),
        (port::SUPERVISOR, 1, &[0x81, 1]),
    ];
    for &(p, ch, payload) in cases {
        let pk = Packet::new(p, ch, payload).unwrap();
        assert!(decode(&pk).is_err(), "{pk:?} decoded");
    }
    let ok = Packet::new(port::LOG, 0, &[2, 4, 0, 7, b'p', b'm', 0, b'v', 0]).unwrap();
    assert_eq!(
        decode(&ok),
        Ok(Incoming::TocItem {
            port: port::LOG,
            id: 4,
            ty: 7,
            group: b"pm",
            name: b"v"
        })
    );
}

#[test]
fn no_bytes_make_the_decoder_panic() {
    // Every header with every payload length 0..=30 of pseudo-random content (a fixed LCG).
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for header in 0..=255u8 {
        for len in 0..=MAX_PAYLOAD {
            for _ in 0..8 {
                let mut bytes = vec![header];
                for _ in 0..len {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    bytes.push((x >> 56) as u8);
                }
                let pk = Packet::decode(&bytes).expect("≤ 31 bytes is a packet");
                let _ = decode(&pk);
            }
        }
    }
}

#[test]
fn quaternion_compression_matches_the_firmware_format() {
    // identity: largest = w (index 3), the rest 0
    assert_eq!(commands::compress_quaternion([0.0, 0.0, 0.0, 1.0]), 3 << 30);
    // 90° about z: x = y = 0, z = w = √½; ties keep the first largest (z, index 2)
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let c = commands::compress_quaternion([0.0, 0.0, s, s]);
    assert_eq!(c >> 30, 2);
    assert_eq!(c & 0x3FF, 511, "w = √½ is the full 9-bit magnitude");
    // q and -q are the same rotation and the same code
    assert_eq!(
        commands::compress_quaternion([0.1, -0.2, 0.3, 0.9]),
        commands::compress_quaternion([-0.1, 0.2, -0.3, -0.9])
    );
}

#[test]
fn battery_charge_curve() {
    assert_eq!(charge_from_voltage(2.9), 0.0);
    assert_eq!(charge_from_voltage(f32::NAN), 0.0);
    assert!((charge_from_voltage(3.92) - 0.5).abs() < 1e-6);
    assert_eq!(charge_from_voltage(4.3), 1.0);
    assert!(charge_from_voltage(3.80) > 0.1 && charge_from_voltage(3.80) < 0.2);
}
