//! Behaviour of the authenticated UDP links beyond the shared conformance suite, over real
//! loopback sockets: address allow-list, reflection, wrong key, batch splitting, restart,
//! construction errors.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use coflyers_wire::clock::unix_ns;
use coflyers_wire::frame::{Key, MAX_FRAME_LEN, Sealer};
use coflyers_wire::link::{
    BridgeLink, CommanderLink, LinkError, LinkStats, LinkTiming, PeerStatus,
};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState, Heartbeat, MAX_FLEET_DRONES};
use coflyers_wire::udp::{
    BRIDGE_ROLE_BIT, COMMANDS_PER_DATAGRAM, FramedBridgeLink, FramedCommanderLink,
    MAX_DATAGRAM_BYTES, STATES_PER_DATAGRAM,
};

fn key(b: u8) -> Key {
    Key::from_bytes(&[b; 40]).expect("key")
}

fn loopback() -> UdpSocket {
    UdpSocket::bind("127.0.0.1:0").expect("bind")
}

fn addr(s: &UdpSocket) -> SocketAddr {
    s.local_addr().expect("addr")
}

fn state(drone: u32, k: u32) -> DroneState {
    DroneState {
        drone,
        flags: k,
        stamp_ns: unix_ns(),
        position_m: [k as f64, 0.0, 1.0],
        ..Default::default()
    }
}

/// Polls until `done(stats)` or 10 s; returns the states handed over.
fn poll_until(
    c: &mut FramedCommanderLink,
    mut done: impl FnMut(&LinkStats, &[DroneState]) -> bool,
) -> Vec<DroneState> {
    let mut got = Vec::new();
    let t0 = Instant::now();
    loop {
        c.poll(unix_ns(), &mut |s| got.push(*s)).expect("poll");
        if done(&c.stats(), &got) {
            return got;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "timed out: {:?}",
            c.stats()
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn seal_states(sealer: &mut Sealer, states: &[DroneState]) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_FRAME_LEN];
    sealer
        .seal_states(states, unix_ns(), &mut buf)
        .expect("seal")
        .to_vec()
}

#[test]
fn datagrams_from_other_addresses_are_foreign_even_when_genuine() {
    let (cs, bs) = (loopback(), loopback());
    let ca = addr(&cs);
    let mut c = FramedCommanderLink::from_std(cs, addr(&bs), key(1), &[1], LinkTiming::default())
        .expect("commander");
    let intruder = loopback();
    let mut sealer = Sealer::new(key(1), BRIDGE_ROLE_BIT | 9);
    intruder
        .send_to(&seal_states(&mut sealer, &[state(1, 1)]), ca)
        .expect("send");
    let got = poll_until(&mut c, |st, _| st.foreign >= 1);
    assert!(got.is_empty());
    assert_eq!(
        c.peer(unix_ns()),
        PeerStatus::Waiting,
        "an intruder is no sign of life"
    );
    assert_eq!(c.stats().accepted, 0);
}

#[test]
fn reflected_frames_and_wrong_direction_are_foreign() {
    let (cs, bs) = (loopback(), loopback());
    let ca = addr(&cs);
    let mut c = FramedCommanderLink::from_std(cs, addr(&bs), key(1), &[1], LinkTiming::default())
        .expect("commander");
    // A commander-role heartbeat (e.g. the commander's own, reflected) from the bridge's
    // address must not count as the bridge being alive.
    let mut as_commander = Sealer::new(key(1), 5);
    let mut buf = vec![0u8; MAX_FRAME_LEN];
    let hb = Heartbeat::default();
    let f = as_commander
        .seal_heartbeat(&hb, unix_ns(), &mut buf)
        .expect("seal")
        .to_vec();
    bs.send_to(&f, ca).expect("send");
    // A bridge-role frame of the wrong kind (commands sent to the commander).
    let mut as_bridge = Sealer::new(key(1), BRIDGE_ROLE_BIT | 5);
    let f = as_bridge
        .seal_commands(&[Default::default()], unix_ns(), &mut buf)
        .expect("seal")
        .to_vec();
    bs.send_to(&f, ca).expect("send");
    poll_until(&mut c, |st, _| st.foreign >= 2);
    assert_eq!(c.stats().heartbeats, 0);
    assert_eq!(c.peer(unix_ns()), PeerStatus::Waiting);
}

#[test]
fn a_bridge_with_the_wrong_key_is_forged_and_never_alive() {
    let (cs, bs) = (loopback(), loopback());
    let (ca, ba) = (addr(&cs), addr(&bs));
    let t = LinkTiming::default();
    let mut c = FramedCommanderLink::from_std(cs, ba, key(1), &[1], t).expect("commander");
    let mut b = FramedBridgeLink::from_std(bs, ca, key(2), &[1], t).expect("bridge");
    b.send(&[state(1, 1)], unix_ns()).expect("send");
    b.heartbeat(unix_ns()).expect("heartbeat");
    let got = poll_until(&mut c, |st, _| st.forged >= 2);
    assert!(got.is_empty());
    assert_eq!(c.peer(unix_ns()), PeerStatus::Waiting);
}

#[test]
fn batches_are_split_below_the_mtu_and_arrive_in_order() {
    let (cs, bs) = (loopback(), loopback());
    let (ca, ba) = (addr(&cs), addr(&bs));
    let t = LinkTiming::default();
    let mut c = FramedCommanderLink::from_std(cs, ba, key(1), &[1, 2], t).expect("commander");
    let mut b = FramedBridgeLink::from_std(bs, ca, key(1), &[1, 2], t).expect("bridge");
    let n = 2 * MAX_FLEET_DRONES + 2;
    let mut states: Vec<DroneState> = (0..n as u32).map(|k| state(1 + k % 2, k)).collect();
    // Worst-case varints: the largest encodings.
    for s in &mut states {
        s.stamp_ns = u64::MAX;
    }
    b.send(&states, unix_ns()).expect("send");
    assert_eq!(b.stats().sent, n as u64);
    let got = poll_until(&mut c, |_, g| g.len() >= n);
    assert_eq!(got.len(), n);
    assert!(
        got.iter().enumerate().all(|(k, s)| s.flags == k as u32),
        "order kept"
    );
    assert_eq!(c.stats().received as usize, n.div_ceil(STATES_PER_DATAGRAM));

    // Every datagram fits the MTU budget (captured by a plain socket as the peer).
    let capture = loopback();
    capture
        .set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let mut b =
        FramedBridgeLink::from_std(loopback(), addr(&capture), key(1), &[1, 2], t).expect("bridge");
    b.send(&states, unix_ns()).expect("send");
    let mut c2 = FramedCommanderLink::from_std(loopback(), addr(&capture), key(1), &[1, 2], t)
        .expect("commander");
    let commands: Vec<DroneCommand> = (0..n as u32)
        .map(|k| DroneCommand {
            drone: 1,
            kind: CommandKind::FULL_STATE,
            tick: u64::MAX - k as u64,
            stamp_ns: u64::MAX,
            values: [f64::MAX; 16],
        })
        .collect();
    c2.send(&commands, unix_ns()).expect("send");
    let frames = n.div_ceil(STATES_PER_DATAGRAM) + n.div_ceil(COMMANDS_PER_DATAGRAM);
    let mut buf = vec![0u8; 70_000];
    for _ in 0..frames {
        let (len, _) = capture.recv_from(&mut buf).expect("datagram");
        assert!(len <= MAX_DATAGRAM_BYTES, "{len} bytes");
    }
}

#[test]
fn a_restarted_bridge_on_the_same_address_is_accepted() {
    let (cs, bs) = (loopback(), loopback());
    let (ca, ba) = (addr(&cs), addr(&bs));
    let t = LinkTiming::default();
    let mut c = FramedCommanderLink::from_std(cs, ba, key(1), &[1], t).expect("commander");
    let mut b = FramedBridgeLink::from_std(bs, ca, key(1), &[1], t).expect("bridge");
    b.send(&[state(1, 1)], unix_ns()).expect("send");
    poll_until(&mut c, |st, _| st.accepted >= 1);
    drop(b);
    let mut b = FramedBridgeLink::bind(ba, ca, key(1), &[1], t).expect("rebind");
    b.send(&[state(1, 2)], unix_ns()).expect("send");
    let got = poll_until(&mut c, |st, _| st.accepted >= 2);
    assert_eq!(got[0].flags, 2);
    assert_eq!(
        c.stats().replayed,
        0,
        "the new sequence starts ahead of the old window"
    );
}

#[test]
fn construction_and_send_errors_name_the_place() {
    let taken = loopback();
    let t = LinkTiming::default();
    let peer: SocketAddr = "127.0.0.1:9".parse().expect("addr");
    let e = FramedCommanderLink::bind(addr(&taken), peer, key(1), &[1], t)
        .err()
        .expect("port in use");
    assert!(matches!(e, LinkError::Io { .. }));
    assert!(e.to_string().contains(&addr(&taken).to_string()), "{e}");
    let too_many: Vec<u32> = (0..=MAX_FLEET_DRONES as u32).collect();
    let e = FramedBridgeLink::from_std(loopback(), peer, key(1), &too_many, t)
        .err()
        .expect("too many");
    assert!(
        matches!(
            e,
            LinkError::TooMany {
                count: 65,
                capacity: 64
            }
        ),
        "{e}"
    );
    let mut b = FramedBridgeLink::from_std(loopback(), peer, key(1), &[1], t).expect("bridge");
    let e = b
        .send(&[state(1, 0), state(5, 0)], unix_ns())
        .expect_err("unknown drone");
    assert!(matches!(e, LinkError::UnknownDrone { drone: 5, .. }), "{e}");
    assert!(e.to_string().contains("udp (authenticated) bridge"), "{e}");
    assert_eq!(b.stats().sent, 0, "nothing sent for a refused batch");
}
