//! Benchmark: setpoint and extpos rates held per Crazyflie for N emulated Crazyflies on one
//! bridge thread (UDP sessions). Each Crazyflie gets a position setpoint and an extpos every
//! period; the rates are what the emulator counted per second of its own clock.
//!
//! `cargo run --release -p coflyers-bridge-crazyflie --example crtp_rates -- 1 4 10`

#[path = "../tests/common/emu.rs"]
#[allow(dead_code)]
mod emu;

use std::time::{Duration, Instant};

use coflyers_bridge_crazyflie::commands;
use coflyers_bridge_crazyflie::session::{Phase, Session, SessionConfig};
use coflyers_bridge_crazyflie::transport::UdpTransport;

fn run(n: usize, rate_hz: f64, secs: f64) {
    let emu = emu::Emulator::start(n, &[]);
    let t0 = Instant::now();
    let mut sessions: Vec<_> = emu
        .cfs
        .iter()
        .map(|a| {
            Session::new(
                UdpTransport::open(*a).expect("socket"),
                SessionConfig::default(),
                t0,
            )
        })
        .collect();
    let end = Instant::now() + Duration::from_secs(20);
    while sessions
        .iter_mut()
        .any(|s| s.poll(Instant::now()) != Phase::Ready)
    {
        assert!(Instant::now() < end, "sessions did not connect");
        std::thread::sleep(Duration::from_millis(1));
    }
    let before: Vec<_> = (0..n).map(|i| emu.status(i)).collect();
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let start = Instant::now();
    let mut next = start;
    let mut late = Duration::ZERO;
    while start.elapsed().as_secs_f64() < secs {
        for s in sessions.iter_mut() {
            s.poll(Instant::now());
            let p = s.state().pos_m;
            s.send(&commands::extpos(p)).unwrap();
            s.send(&commands::position([p[0], p[1], 0.5], 0.0)).unwrap();
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            late = late.max(now - next);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    for (i, b) in before.iter().enumerate() {
        let after = emu.status(i);
        let d = |k: &str| after["counts"][k].as_u64().unwrap() - b["counts"][k].as_u64().unwrap();
        let dt = after["t"].as_f64().unwrap() - b["t"].as_f64().unwrap();
        println!(
            "n={n:2} cf{i}: setpoints {:.1} Hz, extpos {:.1} Hz (asked {rate_hz} Hz; emulator window {dt:.2} s, wall {wall:.2} s, worst lateness {:.2} ms)",
            d("setpoint") as f64 / dt,
            d("extpos") as f64 / dt,
            late.as_secs_f64() * 1e3
        );
    }
}

fn main() {
    let ns: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    for n in if ns.is_empty() { vec![1, 4, 10] } else { ns } {
        run(n, 100.0, 3.0);
    }
}
