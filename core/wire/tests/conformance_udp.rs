//! The link conformance suite over our authenticated UDP framing (real loopback sockets).

#[global_allocator]
static A: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;

mod common;

use std::net::UdpSocket;

use coflyers_wire::frame::{Key, MAX_FRAME_LEN, Sealer};
use coflyers_wire::link::LinkTiming;
use coflyers_wire::udp::{BRIDGE_ROLE_BIT, FramedBridgeLink, FramedCommanderLink};
use common::conformance::{Pair, Transport, conformance_tests};

struct FramedUdp;

fn key() -> Key {
    Key::from_bytes(b"conformance test key, 32+ bytes long").expect("key")
}

impl Transport for FramedUdp {
    const NAME: &'static str = "udp (authenticated)";

    fn pair(
        _case: &str,
        commander_drones: &[u32],
        bridge_drones: &[u32],
        timing: LinkTiming,
    ) -> Pair {
        // Ephemeral loopback ports: parallel tests never collide.
        let cs = UdpSocket::bind("127.0.0.1:0").expect("bind commander");
        let bs = UdpSocket::bind("127.0.0.1:0").expect("bind bridge");
        let (ca, ba) = (
            cs.local_addr().expect("addr"),
            bs.local_addr().expect("addr"),
        );
        let c_raw = cs.try_clone().expect("clone");
        let b_raw = bs.try_clone().expect("clone");
        let commander = FramedCommanderLink::from_std(cs, ba, key(), commander_drones, timing)
            .expect("commander");
        let bridge =
            FramedBridgeLink::from_std(bs, ca, key(), bridge_drones, timing).expect("bridge");
        let mut as_bridge = Sealer::new(key(), BRIDGE_ROLE_BIT | 0x1234);
        let mut as_commander = Sealer::new(key(), 0x1234);
        Pair {
            commander: Box::new(commander),
            bridge: Box::new(bridge),
            // Sent from the peer's own socket, so the address allow-list lets them in.
            inject_to_commander: Some(Box::new(move |b: &[u8]| {
                b_raw.send_to(b, ca).expect("inject");
            })),
            inject_to_bridge: Some(Box::new(move |b: &[u8]| {
                c_raw.send_to(b, ba).expect("inject");
            })),
            genuine_to_commander: Some(Box::new(move |s, now| {
                let mut buf = vec![0u8; MAX_FRAME_LEN];
                as_bridge
                    .seal_states(s, now, &mut buf)
                    .expect("seal")
                    .to_vec()
            })),
            genuine_to_bridge: Some(Box::new(move |c, now| {
                let mut buf = vec![0u8; MAX_FRAME_LEN];
                as_commander
                    .seal_commands(c, now, &mut buf)
                    .expect("seal")
                    .to_vec()
            })),
        }
    }
}

conformance_tests!(FramedUdp);
