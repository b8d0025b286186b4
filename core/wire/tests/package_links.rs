//! Our two CoFlyers package links against each other and against raw datagrams, through real
//! loopback sockets: routing, units, battery merging, the replay window, liveness, busy ports.

use std::net::{SocketAddr, UdpSocket as StdUdp};
use std::time::{Duration, Instant};

use coflyers_wire::clock::unix_ns;
use coflyers_wire::link::{
    BridgeLink, CommanderLink, LinkError, LinkStats, LinkTiming, PeerStatus,
};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};
use coflyers_wire::package::codec::{MAX_DATAGRAM_LEN, MessageType, Package, encode};
use coflyers_wire::package::{
    AngleUnit, BatteryUnit, CoflyersBridgeLink, CoflyersCommanderLink, CoflyersUdpConfig, PortPlan,
};

const WAIT: Duration = Duration::from_secs(10);

/// A free port plan (10000..19700, below the ephemeral range) for `n` drones, derived from the test name and the process id.
fn free_plan(case: &str, n: u32) -> PortPlan {
    let mut h: u32 = 2166136261;
    for b in case.bytes() {
        h = (h ^ b as u32).wrapping_mul(16777619);
    }
    h ^= std::process::id().wrapping_mul(2654435761);
    for attempt in 0..500u32 {
        let slot = h.wrapping_add(attempt.wrapping_mul(7919)) % 2400;
        let state_base = 10000 + (slot * 4) as u16;
        let top = 2 * n as u16 + 2;
        let held: Result<Vec<StdUdp>, _> = (0..2 * top)
            .map(|k| StdUdp::bind(("127.0.0.1", state_base + k)))
            .collect();
        if held.is_ok() {
            return PortPlan {
                state_base,
                battery_base: state_base + top,
            };
        }
    }
    panic!("{case}: no free port range found");
}

fn config(plan: PortPlan) -> CoflyersUdpConfig {
    CoflyersUdpConfig {
        ports: plan,
        ..CoflyersUdpConfig::loopback()
    }
}

fn timing(peer_timeout_s: f64) -> LinkTiming {
    LinkTiming {
        peer_timeout_s,
        ..LinkTiming::default()
    }
}

fn pair(
    case: &str,
    drones: &[u32],
    tweak: impl Fn(&mut CoflyersUdpConfig),
) -> (CoflyersCommanderLink, CoflyersBridgeLink, PortPlan) {
    let plan = free_plan(case, drones.iter().max().map_or(1, |m| m + 1));
    let mut cfg = config(plan);
    tweak(&mut cfg);
    let c = CoflyersCommanderLink::bind(&cfg, drones, timing(60.0)).expect("commander bind");
    let b = CoflyersBridgeLink::bind(&cfg, drones, timing(60.0)).expect("bridge bind");
    (c, b, plan)
}

fn poll_c(
    link: &mut CoflyersCommanderLink,
    now: u64,
    done: impl Fn(&LinkStats) -> bool,
) -> Vec<DroneState> {
    let mut got = Vec::new();
    let t0 = Instant::now();
    loop {
        link.poll(now, &mut |s| got.push(*s)).expect("poll");
        if done(&link.stats()) {
            return got;
        }
        assert!(t0.elapsed() < WAIT, "not reached: {:?}", link.stats());
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn poll_b(
    link: &mut CoflyersBridgeLink,
    now: u64,
    done: impl Fn(&LinkStats) -> bool,
) -> Vec<DroneCommand> {
    let mut got = Vec::new();
    let t0 = Instant::now();
    loop {
        link.poll(now, &mut |c| got.push(*c)).expect("poll");
        if done(&link.stats()) {
            return got;
        }
        assert!(t0.elapsed() < WAIT, "not reached: {:?}", link.stats());
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn state(drone: u32, k: u32, battery_frac: f64) -> DroneState {
    let f = |x: f64| x as f32 as f64;
    DroneState {
        drone,
        flags: 0,
        stamp_ns: 0,
        position_m: [f(drone as f64 + 0.1), f(k as f64 * 0.5), 1.5],
        velocity_mps: [0.25, -0.5, f(0.1 * k as f64)],
        acceleration_mps2: [0.0, 0.0, f(9.81)],
        attitude_rad: [f(0.3), f(-0.1), f(0.05)],
        battery_frac,
    }
}

fn raw(ty: MessageType, seq: u8, sys: u8, values: &[f32]) -> Vec<u8> {
    let p = Package::new(ty, seq, sys, values, 1.0).expect("package");
    let mut out = [0u8; MAX_DATAGRAM_LEN];
    let n = encode(&p, &mut out).expect("encode");
    out[..n].to_vec()
}

fn state_addr(plan: PortPlan, drone: u32) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], plan.commander_state_port(drone).unwrap()))
}

fn battery_addr(plan: PortPlan, drone: u32) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], plan.commander_battery_port(drone).unwrap()))
}

#[test]
fn busy_port_is_an_error_naming_drone_and_port() {
    let plan = free_plan("busy_port", 3);
    let cfg = config(plan);
    let port = plan.commander_state_port(2).unwrap();
    let squatter = StdUdp::bind(("127.0.0.1", port)).expect("squat");
    let err = CoflyersCommanderLink::bind(&cfg, &[0, 1, 2], timing(1.0))
        .err()
        .expect("busy port must fail");
    let text = err.to_string();
    assert!(matches!(err, LinkError::Io { .. }), "{text}");
    assert!(
        text.contains("drone 2") && text.contains(&port.to_string()),
        "{text}"
    );
    drop(squatter);

    let port = plan.commander_battery_port(1).unwrap();
    let squatter = StdUdp::bind(("127.0.0.1", port)).expect("squat");
    let text = CoflyersCommanderLink::bind(&cfg, &[0, 1], timing(1.0))
        .err()
        .expect("busy battery port")
        .to_string();
    assert!(
        text.contains("drone 1") && text.contains(&port.to_string()),
        "{text}"
    );
    drop(squatter);

    // No SO_REUSEADDR: a second commander (or bridge) on the same plan is refused.
    let first = CoflyersCommanderLink::bind(&cfg, &[0, 1], timing(1.0)).expect("first");
    assert!(CoflyersCommanderLink::bind(&cfg, &[1], timing(1.0)).is_err());
    let bridge = CoflyersBridgeLink::bind(&cfg, &[0, 1], timing(1.0)).expect("bridge");
    let text = CoflyersBridgeLink::bind(&cfg, &[1], timing(1.0))
        .err()
        .expect("busy command port")
        .to_string();
    let port = plan.bridge_command_port(1).unwrap();
    assert!(
        text.contains("drone 1") && text.contains(&port.to_string()),
        "{text}"
    );
    drop((first, bridge));
}

#[test]
fn bad_drone_lists_are_refused() {
    let cfg = config(free_plan("bad_lists", 2));
    let t = timing(1.0);
    let dup = CoflyersCommanderLink::bind(&cfg, &[1, 1], t)
        .err()
        .expect("dup");
    assert!(dup.to_string().contains("listed twice"), "{dup}");
    let big = CoflyersCommanderLink::bind(&cfg, &[256], t)
        .err()
        .expect("256");
    assert!(big.to_string().contains("256"), "{big}");
    let many: Vec<u32> = (0..65).collect();
    assert!(matches!(
        CoflyersBridgeLink::bind(&cfg, &many, t),
        Err(LinkError::TooMany { count: 65, .. })
    ));
    let high = PortPlan {
        state_base: 65530,
        battery_base: 1000,
    };
    let err = CoflyersCommanderLink::bind(&config(high), &[3], t)
        .err()
        .expect("overflow");
    assert!(err.to_string().contains("drone 3"), "{err}");
}

#[test]
fn states_flow_with_battery_merged_newest_first() {
    let (mut c, mut b, _) = pair("states_battery", &[0, 4], |_| {});
    let now = unix_ns();
    b.send(&[state(0, 1, 0.5), state(4, 1, f64::NAN)], now)
        .expect("send");
    // 2 states + 1 battery (drone 4's is unknown, so not sent).
    assert_eq!(b.stats().sent, 2);
    let got = poll_c(&mut c, now, |st| st.received == 3 && st.accepted == 2);
    let s0 = got.iter().find(|s| s.drone == 0).expect("drone 0");
    let want = DroneState {
        stamp_ns: now,
        ..state(0, 1, 0.0)
    };
    assert_eq!(
        DroneState {
            battery_frac: 0.0,
            ..*s0
        },
        want
    );
    assert!(s0.battery_frac.is_nan() || s0.battery_frac == 0.5);
    b.send(&[state(0, 2, 0.25)], now).expect("send");
    let got = poll_c(&mut c, now, |st| st.received == 5 && st.accepted == 3);
    assert!(got[0].battery_frac == 0.5 || got[0].battery_frac == 0.25);
    // Unknown battery in the next state: the newest received one is kept.
    b.send(&[state(0, 3, f64::NAN)], now).expect("send");
    let got = poll_c(&mut c, now, |st| st.accepted == 4);
    assert_eq!(got[0].battery_frac, 0.25);
    assert_eq!(got[0].position_m[1], 1.5);
    // Flags do not cross the original protocol; a pose-invalid state is not sent at all.
    let mut lost = state(0, 4, 0.25);
    lost.flags = DroneState::FLAG_POSE_INVALID;
    let sent = b.stats().sent;
    b.send(&[lost], now).expect("send");
    assert_eq!(b.stats().sent, sent);
    assert_eq!(c.stats().rejected(), 0);
}

#[test]
fn tello_units_round_trip() {
    let (mut c, mut b, _) = pair("tello_units", &[2], |cfg| {
        cfg.angles = AngleUnit::Degrees;
        cfg.battery = BatteryUnit::Percent;
    });
    let now = unix_ns();
    let sent = state(2, 1, 0.75);
    b.send(&[sent], now).expect("send");
    let got = poll_c(&mut c, now, |st| st.accepted == 1);
    for (g, s) in got[0].attitude_rad.iter().zip(&sent.attitude_rad) {
        assert!((g - s).abs() < 1e-6, "{g} vs {s}");
    }
    let mut cmd = DroneCommand {
        drone: 2,
        kind: CommandKind::POSITION,
        ..DroneCommand::default()
    };
    cmd.values[..4].copy_from_slice(&[1.0, 2.0, 3.0, 1.25]);
    c.send(&[cmd], now).expect("send");
    let got = poll_b(&mut b, now, |st| st.accepted == 1);
    assert_eq!(&got[0].values[..3], &[1.0, 2.0, 3.0]);
    assert!((got[0].values[3] - 1.25).abs() < 1e-6);
}

#[test]
fn commands_flow_and_emergency_is_land_zero() {
    let (mut c, mut b, _) = pair("commands_flow", &[1, 3], |_| {});
    let now = unix_ns();
    let mut cmds = Vec::new();
    for (drone, kind) in [
        (1, CommandKind::VELOCITY_HORIZONTAL),
        (3, CommandKind::EMERGENCY),
    ] {
        let mut c = DroneCommand {
            drone,
            kind,
            tick: 7,
            stamp_ns: now,
            values: [0.0; 16],
        };
        c.values[..4].copy_from_slice(&[0.5, -0.25, 1.5, 0.125]);
        cmds.push(c);
    }
    // A drone this link does not serve is skipped (the batch may hold other fleets).
    cmds.push(DroneCommand {
        drone: 9,
        kind: CommandKind::HOVER,
        ..DroneCommand::default()
    });
    c.send(&cmds, now).expect("send");
    assert_eq!(c.stats().sent, 2);
    let got = poll_b(&mut b, now + 5, |st| st.accepted == 2);
    let v = got.iter().find(|c| c.drone == 1).expect("drone 1");
    assert_eq!(v.kind, CommandKind::VELOCITY_HORIZONTAL);
    assert_eq!(&v.values[..4], &[0.5, -0.25, 1.5, 0.125]);
    assert_eq!(v.stamp_ns, now + 5, "stamped with the receive time");
    let e = got.iter().find(|c| c.drone == 3).expect("drone 3");
    assert_eq!(e.kind, CommandKind::LAND);
    assert_eq!(e.values, [0.0; 16]);
    assert_eq!(b.peer(now + 5), PeerStatus::Alive);

    // An unknown kind is refused with an error, the rest of the batch still goes out.
    let bad = DroneCommand {
        drone: 1,
        kind: CommandKind(99),
        ..DroneCommand::default()
    };
    let good = DroneCommand {
        drone: 3,
        kind: CommandKind::HOVER,
        ..DroneCommand::default()
    };
    let err = c.send(&[bad, good], now).expect_err("unknown kind");
    assert!(err.to_string().contains("drone 1"), "{err}");
    let got = poll_b(&mut b, now, |st| st.accepted == 3);
    assert_eq!(got[0].kind, CommandKind::HOVER);
}

#[test]
fn port_and_type_checks() {
    let (mut c, _b, plan) = pair("port_type", &[0], |_| {});
    let now = unix_ns();
    let inj = StdUdp::bind("127.0.0.1:0").expect("injector");
    let s12: Vec<f32> = (0..12).map(|k| k as f32).collect();
    // BATTERY on the state port, STATE_12 on the battery port, a command on the state port.
    inj.send_to(
        &raw(MessageType::BATTERY, 1, 0, &[50.0]),
        state_addr(plan, 0),
    )
    .unwrap();
    inj.send_to(
        &raw(MessageType::STATE_12, 1, 0, &s12),
        battery_addr(plan, 0),
    )
    .unwrap();
    inj.send_to(&raw(MessageType::HOVER, 1, 0, &[0.0]), state_addr(plan, 0))
        .unwrap();
    // Wrong system id.
    inj.send_to(&raw(MessageType::STATE_12, 1, 5, &s12), state_addr(plan, 0))
        .unwrap();
    let got = poll_c(&mut c, now, |st| st.rejected() == 4);
    assert!(got.is_empty());
    let st = c.stats();
    assert_eq!((st.invalid, st.foreign, st.accepted), (3, 1, 0), "{st:?}");
    // From another address: foreign, even when it is a perfect package.
    if let Ok(spoof) = StdUdp::bind("127.0.0.2:0") {
        spoof
            .send_to(&raw(MessageType::STATE_12, 1, 0, &s12), state_addr(plan, 0))
            .unwrap();
        let got = poll_c(&mut c, now, |st| st.foreign == 2);
        assert!(got.is_empty());
    }
    // None of that moved the window: seq 1 from the right peer is accepted now.
    inj.send_to(&raw(MessageType::STATE_12, 1, 0, &s12), state_addr(plan, 0))
        .unwrap();
    let got = poll_c(&mut c, now, |st| st.accepted == 1);
    assert_eq!(got[0].position_m, [0.0, 1.0, 2.0]);
}

#[test]
fn replay_window_and_restart_after_silence() {
    let plan = free_plan("replay_window", 1);
    let mut c = CoflyersCommanderLink::bind(&config(plan), &[0], timing(0.5)).expect("bind");
    let inj = StdUdp::bind("127.0.0.1:0").expect("injector");
    let s12: Vec<f32> = (0..12).map(|k| k as f32).collect();
    let to = state_addr(plan, 0);
    let mut now = unix_ns();
    assert_eq!(c.peer(now), PeerStatus::Waiting);
    let first = raw(MessageType::STATE_12, 250, 0, &s12);
    inj.send_to(&first, to).unwrap();
    poll_c(&mut c, now, |st| st.accepted == 1);
    assert_eq!(c.peer(now), PeerStatus::Alive);
    // Duplicate, older, and 128 ahead (ambiguous) are replays.
    inj.send_to(&first, to).unwrap();
    inj.send_to(&raw(MessageType::STATE_12, 249, 0, &s12), to)
        .unwrap();
    inj.send_to(
        &raw(MessageType::STATE_12, 250u8.wrapping_add(128), 0, &s12),
        to,
    )
    .unwrap();
    let got = poll_c(&mut c, now, |st| st.replayed == 3);
    assert!(got.is_empty());
    // Forward across the wrap, skipping some (loss is fine).
    inj.send_to(&raw(MessageType::STATE_12, 2, 0, &s12), to)
        .unwrap();
    inj.send_to(&raw(MessageType::STATE_12, 3, 0, &s12), to)
        .unwrap();
    let got = poll_c(&mut c, now, |st| st.accepted == 3);
    assert_eq!(got.len(), 2);
    // Silence beyond peer_timeout_s: Lost, and a restarted bridge (seq from 1) is accepted.
    now += 600_000_000;
    assert_eq!(c.peer(now), PeerStatus::Lost);
    inj.send_to(&raw(MessageType::STATE_12, 1, 0, &s12), to)
        .unwrap();
    poll_c(&mut c, now, |st| st.accepted == 4);
    assert_eq!(c.peer(now), PeerStatus::Alive);
    assert_eq!(c.stats().replayed, 3);
}

#[test]
fn bridge_rejects_foreign_and_replayed_commands() {
    let (_c, mut b, plan) = pair("bridge_rejects", &[0], |_| {});
    let now = unix_ns();
    let to = SocketAddr::from(([127, 0, 0, 1], plan.bridge_command_port(0).unwrap()));
    let inj = StdUdp::bind("127.0.0.1:0").expect("injector");
    let land = raw(MessageType::LAND, 9, 0, &[0.0]);
    inj.send_to(&land, to).unwrap();
    inj.send_to(&land, to).unwrap();
    inj.send_to(&raw(MessageType::LAND, 10, 1, &[0.0]), to)
        .unwrap();
    inj.send_to(&raw(MessageType::BATTERY, 11, 0, &[1.0]), to)
        .unwrap();
    inj.send_to(&[0xfa, 0x04, 12, 0, 0, 4], to).unwrap();
    let got = poll_b(&mut b, now, |st| st.received == 5);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].kind, CommandKind::LAND);
    let st = b.stats();
    assert_eq!(
        (
            st.accepted,
            st.replayed,
            st.foreign,
            st.invalid,
            st.malformed
        ),
        (1, 1, 1, 1, 1),
        "{st:?}"
    );
}

/// The stream of issue 16 item 3: the real bridge link sends states 10 ms apart, the
/// commander link receives them; an attacker on the peer's address injects raw packages.
struct Stream {
    c: CoflyersCommanderLink,
    b: CoflyersBridgeLink,
    inj: StdUdp,
    to: SocketAddr,
    base_ns: u64,
    sent: u32,
    real: u32,
    forged_seen: u32,
}

const FORGED_X: f64 = -999.0;

impl Stream {
    fn new(case: &str) -> Stream {
        let (c, b, plan) = pair(case, &[0], |_| {});
        Stream {
            c,
            b,
            inj: StdUdp::bind("127.0.0.1:0").expect("injector"),
            to: state_addr(plan, 0),
            base_ns: unix_ns(),
            sent: 0,
            real: 0,
            forged_seen: 0,
        }
    }

    fn at(&self, k: u32) -> u64 {
        self.base_ns + u64::from(k) * 10_000_000
    }

    fn collect(&mut self, states: Vec<DroneState>) {
        for s in states {
            if s.position_m[0] == FORGED_X {
                self.forged_seen += 1;
            } else {
                self.real += 1;
            }
        }
    }

    /// Sends real package `k` (sequence k + 1 on the wire) and waits until it is judged.
    fn real(&mut self) {
        let k = self.sent;
        let now = self.at(k);
        self.b.send(&[state(0, k, 0.5)], now).expect("send");
        self.sent += 1;
        let want = self.c.stats().received + 1;
        let got = poll_c(&mut self.c, now, |st| st.received >= want);
        self.collect(got);
    }

    /// Injects a forged STATE_12 with this sequence and timestamp and waits until judged.
    fn forge(&mut self, seq: u8, timestamp: f64) {
        let mut values: Vec<f32> = (0..12).map(|k| k as f32).collect();
        values[0] = FORGED_X as f32;
        let p = Package::new(MessageType::STATE_12, seq, 0, &values, timestamp).expect("package");
        let mut out = [0u8; MAX_DATAGRAM_LEN];
        let n = encode(&p, &mut out).expect("encode");
        self.inj.send_to(&out[..n], self.to).unwrap();
        let want = self.c.stats().received + 1;
        let now = self.at(self.sent);
        let got = poll_c(&mut self.c, now, |st| st.received >= want);
        self.collect(got);
    }

    fn stamp(&self, k: u32) -> f64 {
        coflyers_wire::package::convert::epoch_seconds(self.at(k))
    }
}

/// A package recorded 180 packages earlier used to be accepted (the pose jumped back) and then
/// the real stream was dropped as "replayed" for 25 packages.
#[test]
fn a_package_replayed_from_180_earlier_is_refused_and_drops_nothing_real() {
    let mut s = Stream::new("replay_180");
    for _ in 0..300 {
        s.real();
    }
    for j in 0..5u32 {
        // Exactly what the bridge sent 180 packages ago: its sequence and its timestamp.
        let k = s.sent - 180 + j;
        s.forge((k + 1) as u8, s.stamp(k));
        s.real();
    }
    for _ in 0..100 {
        s.real();
    }
    assert_eq!(s.forged_seen, 0, "a replayed pose reached the commander");
    assert_eq!(
        s.real,
        s.sent,
        "real packages were dropped: {:?}",
        s.c.stats()
    );
    assert_eq!(s.c.stats().replayed, 5);
}

/// One forged package with sequence +100 used to inject a pose and blank the real stream for
/// 0.44 s.
#[test]
fn one_forged_package_far_ahead_neither_lands_nor_silences_the_real_sender() {
    let mut s = Stream::new("forged_ahead");
    for _ in 0..50 {
        s.real();
    }
    let next_seq = (s.sent + 1) as u8;
    s.forge(next_seq.wrapping_add(100), s.stamp(s.sent));
    for _ in 0..100 {
        s.real();
    }
    assert_eq!(s.forged_seen, 0);
    assert_eq!(s.real, s.sent, "{:?}", s.c.stats());
    assert_eq!(s.c.stats().replayed, 1);
}

/// A forgery that fits the window (the next sequence, a timestamp far ahead) is accepted —
/// the link is unauthenticated — but costs the real sender at most RESYNC_PACKAGES − 1.
#[test]
fn a_forged_package_inside_the_window_costs_the_real_sender_at_most_the_resync_count() {
    use coflyers_wire::package::window::RESYNC_PACKAGES;
    let mut s = Stream::new("forged_inside");
    for _ in 0..50 {
        s.real();
    }
    s.forge((s.sent + 1) as u8, 1e18);
    for _ in 0..100 {
        s.real();
    }
    assert_eq!(s.forged_seen, 1);
    let lost = s.sent - s.real;
    assert!(lost < RESYNC_PACKAGES, "{lost} real packages dropped");
}
