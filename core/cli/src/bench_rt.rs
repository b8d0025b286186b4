//! `coflyers bench-rt`: the commander loop's wake-up lateness and tick time against a plain
//! `std::thread::sleep` loop (`coflyers_commander::rt::bench`), and the pose-to-command latency
//! through the commander over iceoryx2 against our authenticated UDP and the CoFlyers package
//! on loopback. Reports numbers and ratios; asserts nothing about timing.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use coflyers_abi::host::PluginInstance;
use coflyers_abi::{
    Capacity, ControlMode, Input, ParamSpec, PluginVTable, RandomSource, StepError, SwarmAlgorithm,
    UpperCommand,
};
use coflyers_commander::commander::{Commander, FleetLink};
use coflyers_commander::config::{CommanderConfig, InitialMode};
use coflyers_commander::rt::TickTime;
use coflyers_commander::rt::bench::{BenchOptions, bench as bench_loop};
use coflyers_wire::clock::{monotonic_ns, unix_ns};
use coflyers_wire::frame::Key;
use coflyers_wire::link::{BridgeLink, CommanderLink, LinkTiming};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};
use coflyers_wire::package::{
    CoflyersBridgeLink, CoflyersCommanderLink, CoflyersUdpConfig, PortPlan,
};
use coflyers_wire::shm::{ShmBridgeLink, ShmCommanderLink};
use coflyers_wire::udp::{FramedBridgeLink, FramedCommanderLink};
use serde::Serialize;

/// Arguments of `coflyers bench-rt`.
#[derive(Args)]
pub struct BenchRtArgs {
    /// Length of each loop-timing case, s.
    #[arg(long, default_value_t = 3.0)]
    pub duration_s: f64,
    /// Loop rates, Hz.
    #[arg(long, value_delimiter = ',', default_values_t = vec![500.0, 1000.0])]
    pub rates_hz: Vec<f64>,
    /// Pose → command round trips per transport.
    #[arg(long, default_value_t = 5000)]
    pub round_trips: usize,
    /// Drones per state batch in the latency runs.
    #[arg(long, default_value_t = 16)]
    pub drones: usize,
    /// Only these transports (iceoryx2, udp, coflyers); all by default.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Skip the loop-timing part.
    #[arg(long)]
    pub no_loop: bool,
    /// Skip the loaded (busy threads on every CPU) cases.
    #[arg(long)]
    pub no_load: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// A plugin that commands each drone to the position it was observed at, so that the command
/// carries the pose's marker (its x) back to the bridge.
struct EchoPosition;

impl SwarmAlgorithm for EchoPosition {
    const NAME: &'static str = "echo_position";
    const VERSION: &'static str = "1";
    const DESCRIPTION: &'static str = "position command = observed position (latency probe)";
    const PARAMS: &'static [ParamSpec] = &[];

    fn create(_params: &[f64], _capacity: Capacity) -> Result<Self, StepError> {
        Ok(Self)
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        _random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        for (a, c) in input.agents.iter().zip(out.iter_mut()) {
            *c = UpperCommand {
                mode: ControlMode::POSITION,
                position_m: a.position_m,
                ..UpperCommand::default()
            };
        }
        Ok(())
    }
}

static ECHO: PluginVTable = coflyers_abi::plugin::shims::vtable::<EchoPosition>();

/// Latency of one transport.
#[derive(Clone, Debug, Serialize)]
pub struct LatencyRow {
    pub transport: String,
    pub round_trips: usize,
    pub lost: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
    /// The commander's own tick time meanwhile (poll + plugin + filter + send), p50, µs.
    pub tick_p50_us: f64,
}

fn percentile(sorted: &[u64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i] as f64 / 1000.0
}

/// One pose → plugin → command → bridge round trip per marker, the commander ticking
/// back to back on its own thread (so the latency is transport + at most one tick).
fn latency(
    transport: &str,
    commander_link: Box<dyn CommanderLink>,
    mut bridge: Box<dyn BridgeLink>,
    drones: &[u32],
    round_trips: usize,
) -> Result<LatencyRow> {
    let config = CommanderConfig {
        rate_hz: 1000.0,
        initial_mode: InitialMode::Algorithm,
        stale_after_s: 10.0,
        lost_after_s: 20.0,
        ..CommanderConfig::default()
    };
    let capacity = Capacity {
        max_agents: drones.len(),
        max_shills: 0,
    };
    // SAFETY: a static vtable.
    let plugin = unsafe { PluginInstance::create(&ECHO, &[], capacity) }
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut commander = Commander::builder(config)
        .fleet(FleetLink {
            name: "bench".into(),
            drones: drones.to_vec(),
            link: commander_link,
        })
        .plugin(Box::new(plugin), "echo_position".into(), Vec::new())
        .build()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let ticker = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                commander.tick(TickTime::now());
            }
            commander.stats().tick_duration.summary()
        })
    };
    let mut states: Vec<DroneState> = drones
        .iter()
        .map(|&d| DroneState {
            drone: d,
            flags: DroneState::FLAG_FLYING,
            position_m: [0.0, d as f64, 1.0],
            battery_frac: 1.0,
            ..DroneState::default()
        })
        .collect();
    let mut samples = Vec::with_capacity(round_trips);
    let mut lost = 0;
    // Warm-up, then the measured round trips; marker k + 1 so 0 never matches a default.
    for k in 0..round_trips + 200 {
        let marker = (k + 1) as f64;
        for s in states.iter_mut() {
            s.position_m[0] = marker;
            s.stamp_ns = unix_ns();
        }
        let t0 = monotonic_ns();
        bridge
            .send(&states, unix_ns())
            .map_err(|e| anyhow::anyhow!("{transport}: {e}"))?;
        let deadline = Instant::now() + Duration::from_millis(500);
        let mut seen = false;
        while !seen && Instant::now() < deadline {
            let mut got = |c: &DroneCommand| {
                if c.drone == drones[0] && c.kind == CommandKind::POSITION && c.values[0] == marker
                {
                    seen = true;
                }
            };
            bridge
                .poll(unix_ns(), &mut got)
                .map_err(|e| anyhow::anyhow!("{transport}: {e}"))?;
            std::hint::spin_loop();
        }
        let dt = monotonic_ns() - t0;
        if k >= 200 {
            if seen {
                samples.push(dt);
            } else {
                lost += 1;
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    let tick = ticker
        .join()
        .map_err(|_| anyhow::anyhow!("{transport}: the ticking thread panicked"))?;
    samples.sort_unstable();
    let mean = samples.iter().sum::<u64>() as f64 / samples.len().max(1) as f64 / 1000.0;
    Ok(LatencyRow {
        transport: transport.to_string(),
        round_trips: samples.len(),
        lost,
        p50_us: percentile(&samples, 0.5),
        p99_us: percentile(&samples, 0.99),
        max_us: percentile(&samples, 1.0),
        mean_us: mean,
        tick_p50_us: tick.p50_us,
    })
}

fn loopback_pair() -> Result<(UdpSocket, UdpSocket)> {
    let a = UdpSocket::bind("127.0.0.1:0").context("binding a loopback UDP socket")?;
    let b = UdpSocket::bind("127.0.0.1:0").context("binding a loopback UDP socket")?;
    Ok((a, b))
}

/// Runs the latency comparison over the three transports.
pub fn link_latencies(
    drones: usize,
    round_trips: usize,
    only: &[String],
) -> Result<Vec<LatencyRow>> {
    let want = |t: &str| only.is_empty() || only.iter().any(|o| o == t);
    let ids: Vec<u32> = (0..drones as u32).collect();
    let timing = LinkTiming {
        max_age_s: 5.0,
        peer_timeout_s: 5.0,
        ..LinkTiming::default()
    };
    let mut rows = Vec::new();

    if want("iceoryx2") {
        let fleet = format!("bench-{}", std::process::id());
        let c = ShmCommanderLink::open(&fleet, &ids, timing).map_err(|e| anyhow::anyhow!("{e}"))?;
        let b = ShmBridgeLink::open(&fleet, &ids, timing).map_err(|e| anyhow::anyhow!("{e}"))?;
        rows.push(latency(
            "iceoryx2",
            Box::new(c),
            Box::new(b),
            &ids,
            round_trips,
        )?);
    }
    if want("udp") {
        let key = Key::from_bytes(&[7u8; 32]).map_err(|e| anyhow::anyhow!("{e}"))?;
        let (cs, bs) = loopback_pair()?;
        let (ca, ba) = (cs.local_addr()?, bs.local_addr()?);
        let c = FramedCommanderLink::from_std(cs, ba, key.clone(), &ids, timing)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let b = FramedBridgeLink::from_std(bs, ca, key, &ids, timing)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        rows.push(latency(
            "udp (framed, HMAC)",
            Box::new(c),
            Box::new(b),
            &ids,
            round_trips,
        )?);
    }
    if want("coflyers") {
        let base = 30000 + (std::process::id() % 1000) as u16 * 20;
        let config = CoflyersUdpConfig {
            ports: PortPlan {
                state_base: base,
                battery_base: base + 10_000,
            },
            ..CoflyersUdpConfig::loopback()
        };
        let c = CoflyersCommanderLink::bind(&config, &ids, timing)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let b =
            CoflyersBridgeLink::bind(&config, &ids, timing).map_err(|e| anyhow::anyhow!("{e}"))?;
        rows.push(latency(
            "udp (CoFlyers package)",
            Box::new(c),
            Box::new(b),
            &ids,
            round_trips,
        )?);
    }
    Ok(rows)
}

/// Everything `bench-rt` measured.
#[derive(Serialize)]
struct Report {
    loop_timing: Option<coflyers_commander::rt::bench::BenchReport>,
    latency: Vec<LatencyRow>,
    udp_over_iceoryx2_p50: f64,
}

/// Runs the benchmark.
pub fn run(args: BenchRtArgs) -> Result<()> {
    let loop_timing = if args.no_loop {
        None
    } else {
        let options = BenchOptions {
            duration_s: args.duration_s,
            rates_hz: args.rates_hz.clone(),
            loaded: !args.no_load,
            ..BenchOptions::default()
        };
        Some(bench_loop(&options))
    };
    let latency = link_latencies(args.drones.min(64), args.round_trips, &args.only)?;
    let p50 = |name: &str| {
        latency
            .iter()
            .find(|r| r.transport.starts_with(name))
            .map_or(f64::NAN, |r| r.p50_us)
    };
    let ratio = p50("udp (framed") / p50("iceoryx2");
    let coflyers_ratio = p50("udp (CoFlyers") / p50("iceoryx2");
    let report = Report {
        loop_timing,
        latency,
        udp_over_iceoryx2_p50: ratio,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    if let Some(t) = &report.loop_timing {
        println!("loop wake-up lateness and tick time (µs):");
        print!("{}", t.table());
        for w in &t.warnings {
            println!("warning: {w}");
        }
    }
    println!(
        "\npose → commander → command latency, {} drones per batch, commander ticking back to back (µs):",
        args.drones.min(64)
    );
    println!(
        "{:<26} {:>8} {:>5} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "transport", "samples", "lost", "p50", "p99", "max", "mean", "tick p50"
    );
    for r in &report.latency {
        println!(
            "{:<26} {:>8} {:>5} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1}",
            r.transport,
            r.round_trips,
            r.lost,
            r.p50_us,
            r.p99_us,
            r.max_us,
            r.mean_us,
            r.tick_p50_us
        );
    }
    println!(
        "udp (framed) / iceoryx2 at p50: {:.2}×; CoFlyers package / iceoryx2: {:.2}×",
        report.udp_over_iceoryx2_p50, coflyers_ratio
    );
    Ok(())
}
