//! The per-drone logic against the emulator over real UDP: the commander's modes move the
//! drone, mocap poses become extpos, and the drone's own failsafes land it with the right flags.
//! The "mocap" here is the emulator's true pose turned into samples by the test (the NatNet
//! path is the bridge test's).

use std::time::{Duration, Instant};

use coflyers_bridge_crazyflie::drone::{Drone, DroneConfig, Failsafe, Mode};
use coflyers_bridge_crazyflie::transport::UdpTransport;
use coflyers_mocap::BodySample;
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};
use serde_json::{Value, json};

use crate::common::emu::{Emulator, vec3};

const LIMIT: Duration = Duration::from_secs(15);

struct Rig {
    emu: Emulator,
    drones: Vec<Drone<UdpTransport>>,
    mocap: Vec<bool>,
}

fn cmd(drone: u32, kind: CommandKind, values: &[f64]) -> DroneCommand {
    let mut c = DroneCommand {
        drone,
        kind,
        ..DroneCommand::default()
    };
    c.values[..values.len()].copy_from_slice(values);
    c
}

impl Rig {
    fn new(n: usize, extra: &[&str], cfg: impl Fn(&mut DroneConfig)) -> Rig {
        let emu = Emulator::start(n, extra);
        let now = Instant::now();
        let drones = emu
            .cfs
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let mut c = DroneConfig::new(i as u32);
                // generous: a loaded test machine must not trip the mocap failsafe by itself
                c.mocap_land_s = Some(3.0);
                cfg(&mut c);
                Drone::new(c, UdpTransport::open(*a).unwrap(), now)
            })
            .collect();
        Rig {
            emu,
            drones,
            mocap: vec![true; n],
        }
    }

    fn statuses(&self) -> Vec<Value> {
        self.emu.op(json!({"op": "status"}))["cfs"]
            .as_array()
            .unwrap()
            .clone()
    }

    /// One 10 ms tick: inputs, mocap from the emulator's truth, `commands`, update.
    fn tick(&mut self, commands: &[DroneCommand]) -> Vec<Value> {
        let now = Instant::now();
        let st = self.statuses();
        for (i, d) in self.drones.iter_mut().enumerate() {
            d.poll_inputs(now);
            if self.mocap[i] {
                let p = vec3(&st[i]["pos"]);
                let half = st[i]["yaw_deg"].as_f64().unwrap().to_radians() / 2.0;
                let s = BodySample {
                    drone: i as u32,
                    body_id: i as i32,
                    position_m: p,
                    orientation_wxyz: [half.cos(), 0.0, 0.0, half.sin()],
                    tracking_valid: true,
                    frame_number: 0,
                    latency_s: f64::NAN,
                    received_mono_ns: 0,
                };
                d.on_mocap(&s, now);
            }
        }
        for c in commands {
            self.drones[c.drone as usize].apply(c, now);
        }
        for d in &mut self.drones {
            d.update(now);
        }
        std::thread::sleep(Duration::from_millis(10));
        st
    }

    /// Ticks with `command` re-sent each tick (None: NONE) until `f` holds, at most LIMIT.
    fn until(
        &mut self,
        command: Option<DroneCommand>,
        mut f: impl FnMut(&Rig, &[Value]) -> bool,
    ) -> Vec<Value> {
        let end = Instant::now() + LIMIT;
        loop {
            let st = self.tick(command.as_slice());
            if f(self, &st) || Instant::now() > end {
                return st;
            }
        }
    }

    fn ready(&mut self) {
        self.until(None, |r, _| {
            r.drones
                .iter()
                .all(|d| !d.is_lost() && d.session().state().pose_updates > 0)
        });
    }

    fn state(&self, i: usize) -> DroneState {
        self.drones[i].publish(Instant::now(), 0)
    }
}

fn near(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn still(st: &Value) -> bool {
    vec3(&st["vel"]).iter().all(|v| v.abs() < 0.05)
}

#[test]
fn the_commanders_modes_move_the_drone() {
    let mut r = Rig::new(1, &["--start=1,2,0,0"], |_| {});
    r.ready();
    let s = r.state(0);
    assert_eq!(s.flags & DroneState::FLAG_FLYING, 0);
    assert_eq!(s.position_m, [1.0, 2.0, 0.0]);
    assert!((s.battery_frac - 0.9).abs() < 0.01, "4.1 V: {s:?}");

    r.tick(&[cmd(0, CommandKind::TAKEOFF, &[0.7])]);
    let st = r.until(None, |_, st| {
        (vec3(&st[0]["pos"])[2] - 0.7).abs() < 0.03 && still(&st[0])
    });
    assert!(
        (vec3(&st[0]["pos"])[2] - 0.7).abs() < 0.05 && st[0]["last"] == "takeoff",
        "{}",
        st[0]
    );
    assert_ne!(r.state(0).flags & DroneState::FLAG_FLYING, 0);

    let target = [1.5, 2.5, 1.0];
    let st = r.until(
        Some(cmd(0, CommandKind::POSITION, &[1.5, 2.5, 1.0, 0.5])),
        |_, st| near(vec3(&st[0]["pos"]), target, 0.02) && still(&st[0]),
    );
    assert!(
        near(vec3(&st[0]["pos"]), target, 0.05) && st[0]["last"] == "position",
        "{}",
        st[0]
    );
    assert!(
        (st[0]["yaw_deg"].as_f64().unwrap() - 0.5f64.to_degrees()).abs() < 2.0,
        "{}",
        st[0]
    );
    assert!(
        near(r.state(0).position_m, target, 0.05),
        "published state: {:?}",
        r.state(0)
    );

    // VELOCITY_HORIZONTAL: world vx, vy with the drone yawed 0.5 rad (the body-frame turn)
    let y0 = vec3(&st[0]["pos"])[1];
    for _ in 0..60 {
        r.tick(&[cmd(
            0,
            CommandKind::VELOCITY_HORIZONTAL,
            &[0.0, 0.4, 0.8, 0.0],
        )]);
    }
    let st = r.statuses();
    let v = vec3(&st[0]["vel"]);
    assert!(
        vec3(&st[0]["pos"])[1] > y0 + 0.15 && v[0].abs() < 0.05 && (v[1] - 0.4).abs() < 0.05,
        "{}",
        st[0]
    );
    assert_eq!(st[0]["last"], "hover");

    let st = r.until(
        Some(cmd(0, CommandKind::VELOCITY, &[0.0, 0.0, -0.3, 0.0])),
        |_, st| vec3(&st[0]["pos"])[2] < 0.5,
    );
    assert!(
        vec3(&st[0]["pos"])[2] < 0.55 && st[0]["last"] == "velocity",
        "{}",
        st[0]
    );

    // HOVER holds where it began
    r.tick(&[cmd(0, CommandKind::HOVER, &[0.0])]);
    let held = vec3(&r.statuses()[0]["pos"]);
    let st = r.until(None, |_, st| still(&st[0]));
    assert!(
        near(vec3(&st[0]["pos"]), held, 0.08),
        "{} vs {held:?}",
        st[0]
    );

    // ATTITUDE is not a Crazyflie setpoint: counted, the drone keeps hovering
    r.tick(&[cmd(0, CommandKind::ATTITUDE, &[0.0, 0.1, 0.0, 0.5])]);
    assert_eq!(r.drones[0].counters().unsupported, 1);

    r.tick(&[cmd(0, CommandKind::LAND, &[0.0])]);
    let st = r.until(None, |r, st| {
        st[0]["motors"] == false && r.drones[0].mode() == Mode::Idle
    });
    assert!(
        st[0]["motors"] == false && vec3(&st[0]["pos"])[2] < 0.02,
        "{}",
        st[0]
    );
    r.until(None, |r, _| r.state(0).flags & DroneState::FLAG_FLYING == 0);
    assert_eq!(
        r.state(0).flags & (DroneState::FLAG_FLYING | DroneState::FLAG_FAILSAFE),
        0
    );
    assert!(
        r.drones[0].counters().extpos > 50
            && r.statuses()[0]["counts"]["extpos"].as_u64().unwrap() > 50
    );
}

#[test]
fn emergency_stops_the_motors_in_the_same_call() {
    let mut r = Rig::new(1, &[], |_| {});
    r.ready();
    r.tick(&[cmd(0, CommandKind::TAKEOFF, &[0.5])]);
    r.until(None, |_, st| vec3(&st[0]["pos"])[2] > 0.4);
    r.drones[0].apply(&cmd(0, CommandKind::EMERGENCY, &[]), Instant::now());
    // no update / tick in between: the packet left inside apply
    let st = r.emu.wait_for(0, LIMIT, |st| st["locked"] == true);
    assert!(st["locked"] == true && st["motors"] == false, "{st}");
    r.tick(&[cmd(0, CommandKind::TAKEOFF, &[0.5])]);
    assert_eq!(r.drones[0].mode(), Mode::Stopped);
    assert!(r.drones[0].counters().ignored >= 1);
}

#[test]
fn mocap_loss_lands_the_drone_with_the_failsafe_flag() {
    let mut r = Rig::new(2, &[], |_| {});
    r.ready();
    for i in 0..2 {
        r.tick(&[cmd(i, CommandKind::TAKEOFF, &[0.6])]);
    }
    r.until(None, |_, st| {
        st.iter().all(|s| (vec3(&s["pos"])[2] - 0.6).abs() < 0.05)
    });
    r.mocap[1] = false;
    let st = r.until(None, |r, st| {
        st[1]["motors"] == false && r.state(1).flags & DroneState::FLAG_FLYING == 0
    });
    assert_eq!(r.drones[1].failsafe(), Some(Failsafe::MocapLost));
    let s = r.state(1);
    assert!(
        s.flags & DroneState::FLAG_FAILSAFE != 0 && s.flags & DroneState::FLAG_POSE_INVALID != 0,
        "{s:?}"
    );
    assert!(vec3(&st[1]["pos"])[2] < 0.02, "{}", st[1]);
    // the other drone flies on
    assert!(
        st[0]["flying"] == true && r.drones[0].failsafe().is_none(),
        "{}",
        st[0]
    );
    // commands for the failsafe drone are ignored
    r.tick(&[cmd(1, CommandKind::TAKEOFF, &[0.6])]);
    assert!(r.drones[1].counters().ignored >= 1);
}

#[test]
fn low_battery_lands_with_battery_low() {
    let mut r = Rig::new(1, &[], |_| {});
    r.ready();
    r.tick(&[cmd(0, CommandKind::TAKEOFF, &[0.6])]);
    r.until(None, |_, st| (vec3(&st[0]["pos"])[2] - 0.6).abs() < 0.05);
    let cf = r.emu.cfs[0].to_string();
    r.emu.op(json!({"op": "battery", "cf": cf, "v": 3.1}));
    let st = r.until(Some(cmd(0, CommandKind::HOVER, &[0.0])), |r, st| {
        st[0]["motors"] == false && r.state(0).flags & DroneState::FLAG_FLYING == 0
    });
    assert_eq!(r.drones[0].failsafe(), Some(Failsafe::BatteryLow));
    let s = r.state(0);
    assert!(
        s.flags & DroneState::FLAG_BATTERY_LOW != 0 && s.flags & DroneState::FLAG_FAILSAFE != 0,
        "{s:?}"
    );
    assert!(s.battery_frac < 0.05, "{s:?}");
    assert!(vec3(&st[0]["pos"])[2] < 0.02, "{}", st[0]);
}

#[test]
fn a_silent_link_is_reported_lost_and_a_dead_address_never_flies() {
    // drone 1 points at a port nobody answers on
    let dead = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let emu = Emulator::start(1, &[]);
    let now = Instant::now();
    let mut cfg = DroneConfig::new(1);
    cfg.session.phase_timeout = Duration::from_millis(300);
    let mut r = Rig {
        drones: vec![
            Drone::new(
                DroneConfig::new(0),
                UdpTransport::open(emu.cfs[0]).unwrap(),
                now,
            ),
            Drone::new(
                cfg,
                UdpTransport::open(dead.local_addr().unwrap()).unwrap(),
                now,
            ),
        ],
        emu,
        mocap: vec![true, false],
    };
    r.until(None, |r, _| {
        !r.drones[0].is_lost()
            && r.drones[0].session().state().pose_updates > 0
            && r.drones[1].counters().reconnects >= 1
    });
    let s1 = r.state(1);
    assert!(
        s1.flags & DroneState::FLAG_LOST != 0 && s1.flags & DroneState::FLAG_FLYING == 0,
        "{s1:?}"
    );
    assert!(r.drones[1].counters().reconnects >= 1);
    // the one that connected flies
    r.tick(&[
        cmd(0, CommandKind::TAKEOFF, &[0.5]),
        cmd(1, CommandKind::TAKEOFF, &[0.5]),
    ]);
    r.until(None, |_, st| (vec3(&st[0]["pos"])[2] - 0.5).abs() < 0.05);
    assert_eq!(r.state(0).flags & DroneState::FLAG_LOST, 0);

    // silence drone 0's link: reported lost; the emulator's high-level hover goes on by itself
    let cf = r.emu.cfs[0].to_string();
    r.emu.op(json!({"op": "silence", "cf": cf}));
    r.until(None, |r, _| r.state(0).flags & DroneState::FLAG_LOST != 0);
    let s0 = r.state(0);
    assert!(
        s0.flags & DroneState::FLAG_LOST != 0 && s0.flags & DroneState::FLAG_POSE_INVALID != 0,
        "{s0:?}"
    );
    let st = r.emu.status(0);
    assert!(
        // (the true height is off by the last extpos's lag: the test's mocap is polled)
        st["motors"] == true
            && st["planner"] == "flying"
            && (vec3(&st["pos"])[2] - 0.5).abs() < 0.15,
        "{st}"
    );
    r.emu.op(json!({"op": "resume", "cf": cf}));
    r.until(None, |r, _| r.state(0).flags & DroneState::FLAG_LOST == 0);
    assert_eq!(
        r.state(0).flags & DroneState::FLAG_LOST,
        0,
        "the link came back"
    );
}
