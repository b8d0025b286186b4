//! `coflyers fly FLEET SCENARIO`: the commander. Opens every fleet's link, builds the plugin and
//! the map from the scenario, starts the flight log and the control socket, then runs the
//! fixed-rate loop until Ctrl-C, `coflyers ctl shutdown`, the mission's end or `--duration-s`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use coflyers_abi::Capacity;
use coflyers_commander::commander::{
    Commander, Environment, EventSink, FleetLink, plugin_capacity,
};
use coflyers_commander::config::{CommanderConfig, InitialMode, MissionConfig};
use coflyers_commander::control::api::{ControlApi, PluginRequest};
use coflyers_commander::control::default_socket_path;
use coflyers_commander::control::server::ControlServer;
use coflyers_commander::log::file::LogHeader;
use coflyers_commander::log::identity::{PluginIdentity, names_a_library};
use coflyers_commander::log::writer::FlightLog;
use coflyers_commander::mission::file::DEFAULT_TIMEOUT_S;
use coflyers_commander::mission::{Mission, MissionRunner};
use coflyers_commander::rt::RealtimePolicy;
use coflyers_commander::slot::PluginFactory;
use coflyers_sim::scenario::{Scenario, load_file};
use coflyers_sim::world::plugin_values;
use coflyers_wire::fleet::{FleetFile, open_commander_link};
use coflyers_wire::link::LinkTiming;

use crate::registry::Choice;
use crate::{interrupt, sim};

/// How long the control socket stays up after a mission ended, before the process exits.
const MISSION_END_GRACE: Duration = Duration::from_secs(2);

/// Arguments of `coflyers fly`.
#[derive(Args)]
pub struct FlyArgs {
    /// Fleet file: which drones live behind which bridge, over which link.
    pub fleet: PathBuf,
    /// Scenario: the swarm algorithm and its parameters, the map (geofence, shills).
    pub scenario: PathBuf,
    /// Commander settings (TOML, the keys of `CommanderConfig`); defaults otherwise.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scenario overrides, `key=value` (as `coflyers sim --set`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Built-in plugin to fly instead of the scenario's `swarm_algorithm_type`.
    #[arg(long)]
    pub algorithm: Option<String>,
    /// Plugin library (.so) to load instead of a built-in.
    #[arg(long)]
    pub plugin: Option<PathBuf>,
    /// Loop rate, Hz (10..=1000); overrides the config.
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Real-time policy: off, prefer (warn and fall back) or require (refuse to start).
    #[arg(long)]
    pub realtime: Option<String>,
    /// The drones are already airborne: the algorithm flies them from the first pose.
    #[arg(long)]
    pub airborne: bool,
    /// Unattended flight: take off, fly the algorithm for this long (s), land, then exit 2 s
    /// later (0 once every drone has landed, 1 naming the drones that did not).
    #[arg(long, value_name = "S", conflicts_with = "mission")]
    pub mission_s: Option<f64>,
    /// Unattended flight from a mission file (TOML steps: takeoff, wait, fly, swap, set_params,
    /// hover, land), then exit as for `--mission-s`.
    #[arg(long, value_name = "FILE")]
    pub mission: Option<PathBuf>,
    /// Stop the loop after this long, s.
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Flight log path (default runs/flight-<UTC time>.cflog). An existing file is refused
    /// unless `--force` is given.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Size limit of the flight log, MB: past it, ticks are no longer recorded (events still
    /// are); the flight goes on and replay reproduces it up to the last recorded tick.
    #[arg(long, value_name = "MB")]
    pub log_max_mb: Option<u64>,
    /// Overwrite an existing `--log` file.
    #[arg(long)]
    pub force: bool,
    /// Control socket path (default from the fleet file's `[commander] name`).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Seed of the plugin's random stream; overrides the config.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print less.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Longest `--duration-s` / `--mission-s` accepted, s (30 days).
pub const MAX_FLIGHT_S: f64 = 30.0 * 86_400.0;

/// Checks a time span given on the command line: finite, positive, at most [`MAX_FLIGHT_S`].
fn check_seconds(flag: &str, value: Option<f64>) -> Result<()> {
    match value {
        Some(s) if !(s.is_finite() && s > 0.0 && s <= MAX_FLIGHT_S) => {
            bail!("{flag} {s}: expected a finite number of seconds in (0, {MAX_FLIGHT_S}]")
        }
        _ => Ok(()),
    }
}

/// The commander settings: the config file, then the command-line overrides.
fn commander_config(args: &FlyArgs) -> Result<CommanderConfig> {
    check_seconds("--duration-s", args.duration_s)?;
    check_seconds("--mission-s", args.mission_s)?;
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<CommanderConfig>(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        }
        None => CommanderConfig::default(),
    };
    if let Some(r) = args.rate_hz {
        config.rate_hz = r;
    }
    if let Some(s) = args.seed {
        config.seed = s;
    }
    if let Some(p) = &args.realtime {
        config.realtime.policy = match p.as_str() {
            "off" => RealtimePolicy::Off,
            "prefer" => RealtimePolicy::Prefer,
            "require" => RealtimePolicy::Require,
            other => bail!("--realtime {other}: expected off, prefer or require"),
        };
    }
    if args.airborne {
        config.initial_mode = InitialMode::Algorithm;
    }
    if let Some(s) = args.mission_s {
        config.mission = Some(MissionConfig {
            takeoff: !args.airborne,
            algorithm_s: s,
        });
    }
    config.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(config)
}

/// What the plugin sees besides the drones, built as the simulator builds it: arena, models
/// (moving ones moved on the loop's clock), terrain, shills and the lidar for `max_agents`.
pub fn environment(scenario: &Scenario, max_agents: usize) -> Result<Environment> {
    Environment::from_scenario(scenario, max_agents).context("building the scenario's map")
}

/// Makes plugin instances for swaps: a built-in name or a library path, with the scenario's
/// values for that plugin and the request's overrides.
pub fn plugin_factory(scenario: Scenario, capacity: Capacity) -> Arc<PluginFactory> {
    Arc::new(move |req: &PluginRequest| {
        let path = Path::new(&req.plugin);
        let is_path = names_a_library(&req.plugin);
        let choice =
            Choice::resolve(&req.plugin, is_path.then_some(path)).map_err(|e| format!("{e:#}"))?;
        let name = choice.name();
        let specs = choice.params();
        let mut values = plugin_values(&scenario, &name, &specs).map_err(|e| e.to_string())?;
        for (key, v) in &req.params {
            // SAFETY: spec strings are 'static in the loaded image, which `choice` keeps alive.
            let i = specs
                .iter()
                .position(|s| unsafe { s.name.as_str() } == key)
                .ok_or_else(|| format!("plugin `{name}` has no parameter `{key}`"))?;
            if !specs[i].accepts(*v) {
                return Err(format!(
                    "{key} = {v} is outside [{}, {}]",
                    specs[i].lower, specs[i].upper
                ));
            }
            values[i] = *v;
        }
        let handle = choice.create(&values, capacity)?;
        Ok((handle, values, req.plugin.clone()))
    })
}

fn default_log_path() -> PathBuf {
    let stamp = coflyers_lab::utc::UtcTime::now().compact();
    PathBuf::from("runs").join(format!("flight-{stamp}.cflog"))
}

/// Runs the commander.
pub fn run(args: FlyArgs) -> Result<()> {
    interrupt::install();
    let config = commander_config(&args)?;
    let mission = match (&args.mission, &config.mission) {
        (Some(path), _) => Some(Mission::load(path).map_err(|e| anyhow::anyhow!("{e}"))?),
        (None, Some(m)) => Some(Mission::builtin(
            m.algorithm_s,
            !m.takeoff,
            DEFAULT_TIMEOUT_S,
        )),
        (None, None) => None,
    };
    let fleet = FleetFile::load(&args.fleet).map_err(|e| anyhow::anyhow!("{e}"))?;
    let overrides = sim::overrides(&args.set, None)?;
    let scenario = load_file(&args.scenario, &overrides).map_err(|e| anyhow::anyhow!("{e}"))?;
    let base_dir = args.fleet.parent().unwrap_or(Path::new(".")).to_path_buf();

    let timing = LinkTiming::default();
    let mut fleets = Vec::new();
    for entry in &fleet.fleets {
        let link =
            open_commander_link(entry, &base_dir, timing).map_err(|e| anyhow::anyhow!("{e}"))?;
        fleets.push(FleetLink {
            name: entry.name.clone(),
            drones: entry.drones.clone(),
            link,
        });
    }
    let n_fleet: usize = fleets.iter().map(|f| f.drones.len()).sum();
    let env = environment(&scenario, n_fleet)?;
    let capacity = plugin_capacity(&fleets, &env);
    let n_drones: usize = fleets.iter().map(|f| f.drones.len()).sum();
    if n_drones != scenario.number && !args.quiet {
        eprintln!(
            "note: the fleet flies {n_drones} drones, the scenario describes {}",
            scenario.number
        );
    }

    let plugin_name = args
        .algorithm
        .clone()
        .unwrap_or_else(|| scenario.swarm_algorithm_type.clone());
    let request = PluginRequest {
        plugin: match &args.plugin {
            Some(p) => p.display().to_string(),
            None => plugin_name.clone(),
        },
        params: Vec::new(),
        handover: false,
    };
    let factory = plugin_factory(scenario.clone(), capacity);
    let (mut plugin, values, label) = factory(&request).map_err(|e| anyhow::anyhow!("{e}"))?;
    let plugin_identity =
        PluginIdentity::of(&request.plugin, plugin.instance()).map_err(|e| anyhow::anyhow!(e))?;
    let param_names: Vec<String> = plugin_param_names(&request.plugin, args.plugin.as_deref())?;

    let log_path = args.log.clone().unwrap_or_else(default_log_path);
    if let Some(dir) = log_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let drone_ids: Vec<u32> = {
        let mut ids: Vec<u32> = fleets.iter().flat_map(|f| f.drones.clone()).collect();
        ids.sort_unstable();
        ids
    };
    let header = LogHeader {
        created_ns: coflyers_wire::clock::unix_ns(),
        commander_config: serde_json::to_value(&config)?,
        fleet: serde_json::to_value(&fleet)?,
        scenario_path: args.scenario.display().to_string(),
        // Resolved (overrides applied), so replay sees exactly what flew.
        scenario_text: scenario.to_toml_string(),
        plugin: label.clone(),
        plugin_identity,
        plugin_params: values.clone(),
        plugin_param_names: param_names,
        plugin_generation: 1,
        max_agents: capacity.max_agents,
        max_shills: capacity.max_shills,
        rng_seed: config.seed,
        rate_hz: config.rate_hz,
        period_s: config.period_s(),
        drone_ids,
    };
    let (producer, events, writer) = if args.force {
        FlightLog::create(&log_path, &header, 256)
    } else {
        FlightLog::create_new(&log_path, &header, 256)
    }
    .map_err(anyhow::Error::new)
    .context("the flight log (pass --force to overwrite an existing file)")?;
    if let Some(mb) = args.log_max_mb {
        writer.set_size_limit(mb.saturating_mul(1_000_000));
    }

    let commander = Commander::builder(config.clone())
        .fleets(fleets)
        .environment(env)
        .plugin(plugin, label, values)
        .factory(factory)
        .sink(Box::new(producer))
        .build()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let control = commander.control();
    let events: Arc<dyn EventSink> = Arc::new(events);
    control.set_event_sink(events.clone());
    let socket = match &args.socket {
        Some(p) => p.clone(),
        None => default_socket_path(fleet.commander.name.as_deref().unwrap_or("coflyers")),
    };
    let server = ControlServer::bind(&socket, control.clone()).map_err(anyhow::Error::new)?;
    if !args.quiet {
        eprintln!(
            "commander: {n_drones} drones in {} fleet(s) at {} Hz; control socket {}; log {}",
            fleet.fleets.len(),
            config.rate_hz,
            socket.display(),
            log_path.display()
        );
    }

    let stop = Arc::new(AtomicBool::new(false));
    let watcher = {
        let stop = stop.clone();
        let duration = args.duration_s.map(Duration::from_secs_f64);
        let start = Instant::now();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Acquire) {
                if interrupt::requested() || duration.is_some_and(|d| start.elapsed() >= d) {
                    stop.store(true, Ordering::Release);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let runner = mission.map(|m| {
        let (control, stop) = (control.clone(), stop.clone());
        std::thread::spawn(move || {
            let report = MissionRunner::new(&control, Some(events.as_ref()), &stop).run(&m);
            // The mission is over: after a short grace (so that a watcher polling the control
            // socket sees the final state), end the loop; the drones are down, or named below.
            let grace = std::time::Instant::now() + MISSION_END_GRACE;
            while std::time::Instant::now() < grace && !stop.load(Ordering::Acquire) {
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = control.shutdown();
            report
        })
    });
    let report = commander.run(stop.clone());
    stop.store(true, Ordering::Release);
    let _ = watcher.join();
    let mission_report = runner.and_then(|r| r.join().ok());
    server.shutdown();
    let summary = writer.finish().map_err(anyhow::Error::new)?;
    let report = report.map_err(|e| anyhow::anyhow!("{e}"))?;
    if !args.quiet {
        eprintln!(
            "commander: {} ticks, {} overruns, lateness p50/p99/max {:.0}/{:.0}/{:.0} µs, \
             tick p99 {:.0} µs, {} faults, {} reverts; log {} ({} ticks, {} events, {} dropped, \
             {} over the size limit)",
            report.ticks,
            report.overruns,
            report.lateness.p50_us,
            report.lateness.p99_us,
            report.lateness.max_us,
            report.tick_duration.p99_us,
            report.faults,
            report.reverts,
            log_path.display(),
            summary.ticks,
            summary.events,
            summary.dropped,
            summary.over_limit
        );
    }
    println!("{}", serde_json::to_string(&report)?);
    if let Some(m) = mission_report {
        if !m.success() {
            bail!("{}", m.summary());
        }
        if !args.quiet {
            eprintln!("commander: {}", m.summary());
        }
    }
    Ok(())
}

fn plugin_param_names(name: &str, path: Option<&Path>) -> Result<Vec<String>> {
    let choice = Choice::resolve(name, path)?;
    // SAFETY: spec strings are 'static in the image `choice` keeps loaded.
    Ok(choice
        .params()
        .iter()
        .map(|s| unsafe { s.name.as_str() }.to_string())
        .collect())
}
