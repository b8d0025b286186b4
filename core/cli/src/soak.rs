//! `coflyers soak`: a long flight of virtual drones under churn, to find what only time shows.
//!
//! It starts a `coflyers bridge sim` and a `coflyers fly` (this binary, as child processes) on
//! iceoryx2 shared memory, swaps the plugin and changes its parameters every few seconds through
//! the control socket, samples the commander's resident memory every second, and at the end
//! reports missed deadlines, lateness percentiles, the RSS slope and the log size, then replays
//! the flight log and requires 0 mismatches.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use coflyers_commander::control::ControlClient;
use coflyers_commander::control::api::{Drones, FlightCommand, PluginRequest};
use serde::Serialize;

use crate::interrupt;

/// Arguments of `coflyers soak`.
#[derive(Args)]
pub struct SoakArgs {
    /// How long to fly, s.
    #[arg(long, default_value_t = 120.0)]
    pub duration_s: f64,
    /// Virtual drones.
    #[arg(long, default_value_t = 64)]
    pub drones: u32,
    /// Commander loop rate, Hz.
    #[arg(long, default_value_t = 500.0)]
    pub rate_hz: f64,
    /// Seconds between control actions (alternately a plugin swap and a parameter change).
    #[arg(long, default_value_t = 3.0)]
    pub churn_every_s: f64,
    /// Scenario flown (the Vásárhelyi plugin is swapped against itself with new parameters).
    #[arg(long, default_value = "configs/vasarhelyi.toml")]
    pub scenario: PathBuf,
    /// Output directory (fleet file, flight log, child logs, soak.json); default
    /// runs/soak-<UTC time>.
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Flight-log size limit, MB, passed to `coflyers fly --log-max-mb` (0: no limit).
    #[arg(long, default_value_t = 0)]
    pub log_max_mb: u64,
    /// Keep the flight log (it is deleted after a successful replay otherwise).
    #[arg(long)]
    pub keep_log: bool,
}

/// What a soak measured (also written as `soak.json`).
#[derive(Debug, Serialize)]
pub struct SoakReport {
    pub duration_s: f64,
    pub drones: u32,
    pub rate_hz: f64,
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub lateness_us_p50: f64,
    pub lateness_us_p99: f64,
    pub lateness_us_max: f64,
    pub tick_us_p99: f64,
    pub swaps: u32,
    pub param_changes: u32,
    pub control_errors: u32,
    pub plugin_faults: u64,
    pub rss_kib_first: u64,
    pub rss_kib_last: u64,
    pub rss_kib_max: u64,
    /// Least-squares slope of the commander's RSS over the second half of the run.
    pub rss_slope_kib_per_min: f64,
    pub log_bytes: u64,
    pub log_mb_per_s: f64,
    pub replayed_ticks: u64,
    pub replay_mismatches: u64,
}

/// A child process of the soak, killed on drop.
struct Child2 {
    name: &'static str,
    child: Child,
    stderr: PathBuf,
}

impl Child2 {
    fn spawn(name: &'static str, dir: &Path, args: &[String]) -> Result<Self> {
        let stderr = dir.join(format!("{name}.stderr"));
        let stdout = dir.join(format!("{name}.stdout"));
        let child = Command::new(std::env::current_exe()?)
            .args(args)
            .stdin(Stdio::null())
            .stdout(fs::File::create(&stdout)?)
            .stderr(fs::File::create(&stderr)?)
            .spawn()
            .with_context(|| format!("starting the {name}"))?;
        Ok(Self {
            name,
            child,
            stderr,
        })
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn exited(&mut self) -> Result<Option<std::process::ExitStatus>> {
        Ok(self.child.try_wait()?)
    }

    fn fail(&self, what: &str) -> anyhow::Error {
        let log = fs::read_to_string(&self.stderr).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        anyhow::anyhow!(
            "the {} {what}; its stderr ends:\n{}",
            self.name,
            tail.join("\n")
        )
    }

    /// SIGTERM, then SIGKILL after `grace`.
    fn stop(&mut self, grace: Duration) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let end = Instant::now() + grace;
        while Instant::now() < end {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Child2 {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Resident set size of a process, KiB (Linux `/proc`; 0 where unavailable).
fn rss_kib(pid: u32) -> u64 {
    let Ok(status) = fs::read_to_string(format!("/proc/{pid}/status")) else {
        return 0;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Least-squares slope of `(t_s, value)` samples, per minute.
fn slope_per_min(samples: &[(f64, f64)]) -> f64 {
    let n = samples.len() as f64;
    if samples.len() < 2 {
        return 0.0;
    }
    let mean_t = samples.iter().map(|s| s.0).sum::<f64>() / n;
    let mean_v = samples.iter().map(|s| s.1).sum::<f64>() / n;
    let (mut num, mut den) = (0.0, 0.0);
    for (t, v) in samples {
        num += (t - mean_t) * (v - mean_v);
        den += (t - mean_t) * (t - mean_t);
    }
    if den > 0.0 { 60.0 * num / den } else { 0.0 }
}

/// The fleet file of one soak: every drone on one sim bridge over iceoryx2, with names unique to
/// this process so that soaks and flights on one machine do not meet.
fn write_fleet(dir: &Path, args: &SoakArgs, tag: &str) -> Result<PathBuf> {
    let scenario = fs::canonicalize(&args.scenario)
        .with_context(|| format!("--scenario {}", args.scenario.display()))?;
    let text = format!(
        "# Written by `coflyers soak`.\n[commander]\nname = \"{tag}\"\n\n[[fleet]]\nname = \"{tag}\"\n\
         bridge = \"sim\"\nlink = \"iceoryx2\"\ndrones = \"0-{last}\"\n\n[fleet.bridge_options]\n\
         scenario = {scenario:?}\nset = [\"number={n}\"]\nrate_hz = 100\n\
         # The batteries outlast the soak: a battery landing would end the churn.\n\
         battery_flight_s = {battery:.0}\n",
        last = args.drones - 1,
        n = args.drones,
        scenario = scenario.display().to_string(),
        battery = (2.0 * args.duration_s).max(900.0),
    );
    let path = dir.join("fleet.toml");
    fs::write(&path, text)?;
    Ok(path)
}

/// Waits (bounded) until the commander's control socket answers.
fn connect(socket: &Path, fly: &mut Child2) -> Result<ControlClient> {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        if let Ok(c) = ControlClient::connect(socket) {
            return Ok(c);
        }
        if fly.exited()?.is_some() {
            return Err(fly.fail("exited before its control socket answered"));
        }
        if Instant::now() > end || interrupt::requested() {
            bail!("no control socket at {} after 60 s", socket.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Takes every drone off and hands them to the algorithm once all report `flying` (bounded).
fn take_off(client: &mut ControlClient, fly: &mut Child2) -> Result<()> {
    let end = Instant::now() + Duration::from_secs(60);
    // A drone the commander has not heard from yet cannot take off: wait for every pose.
    loop {
        let status = client.status()?;
        if !status.drones.is_empty()
            && status
                .drones
                .iter()
                .all(|d| d.pose_age_s.is_some() && !d.lost)
        {
            break;
        }
        if fly.exited()?.is_some() {
            return Err(fly.fail("exited before every drone reported"));
        }
        if Instant::now() > end || interrupt::requested() {
            bail!("not every drone reported a pose within 60 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    client.flight(FlightCommand::Takeoff, &Drones::All)?;
    loop {
        let status = client.status()?;
        // Takeoff ends in hover once the drone reached its height.
        let flying = |d: &&coflyers_commander::control::api::DroneStatus| d.mode == "hover";
        if !status.drones.is_empty() && status.drones.iter().all(|d| flying(&d)) {
            break;
        }
        if fly.exited()?.is_some() {
            return Err(fly.fail("exited during the takeoff"));
        }
        if Instant::now() > end || interrupt::requested() {
            let waiting: Vec<u32> = status
                .drones
                .iter()
                .filter(|d| !flying(d))
                .map(|d| d.id)
                .collect();
            bail!("drones {waiting:?} did not take off within 60 s");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    client.flight(FlightCommand::Algorithm, &Drones::All)?;
    Ok(())
}

/// Counts of the control actions done during the flight.
#[derive(Default)]
struct Churn {
    swaps: u32,
    param_changes: u32,
    errors: u32,
}

impl Churn {
    /// Action `k`: even ones swap the plugin (a fresh instance with new parameters), odd ones
    /// change a parameter of the running one.
    fn act(&mut self, client: &mut ControlClient, plugin: &str, k: u32) -> Result<()> {
        let v_flock = if k % 4 < 2 { 0.35 } else { 0.25 };
        if k.is_multiple_of(2) {
            self.swaps += 1;
            let request = PluginRequest {
                plugin: plugin.to_string(),
                params: vec![("v_flock".into(), v_flock)],
                handover: false,
            };
            client.swap(&request)?;
        } else {
            self.param_changes += 1;
            client.set_params(&[("v_flock".into(), v_flock)])?;
        }
        Ok(())
    }
}

/// What was sampled while flying.
struct Flight {
    rss: Vec<(f64, f64)>,
    churn: Churn,
}

/// Flies until the commander's `--duration-s` ends it, churning and sampling.
fn fly_and_sample(
    args: &SoakArgs,
    fly: &mut Child2,
    bridge: &mut Child2,
    socket: &Path,
) -> Result<Flight> {
    let mut client = connect(socket, fly)?;
    take_off(&mut client, fly)?;
    let plugin = client.status()?.plugin;
    let start = Instant::now();
    let mut flight = Flight {
        rss: Vec::new(),
        churn: Churn::default(),
    };
    let (mut next_sample, mut next_churn, mut k) = (0.0, args.churn_every_s, 0u32);
    loop {
        if fly.exited()?.is_some() {
            return Ok(flight);
        }
        if bridge.exited()?.is_some() {
            return Err(bridge.fail("exited during the soak"));
        }
        if interrupt::requested() {
            bail!("interrupted");
        }
        let t = start.elapsed().as_secs_f64();
        if t >= next_sample {
            // 0: the process is exiting (its /proc entry is going).
            let rss = rss_kib(fly.pid());
            if rss > 0 {
                flight.rss.push((t, rss as f64));
            }
            next_sample += 1.0;
        }
        if t >= next_churn && t + 1.0 < args.duration_s {
            if let Err(e) = flight.churn.act(&mut client, &plugin, k) {
                // The commander ending its flight (--duration-s) is not a control error.
                if fly.exited()?.is_some() {
                    return Ok(flight);
                }
                flight.churn.errors += 1;
                eprintln!("soak: control action {k} failed: {e}");
            }
            k += 1;
            next_churn += args.churn_every_s;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The commander's closing report (its last stdout line, JSON).
#[derive(serde::Deserialize)]
struct FlyReport {
    ticks: u64,
    overruns: u64,
    faults: u64,
    lateness: Percentiles,
    tick_duration: Percentiles,
}

#[derive(serde::Deserialize)]
struct Percentiles {
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
}

fn read_fly_report(dir: &Path) -> Result<FlyReport> {
    let out = fs::read_to_string(dir.join("commander.stdout"))?;
    let line = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .context("the commander printed no report")?;
    serde_json::from_str(line).context("the commander's report")
}

/// Runs `coflyers replay LOG` and reads `replayed N ticks (...): M mismatches`.
fn replay(log: &Path) -> Result<(u64, u64)> {
    let out = Command::new(std::env::current_exe()?)
        .arg("replay")
        .arg(log)
        .output()
        .context("running coflyers replay")?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("replayed "))
        .with_context(|| {
            format!(
                "replay printed no summary (exit {}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr)
            )
        })?;
    let number_before = |word: &str| -> Option<u64> {
        let words: Vec<&str> = line.split_whitespace().collect();
        words
            .iter()
            .position(|w| w.trim_end_matches(':') == word)
            .and_then(|i| words.get(i.wrapping_sub(1)))
            .and_then(|w| w.parse().ok())
    };
    let ticks = number_before("ticks").context("replay summary without a tick count")?;
    let mismatches = number_before("mismatches").context("replay summary without mismatches")?;
    if !out.status.success() && mismatches == 0 {
        bail!("replay failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok((ticks, mismatches))
}

fn check_args(args: &SoakArgs) -> Result<()> {
    if !(args.duration_s.is_finite() && args.duration_s >= 5.0 && args.duration_s <= 7.0 * 86400.0)
    {
        bail!(
            "--duration-s {}: must be between 5 s and a week",
            args.duration_s
        );
    }
    if !(1..=1024).contains(&args.drones) {
        bail!("--drones {}: must be 1..=1024", args.drones);
    }
    if !(args.churn_every_s.is_finite() && args.churn_every_s >= 0.5) {
        bail!(
            "--churn-every-s {}: must be at least 0.5 s",
            args.churn_every_s
        );
    }
    Ok(())
}

/// Runs the soak and prints its report.
pub fn run(args: SoakArgs) -> Result<()> {
    interrupt::install();
    check_args(&args)?;
    let dir = args.dir.clone().unwrap_or_else(|| {
        let stamp = coflyers_lab::utc::UtcTime::now().compact();
        PathBuf::from("runs").join(format!("soak-{stamp}"))
    });
    fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let tag = format!("soak{}", std::process::id());
    let fleet = write_fleet(&dir, &args, &tag)?;
    let log = dir.join("flight.cflog");
    let socket = dir.join("control.sock");
    let s = |p: &Path| p.display().to_string();
    let number = format!("number={}", args.drones);

    let mut bridge = Child2::spawn(
        "bridge",
        &dir,
        &[
            "bridge".into(),
            "sim".into(),
            s(&fleet),
            "--fleet".into(),
            tag.clone(),
        ],
    )?;
    let mut fly_args = vec![
        "fly".into(),
        s(&fleet),
        s(&fs::canonicalize(&args.scenario)?),
        "--set".into(),
        number,
        "--rate-hz".into(),
        args.rate_hz.to_string(),
        "--duration-s".into(),
        args.duration_s.to_string(),
        "--log".into(),
        s(&log),
        "--socket".into(),
        s(&socket),
        "--quiet".into(),
    ];
    if args.log_max_mb > 0 {
        fly_args.extend(["--log-max-mb".into(), args.log_max_mb.to_string()]);
    }
    let mut fly = Child2::spawn("commander", &dir, &fly_args)?;
    eprintln!(
        "soak: {} drones at {} Hz for {} s in {} (swap / set every {} s)",
        args.drones,
        args.rate_hz,
        args.duration_s,
        dir.display(),
        args.churn_every_s
    );
    let flight = fly_and_sample(&args, &mut fly, &mut bridge, &socket)?;
    let status = fly.child.wait()?;
    bridge.stop(Duration::from_secs(10));
    if !status.success() {
        return Err(fly.fail(&format!("exited with {status}")));
    }
    let report = summarise(&args, &dir, &log, flight)?;
    fs::write(
        dir.join("soak.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    print_report(&report);
    if report.replay_mismatches > 0 {
        bail!(
            "the replay of {} found {} mismatches",
            log.display(),
            report.replay_mismatches
        );
    }
    if !args.keep_log {
        fs::remove_file(&log)?;
    }
    Ok(())
}

fn summarise(args: &SoakArgs, dir: &Path, log: &Path, flight: Flight) -> Result<SoakReport> {
    let fly = read_fly_report(dir)?;
    let log_bytes = fs::metadata(log)?.len();
    let (replayed_ticks, replay_mismatches) = replay(log)?;
    let half = flight.rss.len() / 2;
    let rss = |i: usize| flight.rss.get(i).map_or(0, |s| s.1 as u64);
    Ok(SoakReport {
        duration_s: args.duration_s,
        drones: args.drones,
        rate_hz: args.rate_hz,
        ticks: fly.ticks,
        missed_deadlines: fly.overruns,
        lateness_us_p50: fly.lateness.p50_us,
        lateness_us_p99: fly.lateness.p99_us,
        lateness_us_max: fly.lateness.max_us,
        tick_us_p99: fly.tick_duration.p99_us,
        swaps: flight.churn.swaps,
        param_changes: flight.churn.param_changes,
        control_errors: flight.churn.errors,
        plugin_faults: fly.faults,
        rss_kib_first: rss(0),
        rss_kib_last: rss(flight.rss.len().saturating_sub(1)),
        rss_kib_max: flight.rss.iter().map(|s| s.1 as u64).max().unwrap_or(0),
        rss_slope_kib_per_min: slope_per_min(&flight.rss[half..]),
        log_bytes,
        log_mb_per_s: log_bytes as f64 / 1e6 / args.duration_s,
        replayed_ticks,
        replay_mismatches,
    })
}

fn print_report(r: &SoakReport) {
    println!(
        "soak: {} drones, {} Hz, {:.0} s: {} ticks, {} missed deadlines, lateness p50/p99/max \
         {:.0}/{:.0}/{:.0} µs, tick p99 {:.0} µs",
        r.drones,
        r.rate_hz,
        r.duration_s,
        r.ticks,
        r.missed_deadlines,
        r.lateness_us_p50,
        r.lateness_us_p99,
        r.lateness_us_max,
        r.tick_us_p99
    );
    println!(
        "soak: {} swaps, {} parameter changes, {} control errors, {} plugin faults",
        r.swaps, r.param_changes, r.control_errors, r.plugin_faults
    );
    println!(
        "soak: commander RSS {} → {} KiB (max {}), slope over the second half {:+.1} KiB/min",
        r.rss_kib_first, r.rss_kib_last, r.rss_kib_max, r.rss_slope_kib_per_min
    );
    println!(
        "soak: log {:.1} MB ({:.2} MB/s); replayed {} ticks: {} mismatches",
        r.log_bytes as f64 / 1e6,
        r.log_mb_per_s,
        r.replayed_ticks,
        r.replay_mismatches
    );
}

#[cfg(test)]
mod tests {
    use super::slope_per_min;

    #[test]
    fn slope_of_a_line_and_of_a_constant() {
        let line: Vec<(f64, f64)> = (0..10)
            .map(|i| (i as f64, 100.0 + 2.0 * i as f64))
            .collect();
        assert!((slope_per_min(&line) - 120.0).abs() < 1e-9);
        let flat: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 7.0)).collect();
        assert_eq!(slope_per_min(&flat), 0.0);
        assert_eq!(slope_per_min(&line[..1]), 0.0);
    }
}
