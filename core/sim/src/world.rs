//! The simulated world and its main loop, in the original's order (spec §6, reference README):
//! observe → noise → (upper tick: lidar, swarm plugin, evaluation) → (bottom tick: controller)
//! → dynamics → periodic wrap → record.

use coflyers_abi::host::{HostError, PluginHandle};
use coflyers_abi::{
    AgentObservation, Capacity, CommandFault, CommandVerdict, ControlMode, ParamSpec, RandomSource,
    ShillAgent, UpperCommand,
};

use crate::evaluation::metric::{MAX_WIDTH, Metric};
use crate::map::{Map, MapError};
use crate::motion::MotionSwarm;
use crate::motion::params::MotionModelKind;
use crate::noise::add_velocity_noise;
use crate::record::{Averages, MetricSeries, Scene, SceneTerrain, Trajectory};
use crate::rng::SimRng;
use crate::scenario::{ConfigError, Scenario};
use crate::sensor::Lidar;
use crate::surroundings::Surroundings;
use crate::unit::{UnitError, UnitModel};
use coflyers_fastmath::Simd;

/// Why a world could not be built or stepped.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{place}: {message}")]
    Invalid { place: String, message: String },
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("unit model")]
    Unit(#[from] UnitError),
    #[error("swarm plugin `{plugin}`: {message}")]
    PluginCreate { plugin: String, message: String },
    /// The message holds the host's error, so it is not a `source` (not repeated in a chain).
    #[error("swarm plugin `{plugin}` at t = {time_s} s: {error}")]
    PluginStep {
        plugin: String,
        time_s: f64,
        error: Box<HostError>,
    },
    /// A command with a NaN/inf row or an unknown mode; the drone was switched to hover.
    #[error(
        "swarm plugin `{plugin}` at t = {time_s} s: drone {drone}: {what}; the drone hovers in place"
    )]
    PluginOutput {
        plugin: String,
        time_s: f64,
        drone: u32,
        what: String,
    },
}

/// Number of whole `dt` steps in `span` (bounded by the scenario's validation).
fn floor_steps(span: f64, dt: f64) -> u64 {
    crate::scenario::whole_steps(span, dt) as u64
}

/// Plugin parameter values for `scenario.swarm.<name>`, in declaration order; missing ones take
/// the plugin's default. Unknown names and out-of-bound values are errors naming the place.
pub fn plugin_values(
    scenario: &Scenario,
    name: &str,
    specs: &[ParamSpec],
) -> Result<Vec<f64>, WorldError> {
    // SAFETY: spec strings are 'static in the plugin image, which the caller keeps loaded.
    let spec_name = |s: &ParamSpec| unsafe { s.name.as_str() }.to_string();
    let given = scenario.swarm.get(name);
    if let Some(given) = given {
        for key in given.keys() {
            if !specs.iter().any(|s| spec_name(s) == *key) {
                let known: Vec<String> = specs.iter().map(spec_name).collect();
                return Err(WorldError::Invalid {
                    place: scenario.origin.describe(&format!("swarm.{name}.{key}")),
                    message: format!(
                        "plugin `{name}` has no parameter `{key}` (it has: {})",
                        known.join(", ")
                    ),
                });
            }
        }
    }
    let mut values = Vec::with_capacity(specs.len());
    for s in specs {
        let n = spec_name(s);
        let v = given.and_then(|g| g.get(&n)).copied().unwrap_or(s.default);
        if !s.accepts(v) {
            return Err(WorldError::Invalid {
                place: scenario.origin.describe(&format!("swarm.{name}.{n}")),
                message: format!(
                    "{v} is outside the declared range [{}, {}]",
                    s.lower, s.upper
                ),
            });
        }
        values.push(v);
    }
    Ok(values)
}

/// Builds a plugin instance from parameter values and capacities.
pub type PluginFactory<'a> =
    dyn FnMut(&[f64], Capacity) -> Result<Box<dyn PluginHandle>, String> + 'a;

/// A running simulation.
pub struct World {
    scenario: Scenario,
    plugin_name: String,
    plugin: Box<dyn PluginHandle>,
    motion: MotionSwarm,
    /// Map, shills and lidar (scanned at every upper tick before the plugin), built as the
    /// commander builds them.
    env: Surroundings,
    eval: Metric,
    rng: SimRng,
    dt_s: f64,
    upper_s: f64,
    bottom_s: f64,
    rate_upper: u64,
    rate_bottom: u64,
    interval_save: u64,
    total_steps: u64,
    /// The original's loop counter: 1 at t = 0.
    count: u64,
    truth: Vec<AgentObservation>,
    noisy: Vec<AgentObservation>,
    commands: Vec<UpperCommand>,
    nudges: Vec<[f64; 2]>,
    trajectory: Trajectory,
    record_trajectory: bool,
    metrics: MetricSeries,
    faults: u64,
    /// The kernel copy of the per-tick command check.
    simd: Simd,
    /// robotsim's realistic unit model, when `unit.activate`.
    unit: Option<UnitModel>,
}

impl World {
    /// Builds the world: map and shills, initial states (drawing from the scenario stream in the
    /// original's order), the plugin, and the t = 0 upper and bottom ticks.
    pub fn new(
        scenario: &Scenario,
        plugin_name: &str,
        specs: &[ParamSpec],
        make_plugin: &mut PluginFactory<'_>,
    ) -> Result<Self, WorldError> {
        let s = scenario.clone();
        let n = s.number;
        let Some(eval) = Metric::from_name(&s.evaluation_metric_type, &s.evaluation, n) else {
            return Err(WorldError::Invalid {
                place: s.origin.describe("evaluation_metric_type"),
                message: format!(
                    "unknown metric `{}` (available: {})",
                    s.evaluation_metric_type,
                    Metric::KNOWN.join(", ")
                ),
            });
        };
        let (upper_s, bottom_s, rate_upper, rate_bottom) = s.effective_sample_times();
        let (rate_upper, rate_bottom) = (rate_upper as u64, rate_bottom as u64);
        let dt_s = s.sample_time_motion;
        let env = Surroundings::from_scenario(&s, n)?;
        let values = plugin_values(&s, plugin_name, specs)?;
        let plugin = make_plugin(
            &values,
            Capacity {
                max_agents: n,
                max_shills: env.shills().len(),
            },
        )
        .map_err(|message| WorldError::PluginCreate {
            plugin: plugin_name.to_string(),
            message,
        })?;

        let mut rng = SimRng::new(s.rng, s.seed);
        let positions = s.initial_positions(&mut || rng.uniform())?;
        let velocities = initial_velocities(s.motion_model_type, n, &mut rng);
        let motion_params = s.unit.motion_params(&s.motion);
        let motion = MotionSwarm::new(s.motion_model_type, &motion_params, &positions, &velocities);

        let interval_save = floor_steps(s.time_interval_save, dt_s).max(1);
        let total_steps = floor_steps(s.time_max, dt_s);
        let blank = AgentObservation::default();
        let mut truth = vec![blank; n];
        for (i, a) in truth.iter_mut().enumerate() {
            a.id = i as u32;
        }
        // Upper ticks of the whole run (t = 0 included), so recording never reallocates.
        let upper_capacity = (total_steps / rate_upper + 2) as usize;
        let metrics = MetricSeries {
            names: eval.names().iter().map(|s| s.to_string()).collect(),
            times_s: Vec::with_capacity(upper_capacity),
            values: Vec::with_capacity(upper_capacity * eval.width()),
        };
        let mut world = Self {
            eval,
            scenario: s,
            plugin_name: plugin_name.to_string(),
            plugin,
            motion,
            env,
            rng,
            dt_s,
            upper_s,
            bottom_s,
            rate_upper,
            rate_bottom,
            interval_save,
            total_steps,
            count: 1,
            noisy: truth.clone(),
            truth,
            commands: vec![UpperCommand::default(); n],
            nudges: vec![[0.0; 2]; n],
            trajectory: Trajectory {
                n_agents: n,
                ..Trajectory::default()
            },
            record_trajectory: true,
            metrics,
            faults: 0,
            simd: Simd::detect(),
            unit: None,
        };
        // t = 0, count = 1 (before the original's loop). One full observation, then the
        // updates of what moves.
        world.motion.observe(&mut world.truth);
        world.observe();
        if world.scenario.unit.activate {
            let unit = UnitModel::new(&world.scenario.unit, upper_s, world.scenario.seed, {
                world.observed()
            })?;
            world.unit = Some(unit);
        }
        let fault = world.upper_tick(0.0);
        world
            .motion
            .bottom_control(true, &world.commands, world.bottom_s);
        world.trajectory.push(0.0, &world.truth);
        fault?;
        Ok(world)
    }

    /// The true observation, and the noisy one when there is noise (without noise the plugin
    /// reads the truth itself: the copy would equal it, and zero noise draws nothing).
    fn observe(&mut self) {
        self.motion.observe_update(&mut self.truth);
        let std_mps = self.scenario.noise.velocity_noise;
        if std_mps != 0.0 {
            add_velocity_noise(&self.truth, std_mps, &mut self.rng, &mut self.noisy);
        }
    }

    /// What the swarm algorithm would see without the unit model: the noisy observation when
    /// there is noise, else the truth.
    fn observed(&self) -> &[AgentObservation] {
        if self.scenario.noise.velocity_noise != 0.0 {
            &self.noisy
        } else {
            &self.truth
        }
    }

    /// Lidar from the true poses (when on), swarm command from the noisy observation, then
    /// evaluation on the truth (draw order of the original: the plugin's draws, then the
    /// metric's: 2·N nudges for evaluation_0; the lidar draws nothing).
    fn upper_tick(&mut self, time_s: f64) -> Result<(), WorldError> {
        self.env.scan(&self.truth);
        let (env, lidar) = self.env.views();
        let observed: &[AgentObservation] = if self.scenario.noise.velocity_noise != 0.0 {
            &self.noisy
        } else {
            &self.truth
        };
        // With the unit model, the plugin runs at position refreshes only (its target is held
        // in between) and sees the degraded per-observer view.
        let (call, agents, views, dt_s) = match self.unit.as_mut() {
            None => (true, observed, Default::default(), self.upper_s),
            Some(u) => {
                let refresh = u.observe(observed);
                let u = &*u;
                (
                    refresh,
                    u.broadcast(),
                    u.views(),
                    self.scenario.unit.t_gps_s,
                )
            }
        };
        let random = RandomSource::lend(&mut self.rng);
        let result = if call {
            self.plugin.instance().step_with_views(
                time_s,
                dt_s,
                agents,
                views,
                &env,
                lidar.as_ref(),
                random,
                &mut self.commands,
            )
        } else {
            Ok(())
        };
        let mut fault = result.err().map(|source| {
            // A failed step leaves the commands undefined: hover everyone.
            for (c, a) in self.commands.iter_mut().zip(&self.truth) {
                *c = hover(a);
            }
            WorldError::PluginStep {
                plugin: self.plugin_name.clone(),
                time_s,
                error: Box::new(source),
            }
        });
        if fault.is_none() && call {
            fault = self.check_commands(time_s);
            if let Some(u) = &self.unit {
                u.correct_commands(&mut self.commands);
            }
        }
        if fault.is_some() {
            self.faults += 1;
        }
        if self.eval.draws_per_agent() == 2 {
            for nudge in self.nudges.iter_mut() {
                *nudge = [self.rng.uniform(), self.rng.uniform()];
            }
        }
        let mut row = [0.0; MAX_WIDTH];
        let row = &mut row[..self.eval.width()];
        self.eval
            .evaluate(&self.truth, self.env.map(), &self.nudges, row);
        self.metrics.times_s.push(time_s);
        self.metrics.values.extend_from_slice(row);
        fault.map_or(Ok(()), Err)
    }

    /// Applies [`UpperCommand::validate`], the rule both hosts share: a command with mode NONE
    /// (no command) is replaced by hover at the observed position, as is an invalid one (unknown
    /// mode, a non-finite row), and the first invalid one is reported.
    fn check_commands(&mut self, time_s: f64) -> Option<WorldError> {
        // The branch-free pass agrees with `validate` on "every command is `Fly`".
        if crate::commands::all_valid(self.simd, &self.commands) {
            return None;
        }
        let mut first = None;
        for (c, a) in self.commands.iter_mut().zip(&self.truth) {
            match c.validate() {
                Ok(CommandVerdict::Fly) => {}
                Ok(CommandVerdict::NoCommand) => *c = hover(a),
                Err(fault) => {
                    let what = match fault {
                        CommandFault::UnknownMode(m) => format!("unknown control mode {m}"),
                        CommandFault::NonFinite { .. } => {
                            format!("non-finite command {:?}", c.rows())
                        }
                    };
                    *c = hover(a);
                    first.get_or_insert(WorldError::PluginOutput {
                        plugin: self.plugin_name.clone(),
                        time_s,
                        drone: a.id,
                        what,
                    });
                }
            }
        }
        first
    }

    /// Advances one motion step. Returns `Ok(false)` once `time_max` is reached.
    ///
    /// A plugin fault is returned as an error after the affected drones were switched to hover;
    /// the world stays consistent and may be stepped on.
    pub fn step(&mut self) -> Result<bool, WorldError> {
        if self.is_finished() {
            return Ok(false);
        }
        self.count += 1;
        let t = (self.count - 1) as f64 * self.dt_s;
        let upper = self.count.is_multiple_of(self.rate_upper);
        let save = self.record_trajectory && (self.count - 1).is_multiple_of(self.interval_save);
        // The original observes every step; only upper ticks and saved frames read it, and the
        // noise has its own stream, so observing lazily changes no result.
        let mut fault = Ok(());
        if upper {
            self.observe();
            fault = self.upper_tick(t);
        } else if save {
            self.motion.observe_update(&mut self.truth);
        }
        if self.count.is_multiple_of(self.rate_bottom) {
            self.motion
                .bottom_control(false, &self.commands, self.bottom_s);
        }
        // The dynamics and the periodic wrap in one pass (the dynamic obstacles move
        // independently of the agents, so their update may follow).
        let arena = self.env.map().arena;
        self.motion
            .step_wrapped(self.dt_s, arena.min_m, arena.max_m, arena.periodic_axes);
        if let Some(u) = self.unit.as_mut().filter(|u| u.has_outer_noise()) {
            let dt_s = self.dt_s;
            self.motion
                .for_each_velocity(|v| u.perturb_velocity(dt_s, v));
        }
        self.env.advance(t, self.dt_s);
        if save {
            // The pre-update observation, labelled with the time of the state it holds.
            self.trajectory
                .push((self.count - 2) as f64 * self.dt_s, &self.truth);
        }
        if self.is_finished() && self.record_trajectory {
            // Unlike the original (bug #5), append the final state instead of overwriting.
            let end = self.time_s();
            self.motion.observe(&mut self.truth);
            if self.trajectory.times_s.last() != Some(&end) {
                self.trajectory.push(end, &self.truth);
            }
        }
        fault.map(|()| !self.is_finished())
    }

    /// Runs to the end; `progress(done, total)` is called every upper step.
    /// Plugin faults are returned at once (the drones already hover).
    pub fn run(&mut self, progress: &mut dyn FnMut(u64, u64)) -> Result<(), WorldError> {
        while self.step()? {
            if self.count.is_multiple_of(self.rate_upper) {
                progress(self.steps_done(), self.total_steps);
            }
        }
        progress(self.steps_done(), self.total_steps);
        Ok(())
    }

    /// True once every motion step was taken.
    pub fn is_finished(&self) -> bool {
        self.steps_done() >= self.total_steps
    }

    /// Motion steps taken.
    pub fn steps_done(&self) -> u64 {
        self.count - 1
    }

    /// Motion steps of the whole run.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Simulated time of the true state, s.
    pub fn time_s(&self) -> f64 {
        self.steps_done() as f64 * self.dt_s
    }

    /// Upper-control ticks so far (including t = 0).
    pub fn upper_steps(&self) -> usize {
        self.metrics.len()
    }

    /// Number of plugin faults so far.
    pub fn faults(&self) -> u64 {
        self.faults
    }

    /// Turns trajectory recording off (benchmarks).
    pub fn set_record_trajectory(&mut self, on: bool) {
        self.record_trajectory = on;
    }

    /// The scenario being flown.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The motion model (full internal states).
    pub fn motion(&self) -> &MotionSwarm {
        &self.motion
    }

    /// The upper commands in force.
    pub fn commands(&self) -> &[UpperCommand] {
        &self.commands
    }

    /// The map (faces, obstacles, terrain) as it is now.
    pub fn map(&self) -> &Map {
        self.env.map()
    }

    /// Moves the dynamic map models with user id `id` to `position_m` between steps (the
    /// studio's dragged PSO target, id 0); returns how many moved. See [`Map::move_dynamic`].
    pub fn move_dynamic_model(&mut self, id: i32, position_m: [f64; 3]) -> usize {
        self.env.map_mut().move_dynamic(id, position_m)
    }

    /// The lidar and its last scan (taken at the last upper tick), when `sensor.activate`.
    pub fn lidar(&self) -> Option<&Lidar> {
        self.env.lidar()
    }

    /// The realistic unit model, when `unit.activate`.
    pub fn unit(&self) -> Option<&UnitModel> {
        self.unit.as_ref()
    }

    /// The shill agents given to the plugin.
    pub fn shills(&self) -> &[ShillAgent] {
        self.env.shills()
    }

    /// Uniform draws taken from the scenario stream so far.
    pub fn uniform_draws(&self) -> u64 {
        self.rng.uniform_draws()
    }

    /// Recorded frames.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Per-upper-step metrics.
    pub fn metrics(&self) -> &MetricSeries {
        &self.metrics
    }

    /// Fitness and averaged metrics over every evaluated step (spec §3.2–3.4; unlike the
    /// original, never over unfilled columns, bug #8).
    pub fn averages(&self) -> Averages {
        let (fitness, means) = self.eval.average(&self.metrics.values);
        Averages {
            fitness,
            means: self
                .eval
                .names()
                .iter()
                .zip(means)
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
        }
    }

    /// Arena, obstacle faces and terrain for drawing (range walls are drawn from the arena
    /// bounds; the terrain is downsampled to at most [`SceneTerrain::MAX_SIDE`] cells a side).
    ///
    /// The original's drawing convention: a static instance of a model whose STL is
    /// `<name>_rough.stl` is drawn with `<name>.stl` when that file exists beside it
    /// ([`smooth_stl`]), placed by the same parameters; perception and collisions keep the rough
    /// mesh. Dynamic instances and builtin meshes are drawn as simulated. If the smooth files
    /// cannot be read, the rough faces are drawn.
    pub fn scene(&self) -> Scene {
        let smooth = self.smooth_faces();
        let faces = self
            .env
            .map()
            .obstacles
            .iter()
            .enumerate()
            .filter(|(_, o)| o.id != crate::map::WALL_ID)
            .flat_map(|(j, o)| match smooth.as_ref().and_then(|s| s.get(j)) {
                Some(Some(f)) => f.clone(),
                _ => {
                    let start = o.first_face as usize;
                    self.env.map().faces[start..start + o.face_count as usize].to_vec()
                }
            })
            .collect();
        let terrain = self.env.map().terrain().map(|t| {
            SceneTerrain::downsampled(
                t.rows(),
                t.cols(),
                t.heights_m(),
                t.cell_position_m(0, 0),
                [t.cell_m()[0], t.cell_m()[1]],
                SceneTerrain::MAX_SIDE,
            )
        });
        Scene {
            arena: self.env.map().arena,
            faces,
            terrain,
        }
    }

    /// Per obstacle (map order), the smooth faces to draw instead of the simulated ones, or
    /// `None` when no model has a smooth file (or building the smooth map fails).
    fn smooth_faces(&self) -> Option<Vec<Option<Vec<coflyers_abi::Face>>>> {
        let p = &self.scenario.map;
        if !p.activate {
            return None;
        }
        let swaps: Vec<Option<std::path::PathBuf>> =
            p.model.iter().map(|m| smooth_stl(&m.stl)).collect();
        if swaps.iter().all(Option::is_none) {
            return None;
        }
        let mut params = p.clone();
        params.terrain = None;
        params.shill.activate = false;
        for (m, swap) in params.model.iter_mut().zip(&swaps) {
            if let Some(path) = swap {
                m.stl = path.clone();
            }
        }
        let smooth = Map::from_params(&params).ok()?;
        let mut out = Vec::with_capacity(self.env.map().obstacles.len());
        for (m, swap) in p.model.iter().zip(&swaps) {
            for inst in m.instances().ok()? {
                let j = out.len();
                let view = smooth.obstacles.get(j)?;
                out.push((swap.is_some() && inst.is_static).then(|| {
                    let start = view.first_face as usize;
                    smooth.faces[start..start + view.face_count as usize].to_vec()
                }));
            }
        }
        Some(out)
    }
}

/// The smooth mesh drawn for `stl`: `<dir>/<name>.stl` for `<dir>/<name>_rough.stl` (suffix
/// matched case-insensitively) when that file exists; `None` otherwise and for builtin meshes.
pub fn smooth_stl(stl: &std::path::Path) -> Option<std::path::PathBuf> {
    let name = stl.file_name()?.to_str()?;
    if stl
        .to_str()
        .is_some_and(|s| s.starts_with(crate::map::primitive::PREFIX))
    {
        return None;
    }
    let cut = name.len().checked_sub("_rough.stl".len())?;
    if !name.is_char_boundary(cut) || !name[cut..].eq_ignore_ascii_case("_rough.stl") {
        return None;
    }
    let smooth = stl.with_file_name(format!("{}{}", &name[..cut], &name[cut + 6..]));
    smooth.is_file().then_some(smooth)
}

/// Hold the current position (the safe behaviour for a bad command).
fn hover(a: &AgentObservation) -> UpperCommand {
    UpperCommand {
        mode: ControlMode::HOVER,
        position_m: a.position_m,
        yaw_rad: a.attitude_rad[0],
        ..UpperCommand::default()
    }
}

/// Initial velocities (spec §5.8): U(−0.5, 0.5)·1e-3 m/s per component, drawn column-major
/// (rand(3,N) for point models, rand(2,N) with vz = 0 for the quadcopter).
fn initial_velocities(kind: MotionModelKind, n: usize, rng: &mut SimRng) -> Vec<[f64; 3]> {
    let rows = if kind == MotionModelKind::Quadcopter {
        2
    } else {
        3
    };
    (0..n)
        .map(|_| {
            let mut v = [0.0; 3];
            for x in v.iter_mut().take(rows) {
                *x = (rng.uniform() - 0.5) * 1e-3;
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::floor_steps;

    #[test]
    fn step_counts_match_the_original() {
        assert_eq!(floor_steps(401.0, 0.0025), 160_400);
        assert_eq!(floor_steps(400.0, 0.1), 4000);
        assert_eq!(floor_steps(1.0, 0.0025), 400);
        assert_eq!(floor_steps(0.1, 0.1), 1);
        assert_eq!(floor_steps(0.0999, 0.1), 0);
    }
}
