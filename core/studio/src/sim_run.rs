//! A simulation run on its own thread: paced to a chosen speed, paused, stopped, its PSO target
//! moved, and every frame published to the page's event streams.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use coflyers_abi::AgentObservation;
use coflyers_sim::scenario::Scenario;
use coflyers_sim::world::World;
use serde_json::{Value, json};
use tokio::sync::broadcast;

use crate::backend::{Backend, RunEnd};
use crate::events;

/// Longest wall time between two frames while running.
const FRAME_PERIOD: Duration = Duration::from_millis(40);
/// Events buffered per subscriber before it skips ahead.
const CHANNEL_CAPACITY: usize = 512;

/// What the page asks of the running simulation.
#[derive(Debug, Default)]
struct Control {
    paused: bool,
    stop: bool,
    /// Simulated seconds per wall second; 0 = as fast as possible.
    speed: f64,
    /// A new (x, y) for the dynamic models with id 0.
    target_xy_m: Option<[f64; 2]>,
}

/// Everything published so far, for a page that subscribes late.
#[derive(Debug, Default)]
struct Log {
    scene: Option<Arc<str>>,
    metrics: Vec<Value>,
    /// The newest frame, its metric rows removed (they are in `metrics`).
    last_frame: Option<Value>,
    /// The newest pose of every dynamic obstacle that moved, by obstacle index.
    moved: std::collections::BTreeMap<u64, Value>,
    end: Option<Arc<str>>,
}

/// One run, shared by its thread and the server.
pub struct Run {
    pub id: u64,
    control: Mutex<Control>,
    log: Mutex<Log>,
    tx: broadcast::Sender<Arc<str>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// An SSE event: `event` name and JSON data.
fn event(name: &str, data: &Value) -> Arc<str> {
    format!("{name}\n{data}").into()
}

impl Run {
    /// Pauses or resumes.
    pub fn set_paused(&self, paused: bool) {
        lock(&self.control).paused = paused;
    }

    /// Asks the run to stop (it then writes its run directory).
    pub fn stop(&self) {
        lock(&self.control).stop = true;
    }

    /// Simulated seconds per wall second (0: as fast as possible).
    pub fn set_speed(&self, speed: f64) {
        lock(&self.control).speed = if speed.is_finite() {
            speed.max(0.0)
        } else {
            0.0
        };
    }

    /// Moves the PSO target (the dynamic models with id 0) at the next step.
    pub fn move_target(&self, xy_m: [f64; 2]) {
        lock(&self.control).target_xy_m = Some(xy_m);
    }

    /// True once the run directory is written (or writing failed).
    pub fn ended(&self) -> bool {
        lock(&self.log).end.is_some()
    }

    /// The events so far (scene, all metric rows, the last frame, the end) and a receiver of
    /// the ones to come, taken under one lock so nothing falls between.
    pub fn subscribe(&self) -> (Vec<Arc<str>>, broadcast::Receiver<Arc<str>>) {
        let log = lock(&self.log);
        let mut past = Vec::new();
        past.extend(log.scene.clone());
        if !log.metrics.is_empty() {
            past.push(event("metrics", &Value::Array(log.metrics.clone())));
        }
        if let Some(f) = &log.last_frame {
            let mut f = f.clone();
            f["moved"] = Value::Array(log.moved.values().cloned().collect());
            past.push(event("frame", &f));
        }
        past.extend(log.end.clone());
        (past, self.tx.subscribe())
    }

    fn publish(&self, update: impl FnOnce(&mut Log) -> Arc<str>) {
        let mut log = lock(&self.log);
        let e = update(&mut log);
        // No subscriber is fine: the log keeps what a late one needs.
        let _ = self.tx.send(e);
    }
}

/// Starts `scenario` on a new thread; the world is built there (plugin handles stay on it).
/// Returns once the world is built, or with the error `coflyers sim` prints.
pub fn start(
    id: u64,
    scenario: Scenario,
    speed: f64,
    backend: Arc<dyn Backend>,
    runs_dir: PathBuf,
) -> Result<Arc<Run>, String> {
    let (tx, _) = broadcast::channel(CHANNEL_CAPACITY);
    let run = Arc::new(Run {
        id,
        control: Mutex::new(Control::default()),
        log: Mutex::new(Log::default()),
        tx,
    });
    run.set_speed(speed);
    let (built_tx, built_rx) = std::sync::mpsc::channel();
    let thread_run = Arc::clone(&run);
    std::thread::Builder::new()
        .name(format!("studio-sim-{id}"))
        .spawn(move || {
            let world = match backend.build_world(&scenario) {
                Ok(w) => {
                    let _ = built_tx.send(Ok(()));
                    w
                }
                Err(e) => {
                    let _ = built_tx.send(Err(e));
                    return;
                }
            };
            fly(&thread_run, world, &scenario, backend.as_ref(), &runs_dir);
        })
        .map_err(|e| format!("cannot start the simulation thread: {e}"))?;
    built_rx
        .recv()
        .map_err(|_| "the simulation thread ended before building its world".to_string())??;
    Ok(run)
}

/// The run thread's state between frames.
struct Pace {
    agents: Vec<AgentObservation>,
    metrics_sent: usize,
    moved: Vec<[f64; 6]>,
    anchor: Instant,
    anchor_t_s: f64,
    last_frame: Instant,
    speed: f64,
}

/// The run thread: publishes the scene, flies to the end, writes the run directory.
fn fly(
    run: &Run,
    mut world: World,
    scenario: &Scenario,
    backend: &dyn Backend,
    runs_dir: &std::path::Path,
) {
    let wall0 = Instant::now();
    let scene = events::scene(&world);
    run.publish(|log| {
        let e = event("scene", &scene);
        log.scene = Some(e.clone());
        e
    });
    let mut pace = Pace {
        agents: vec![AgentObservation::default(); scenario.number],
        metrics_sent: 0,
        moved: Vec::new(),
        anchor: Instant::now(),
        anchor_t_s: 0.0,
        last_frame: Instant::now(),
        speed: f64::NAN,
    };
    let end = run_until_end(run, &mut world, &mut pace);
    emit_frame(run, &world, &mut pace);
    let wall_s = wall0.elapsed().as_secs_f64();
    let written = backend.write_run(runs_dir, scenario, &world, wall_s, &end);
    let end_json = end_event(&world, &end, written, runs_dir);
    run.publish(|log| {
        let e = event("end", &end_json);
        log.end = Some(e.clone());
        e
    });
}

/// What the control says for the next round.
enum Next {
    Stop,
    Wait,
    Go(f64),
}

/// Applies the page's requests (target, pause, speed) between steps.
fn poll_control(run: &Run, world: &mut World, pace: &mut Pace) -> Next {
    let (paused, stop, speed, target) = {
        let mut c = lock(&run.control);
        (c.paused, c.stop, c.speed, c.target_xy_m.take())
    };
    if stop {
        return Next::Stop;
    }
    if let Some(xy) = target {
        move_target(world, xy);
    }
    if paused || speed != pace.speed {
        // Pacing restarts from here after a pause or a change of speed.
        pace.speed = speed;
        pace.anchor = Instant::now();
        pace.anchor_t_s = world.time_s();
    }
    if paused { Next::Wait } else { Next::Go(speed) }
}

/// Steps, paced, publishing frames, until the end, a stop or a fault.
fn run_until_end(run: &Run, world: &mut World, pace: &mut Pace) -> RunEnd {
    loop {
        let speed = match poll_control(run, world, pace) {
            Next::Stop => {
                return RunEnd::Stopped {
                    time_s: world.time_s(),
                };
            }
            Next::Wait => {
                std::thread::sleep(Duration::from_millis(30));
                continue;
            }
            Next::Go(speed) => speed,
        };
        match advance(world, speed, pace) {
            Ok(true) => {
                // Paced runs catch up step by step: frames still come at most every period.
                let since = pace.last_frame.elapsed();
                if speed > 0.0 && since < FRAME_PERIOD {
                    std::thread::sleep(FRAME_PERIOD - since);
                }
                emit_frame(run, world, pace);
            }
            Ok(false) => return RunEnd::Completed,
            Err(e) => return RunEnd::Fault(e),
        }
        wait_for_wall(world, speed, pace);
    }
}

fn move_target(world: &mut World, xy: [f64; 2]) {
    let z = world
        .map()
        .obstacles
        .iter()
        .find(|o| o.id == 0 && o.is_static == 0)
        .map(|o| o.position_m[2]);
    if let Some(z) = z {
        world.move_dynamic_model(0, [xy[0], xy[1], z]);
    }
}

/// Steps until a frame is due: [`FRAME_PERIOD`] of wall time, or (paced) the simulated time
/// the wall clock allows. `Ok(false)` once finished.
fn advance(world: &mut World, speed: f64, pace: &Pace) -> Result<bool, String> {
    let t0 = Instant::now();
    loop {
        match world.step() {
            Ok(true) => {}
            Ok(false) => return Ok(false),
            Err(e) => return Err(crate::scenarios::error_chain(&e)),
        }
        if t0.elapsed() >= FRAME_PERIOD {
            return Ok(true);
        }
        if speed > 0.0 {
            let allowed = pace.anchor_t_s + pace.anchor.elapsed().as_secs_f64() * speed;
            if world.time_s() >= allowed {
                return Ok(true);
            }
        }
    }
}

fn wait_for_wall(world: &World, speed: f64, pace: &Pace) {
    if speed <= 0.0 {
        return;
    }
    let due_s = (world.time_s() - pace.anchor_t_s) / speed;
    let ahead = due_s - pace.anchor.elapsed().as_secs_f64();
    if ahead > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(
            ahead.min(FRAME_PERIOD.as_secs_f64()),
        ));
    }
}

fn emit_frame(run: &Run, world: &World, pace: &mut Pace) {
    pace.last_frame = Instant::now();
    world.motion().observe(&mut pace.agents);
    let rows = events::metric_rows(world, pace.metrics_sent);
    pace.metrics_sent = world.metrics().len();
    let moved = events::moved_obstacles(world, &mut pace.moved);
    let mut frame = events::frame(world, &pace.agents, rows.clone(), moved);
    run.publish(|log| {
        log.metrics.extend(rows);
        if let Some(moved) = frame["moved"].as_array() {
            for m in moved {
                log.moved
                    .insert(m["index"].as_u64().unwrap_or(u64::MAX), m.clone());
            }
        }
        let e = event("frame", &frame);
        frame["metrics"] = Value::Array(Vec::new());
        log.last_frame = Some(frame);
        e
    });
}

fn end_event(
    world: &World,
    end: &RunEnd,
    written: Result<PathBuf, String>,
    runs_dir: &std::path::Path,
) -> Value {
    let avg = world.averages();
    let (state, message) = match end {
        RunEnd::Completed => ("completed", String::new()),
        RunEnd::Stopped { time_s } => ("stopped", format!("stopped at t = {time_s} s")),
        RunEnd::Fault(e) => ("fault", e.clone()),
    };
    let (run_dir, write_error) = match written {
        Ok(dir) => (
            dir.strip_prefix(runs_dir)
                .unwrap_or(&dir)
                .display()
                .to_string(),
            None,
        ),
        Err(e) => (String::new(), Some(e)),
    };
    json!({
        "state": state, "message": message, "t_s": world.time_s(),
        "fitness": if avg.fitness.is_finite() { json!(avg.fitness) } else { Value::Null },
        "means": avg.means.iter().map(|(n, v)| json!([n, if v.is_finite() { json!(v) } else { Value::Null }])).collect::<Vec<_>>(),
        "run": run_dir, "write_error": write_error,
    })
}

/// The current run, if any (a new start stops the previous one).
#[derive(Default)]
pub struct Hub {
    current: Mutex<Option<Arc<Run>>>,
    next_id: std::sync::atomic::AtomicU64,
}

impl Hub {
    /// A fresh run id.
    pub fn next_id(&self) -> u64 {
        self.next_id
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            + 1
    }

    /// The current run.
    pub fn current(&self) -> Option<Arc<Run>> {
        lock(&self.current).clone()
    }

    /// Makes `run` current, stopping the previous one.
    pub fn replace(&self, run: Arc<Run>) {
        if let Some(old) = lock(&self.current).replace(run) {
            old.stop();
        }
    }
}
