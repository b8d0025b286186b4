//! [`VirtualFleet`]: the fleet's drones under the scenario's motion model, with the behaviour
//! of a real bridge (takeoff, hover, land, motors off, failsafes, battery).
//!
//! Behaviour per command (payloads as [`CommandKind`] documents):
//! * TAKEOFF h: fly to (x, y, h) at the xy where the takeoff began, the height setpoint moving
//!   at [`VERTICAL_SPEED_MPS`]; a landed drone lifts off only on TAKEOFF (to a height above
//!   where it rests). Liftoff restarts the bottom controllers' memories (PID integrators) of
//!   the whole fleet, which the quadcopter model otherwise winds up while held on the ground.
//! * HOVER: hold the position (and yaw) latched when the hover began.
//! * LAND h: descend at the latched xy to h (≥ 0), the setpoint moving at
//!   [`VERTICAL_SPEED_MPS`]; once within [`LAND_TOLERANCE_M`] of it and
//!   slower than [`LAND_SPEED_MPS`] vertically, or on reaching the ground (the point-mass
//!   loops overshoot), the drone is landed: motors off, it stays still.
//! * POSITION / VELOCITY / VELOCITY_HORIZONTAL / ACCELERATION: the motion model's control modes
//!   5–8 (point_mass_rotation has no mode 8 and holds in place, as in the simulator).
//! * ATTITUDE, FULL_STATE: the point-mass models cannot follow them: hover, counted
//!   in [`FleetCounters::unsupported`].
//! * EMERGENCY: motors off; the drone falls ballistically (gravity, no drag) to z = 0 and stays.
//! * NONE keeps the behaviour in force; ARM does nothing (virtual motors need no arming).
//! * A flying drone that reaches z ≤ 0 while descending (other than in TAKEOFF) touches down
//!   and is landed.
//! * Flight commands for a landed or falling drone are ignored and counted
//!   ([`FleetCounters::ignored`]); so are commands for ids the fleet does not serve and
//!   invalid ones (unknown kind, non-finite payload).
//!
//! Commander silence is the bridge runtime's (`coflyers-bridge-runtime`): its watchdog sends
//! this fleet HOVER, then LAND 0, like any command.
//!
//! Battery model: starts full (1.0) and drains linearly: `1 / battery_flight_s` per second
//! while flying (so a full battery lasts `battery_flight_s` of flight), 50 times slower on the
//! ground. Below [`BATTERY_LOW_FRAC`] the state carries FLAG_BATTERY_LOW; below
//! [`BATTERY_CRITICAL_FRAC`] a flying drone lands (FLAG_FAILSAFE) and will not take off again.
//!
//! While landed or falling, the model agent is held at the drone's resting point (for a fall,
//! where it will hit the ground), so a later takeoff starts from where the drone rests; the
//! reported state is the resting (or falling) state itself.

use coflyers_abi::{AgentObservation, ControlMode, UpperCommand};
use coflyers_sim::motion::MotionSwarm;
use coflyers_sim::rng::SimRng;
use coflyers_sim::scenario::{ConfigError, Scenario};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState, MAX_FLEET_DRONES};

/// A LAND is complete within this distance of its height, m.
pub const LAND_TOLERANCE_M: f64 = 0.03;
/// ... and when the drone descends slower than this, m/s.
pub const LAND_SPEED_MPS: f64 = 0.15;
/// Below this charge the state carries FLAG_BATTERY_LOW.
pub const BATTERY_LOW_FRAC: f64 = 0.2;
/// Below this charge a flying drone lands and a landed one refuses to take off.
pub const BATTERY_CRITICAL_FRAC: f64 = 0.05;
/// TAKEOFF and LAND move the height setpoint at this speed, m/s (as real drones' takeoff and
/// landing ramps do; a step would make the quadcopter's PID overshoot).
pub const VERTICAL_SPEED_MPS: f64 = 0.5;
/// The ground drains the battery this many times slower than flight.
const IDLE_DRAIN_RATIO: f64 = 50.0;

/// Why a virtual fleet cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SimBridgeError {
    /// The scenario cannot be read or its initial positions computed.
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// A fleet drone id has no agent in the scenario.
    #[error(
        "drone {drone} has no agent in the scenario ({place}: number = {number}, agents 0..{last})",
        last = number.saturating_sub(1)
    )]
    DroneOutsideScenario {
        drone: u32,
        number: usize,
        place: String,
    },
    /// A setting that is not allowed; `place` names where it came from.
    #[error("{place}: {message}")]
    Setting { place: String, message: String },
}

/// What the fleet is built with (besides the scenario).
#[derive(Clone, Debug, PartialEq)]
pub struct VirtualFleetConfig {
    /// Global drone ids; drone `d` starts at the scenario's agent `d`.
    pub drones: Vec<u32>,
    /// Start in the air at the scenario's initial heights, hovering; otherwise on the ground
    /// (z = 0) below them.
    pub airborne: bool,
    /// Flight time of a full battery, s.
    pub battery_flight_s: f64,
    /// If `advance` falls behind by more than this, the excess is skipped, not simulated, s.
    pub max_catch_up_s: f64,
}

impl VirtualFleetConfig {
    /// Defaults for `drones`: on the ground, 15 min of flight per battery, catch up at most
    /// 0.25 s.
    pub fn new(drones: Vec<u32>) -> Self {
        Self {
            drones,
            airborne: false,
            battery_flight_s: 900.0,
            max_catch_up_s: 0.25,
        }
    }
}

/// Counters since construction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FleetCounters {
    /// Valid commands for drones of the fleet.
    pub commands: u64,
    /// Commands for ids the fleet does not serve (ignored).
    pub unknown_drone: u64,
    /// Commands of unknown kind or with a non-finite payload (ignored).
    pub invalid: u64,
    /// ATTITUDE / FULL_STATE commands, flown as hover.
    pub unsupported: u64,
    /// Flight commands a landed, falling or battery-landing drone cannot follow (ignored).
    pub ignored: u64,
    /// Takeoffs from the ground.
    pub takeoffs: u64,
    /// LANDs completed (commanded or failsafe).
    pub landings: u64,
    /// Ground contacts under another command than LAND.
    pub touchdowns: u64,
    /// EMERGENCY motor stops of flying drones.
    pub emergencies: u64,
    /// Critical-battery landings.
    pub battery_lands: u64,
    /// Motion steps simulated.
    pub steps: u64,
    /// Motion steps skipped because `advance` fell behind.
    pub skipped_steps: u64,
}

/// Where a drone is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DronePhase {
    /// On the ground (or landed at a LAND height), motors off.
    Landed,
    /// Motors on, following its behaviour.
    Flying,
    /// Motors stopped in the air (EMERGENCY), falling.
    Falling,
}

/// Which failsafe is in control of a drone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Failsafe {
    None,
    Battery,
}

/// One virtual drone.
#[derive(Clone, Copy, Debug)]
struct Drone {
    phase: DronePhase,
    /// What the drone does while flying (TAKEOFF, HOVER, LAND or a control mode).
    kind: CommandKind,
    /// The model's upper command while flying.
    target: UpperCommand,
    /// Height a TAKEOFF climbs to or a LAND descends to, m; the setpoint moves there at
    /// [`VERTICAL_SPEED_MPS`].
    goal_z_m: f64,
    failsafe: Failsafe,
    battery_frac: f64,
    /// Landed / falling: where the drone rests (or will hit the ground), m, and its yaw.
    rest_m: [f64; 3],
    rest_yaw_rad: f64,
    /// Falling: ballistic state.
    fall_m: [f64; 3],
    fall_mps: [f64; 3],
}

/// The fleet's drones under one motion model. Allocates only in [`VirtualFleet::new`].
pub struct VirtualFleet {
    ids: Vec<u32>,
    drones: Vec<Drone>,
    motion: MotionSwarm,
    obs: Vec<AgentObservation>,
    commands: Vec<UpperCommand>,
    config: VirtualFleetConfig,
    dt_s: f64,
    step_ns: u64,
    bottom_s: f64,
    rate_bottom: u64,
    gravity_mps2: f64,
    /// Time of the simulated state, fleet clock (ns).
    sim_ns: u64,
    /// Latest time given to `advance` (the receive time of applied commands).
    now_ns: u64,
    /// A drone took off: restart the bottom controllers' memories at the next bottom tick.
    reset_pending: bool,
    counters: FleetCounters,
}

impl VirtualFleet {
    /// The fleet's drones at the scenario's initial positions (agent `d` for drone `d`, drawn
    /// as the simulator draws them), at rest, under the scenario's motion model and
    /// parameters, at time `start_ns` of the clock later given to [`VirtualFleet::advance`].
    pub fn new(
        scenario: &Scenario,
        config: &VirtualFleetConfig,
        start_ns: u64,
    ) -> Result<Self, SimBridgeError> {
        check_config(config)?;
        let mut ids = config.drones.clone();
        ids.sort_unstable();
        ids.dedup();
        let mut rng = SimRng::new(scenario.rng, scenario.seed);
        let initial = scenario.initial_positions(&mut || rng.uniform())?;
        let mut positions = Vec::with_capacity(ids.len());
        for &d in &ids {
            let Some(&p) = initial.get(d as usize) else {
                return Err(SimBridgeError::DroneOutsideScenario {
                    drone: d,
                    number: scenario.number,
                    place: scenario.origin.describe("number"),
                });
            };
            positions.push(if config.airborne {
                p
            } else {
                [p[0], p[1], 0.0]
            });
        }
        let (_, bottom_s, _, rate_bottom) = scenario.effective_sample_times();
        let dt_s = scenario.sample_time_motion;
        let step_ns = (dt_s * 1e9).round().max(1.0) as u64;
        let velocities = vec![[0.0; 3]; ids.len()];
        let motion = MotionSwarm::new(
            scenario.motion_model_type,
            &scenario.motion,
            &positions,
            &velocities,
        );
        let drones = positions
            .iter()
            .map(|&p| {
                let hold = hold_at(p, 0.0);
                Drone {
                    phase: if config.airborne {
                        DronePhase::Flying
                    } else {
                        DronePhase::Landed
                    },
                    kind: CommandKind::HOVER,
                    target: hold,
                    goal_z_m: 0.0,
                    failsafe: Failsafe::None,
                    battery_frac: 1.0,
                    rest_m: p,
                    rest_yaw_rad: 0.0,
                    fall_m: p,
                    fall_mps: [0.0; 3],
                }
            })
            .collect();
        let mut obs = vec![AgentObservation::default(); ids.len()];
        for (o, &d) in obs.iter_mut().zip(&ids) {
            o.id = d;
        }
        let gravity = scenario.motion.quadcopter.gravity;
        let mut fleet = Self {
            commands: vec![UpperCommand::default(); ids.len()],
            ids,
            drones,
            motion,
            obs,
            config: config.clone(),
            dt_s,
            step_ns,
            bottom_s,
            rate_bottom: rate_bottom as u64,
            gravity_mps2: if gravity.is_finite() && gravity > 0.0 {
                gravity
            } else {
                9.81
            },
            sim_ns: start_ns,
            now_ns: start_ns,
            reset_pending: false,
            counters: FleetCounters::default(),
        };
        fleet.motion.observe(&mut fleet.obs);
        fleet.fill_commands();
        fleet
            .motion
            .bottom_control(true, &fleet.commands, fleet.bottom_s);
        Ok(fleet)
    }

    /// The drone ids, ascending.
    pub fn drone_ids(&self) -> &[u32] {
        &self.ids
    }

    /// Counters since construction.
    pub fn counters(&self) -> FleetCounters {
        self.counters
    }

    /// Time of the simulated state (the clock of [`VirtualFleet::advance`]), ns.
    pub fn time_ns(&self) -> u64 {
        self.sim_ns
    }

    /// Phase of drone `id`, if the fleet serves it.
    pub fn phase(&self, id: u32) -> Option<DronePhase> {
        self.index(id).map(|i| self.drones[i].phase)
    }

    /// Number of drones in each phase: (landed, flying, falling).
    pub fn phase_counts(&self) -> (usize, usize, usize) {
        let count = |p| self.drones.iter().filter(|d| d.phase == p).count();
        (
            count(DronePhase::Landed),
            count(DronePhase::Flying),
            count(DronePhase::Falling),
        )
    }

    /// Number of drones a failsafe is in control of.
    pub fn failsafe_count(&self) -> usize {
        self.drones
            .iter()
            .filter(|d| d.failsafe != Failsafe::None)
            .count()
    }

    fn index(&self, id: u32) -> Option<usize> {
        self.ids.binary_search(&id).ok()
    }

    /// Applies one received command (see the module documentation), as received at the time
    /// of the last [`VirtualFleet::advance`]. Never allocates.
    pub fn apply(&mut self, cmd: &DroneCommand) {
        let Some(i) = self.index(cmd.drone) else {
            self.counters.unknown_drone += 1;
            return;
        };
        if !cmd.is_valid() {
            self.counters.invalid += 1;
            return;
        }
        self.counters.commands += 1;
        let obs = self.obs[i];
        let c = &mut self.counters;
        let d = &mut self.drones[i];
        let v = &cmd.values;
        let kind = cmd.kind;
        if kind == CommandKind::NONE || kind == CommandKind::ARM {
            return;
        }
        if kind == CommandKind::EMERGENCY {
            if d.phase == DronePhase::Flying {
                c.emergencies += 1;
                start_fall(d, &obs, self.gravity_mps2);
            }
            return;
        }
        match d.phase {
            DronePhase::Falling => {
                c.ignored += 1;
                return;
            }
            DronePhase::Landed => {
                if kind == CommandKind::TAKEOFF {
                    if d.battery_frac < BATTERY_CRITICAL_FRAC || v[0] <= d.rest_m[2] {
                        // Flat battery, or a "takeoff" to no height above where it rests.
                        c.ignored += 1;
                        return;
                    }
                    c.takeoffs += 1;
                    self.reset_pending = true;
                    d.phase = DronePhase::Flying;
                    d.failsafe = Failsafe::None;
                    d.kind = CommandKind::TAKEOFF;
                    d.goal_z_m = v[0];
                    d.target = hold_at(d.rest_m, d.rest_yaw_rad);
                    d.target.mode = ControlMode::TAKEOFF;
                } else if kind != CommandKind::HOVER && kind != CommandKind::LAND {
                    // HOVER and LAND are what a landed drone does anyway.
                    c.ignored += 1;
                }
                return;
            }
            DronePhase::Flying => {}
        }
        if d.failsafe == Failsafe::Battery {
            if kind != CommandKind::LAND {
                c.ignored += 1;
            }
            return;
        }
        let here = obs.position_m;
        let yaw = obs.attitude_rad[0];
        match kind {
            CommandKind::TAKEOFF => {
                if d.kind != CommandKind::TAKEOFF {
                    d.kind = CommandKind::TAKEOFF;
                    d.target = hold_at(here, yaw);
                    d.target.mode = ControlMode::TAKEOFF;
                }
                d.goal_z_m = v[0];
            }
            CommandKind::HOVER => latch_hover(d, &obs),
            CommandKind::LAND => {
                if d.kind != CommandKind::LAND {
                    start_land(d, &obs, v[0]);
                } else {
                    d.goal_z_m = v[0].max(0.0);
                }
            }
            CommandKind::POSITION => {
                d.kind = kind;
                d.target = UpperCommand {
                    mode: ControlMode::POSITION,
                    position_m: [v[0], v[1], v[2]],
                    yaw_rad: v[3],
                    ..UpperCommand::default()
                };
            }
            CommandKind::VELOCITY => {
                d.kind = kind;
                d.target = UpperCommand {
                    mode: ControlMode::VELOCITY,
                    position_m: here,
                    velocity_mps: [v[0], v[1], v[2]],
                    yaw_rate_radps: v[3],
                    ..UpperCommand::default()
                };
            }
            CommandKind::VELOCITY_HORIZONTAL => {
                d.kind = kind;
                d.target = UpperCommand {
                    mode: ControlMode::VELOCITY_HORIZONTAL,
                    position_m: [here[0], here[1], v[2]],
                    velocity_mps: [v[0], v[1], 0.0],
                    yaw_rate_radps: v[3],
                    ..UpperCommand::default()
                };
            }
            CommandKind::ACCELERATION => {
                d.kind = kind;
                d.target = UpperCommand {
                    mode: ControlMode::ACCELERATION,
                    position_m: here,
                    acceleration_mps2: [v[0], v[1], v[2]],
                    yaw_rate_radps: v[3],
                    ..UpperCommand::default()
                };
            }
            // ATTITUDE, FULL_STATE: not for point masses.
            _ => {
                c.unsupported += 1;
                latch_hover(d, &obs);
            }
        }
    }

    /// Simulates up to `now_ns` (the fleet clock, e.g. CLOCK_MONOTONIC) in whole motion steps
    /// of the scenario's `sample_time_motion`, running the bottom controller at its rate. A
    /// time before the last one is ignored; a lag beyond `max_catch_up_s` is skipped. Never
    /// allocates.
    pub fn advance(&mut self, now_ns: u64) {
        if now_ns <= self.now_ns {
            return;
        }
        self.now_ns = now_ns;
        let max_lag_ns = (self.config.max_catch_up_s * 1e9) as u64;
        if now_ns.saturating_sub(self.sim_ns) > max_lag_ns {
            let skip = (now_ns - self.sim_ns - max_lag_ns).div_ceil(self.step_ns);
            self.counters.skipped_steps += skip;
            self.sim_ns += skip * self.step_ns;
        }
        while self.sim_ns + self.step_ns <= now_ns {
            self.step();
            self.sim_ns += self.step_ns;
        }
    }

    /// Writes the newest state of each drone (ascending ids) into `out`, stamped `stamp_ns`
    /// (UNIX-epoch ns); returns how many were written (`min(out.len(), drones)`). Never
    /// allocates.
    pub fn states(&self, out: &mut [DroneState], stamp_ns: u64) -> usize {
        let n = out.len().min(self.drones.len());
        for ((s, d), (o, &id)) in out
            .iter_mut()
            .zip(&self.drones)
            .zip(self.obs.iter().zip(&self.ids))
        {
            let mut flags = 0;
            match d.phase {
                DronePhase::Flying => {
                    flags |= DroneState::FLAG_FLYING;
                    s.position_m = o.position_m;
                    s.velocity_mps = o.velocity_mps;
                    s.acceleration_mps2 = o.acceleration_mps2;
                    s.attitude_rad = o.attitude_rad;
                }
                DronePhase::Landed => {
                    s.position_m = d.rest_m;
                    s.velocity_mps = [0.0; 3];
                    s.acceleration_mps2 = [0.0; 3];
                    s.attitude_rad = [d.rest_yaw_rad, 0.0, 0.0];
                }
                DronePhase::Falling => {
                    s.position_m = d.fall_m;
                    s.velocity_mps = d.fall_mps;
                    s.acceleration_mps2 = [0.0, 0.0, -self.gravity_mps2];
                    s.attitude_rad = [d.rest_yaw_rad, 0.0, 0.0];
                }
            }
            if d.failsafe != Failsafe::None {
                flags |= DroneState::FLAG_FAILSAFE;
            }
            if d.battery_frac < BATTERY_LOW_FRAC {
                flags |= DroneState::FLAG_BATTERY_LOW;
            }
            s.drone = id;
            s.flags = flags;
            s.stamp_ns = stamp_ns;
            s.battery_frac = d.battery_frac;
        }
        n
    }

    /// One motion step.
    fn step(&mut self) {
        self.counters.steps += 1;
        if self.counters.steps.is_multiple_of(self.rate_bottom) {
            self.fill_commands();
            self.motion
                .bottom_control(self.reset_pending, &self.commands, self.bottom_s);
            self.reset_pending = false;
        }
        self.motion.step(self.dt_s);
        self.motion.observe(&mut self.obs);
        let dt = self.dt_s;
        let g = self.gravity_mps2;
        let flight_drain = dt / self.config.battery_flight_s;
        for (d, o) in self.drones.iter_mut().zip(&self.obs) {
            match d.phase {
                DronePhase::Falling => {
                    d.fall_mps[2] -= g * dt;
                    for k in 0..3 {
                        d.fall_m[k] += d.fall_mps[k] * dt;
                    }
                    if d.fall_m[2] <= 0.0 {
                        d.phase = DronePhase::Landed;
                        d.rest_m = [d.fall_m[0], d.fall_m[1], 0.0];
                        d.fall_mps = [0.0; 3];
                    }
                }
                DronePhase::Flying => {
                    if d.kind == CommandKind::TAKEOFF || d.kind == CommandKind::LAND {
                        let z = &mut d.target.position_m[2];
                        let max = VERTICAL_SPEED_MPS * dt;
                        *z += (d.goal_z_m - *z).clamp(-max, max);
                    }
                    let (z, vz) = (o.position_m[2], o.velocity_mps[2]);
                    let ground = z <= 0.0 && vz < 0.0;
                    if d.kind == CommandKind::LAND
                        && (ground
                            || (z <= d.goal_z_m + LAND_TOLERANCE_M && vz.abs() < LAND_SPEED_MPS))
                    {
                        self.counters.landings += 1;
                        rest(d, o, if ground { 0.0 } else { d.goal_z_m });
                    } else if d.kind != CommandKind::TAKEOFF && ground {
                        self.counters.touchdowns += 1;
                        rest(d, o, 0.0);
                    }
                }
                DronePhase::Landed => {}
            }
            let drain = if d.phase == DronePhase::Flying {
                flight_drain
            } else {
                flight_drain / IDLE_DRAIN_RATIO
            };
            d.battery_frac = (d.battery_frac - drain).max(0.0);
            if d.phase == DronePhase::Flying
                && d.battery_frac < BATTERY_CRITICAL_FRAC
                && d.failsafe != Failsafe::Battery
            {
                self.counters.battery_lands += 1;
                d.failsafe = Failsafe::Battery;
                start_land(d, o, 0.0);
            }
        }
    }

    /// The model's upper command per drone: the behaviour while flying, else a hold at the
    /// resting point.
    fn fill_commands(&mut self) {
        for (c, d) in self.commands.iter_mut().zip(&self.drones) {
            *c = match d.phase {
                DronePhase::Flying => d.target,
                DronePhase::Landed | DronePhase::Falling => hold_at(d.rest_m, d.rest_yaw_rad),
            };
        }
    }
}

/// Position hold at `p` with yaw `yaw_rad`.
fn hold_at(p: [f64; 3], yaw_rad: f64) -> UpperCommand {
    UpperCommand {
        mode: ControlMode::HOVER,
        position_m: p,
        yaw_rad,
        ..UpperCommand::default()
    }
}

/// HOVER at the current position, unless already hovering.
fn latch_hover(d: &mut Drone, o: &AgentObservation) {
    if d.kind != CommandKind::HOVER {
        d.kind = CommandKind::HOVER;
        d.target = hold_at(o.position_m, o.attitude_rad[0]);
    }
}

/// LAND at the current xy down to `h_m` (≥ 0).
fn start_land(d: &mut Drone, o: &AgentObservation, h_m: f64) {
    d.kind = CommandKind::LAND;
    d.goal_z_m = h_m.max(0.0);
    d.target = hold_at(o.position_m, o.attitude_rad[0]);
    d.target.mode = ControlMode::LAND;
}

/// Motors off at the current xy, resting at height `z_m`.
fn rest(d: &mut Drone, o: &AgentObservation, z_m: f64) {
    d.phase = DronePhase::Landed;
    d.rest_m = [o.position_m[0], o.position_m[1], z_m];
    d.rest_yaw_rad = o.attitude_rad[0];
}

/// Motors off in the air: a ballistic fall from the current state; the resting point is where
/// it will hit z = 0.
fn start_fall(d: &mut Drone, o: &AgentObservation, g: f64) {
    d.phase = DronePhase::Falling;
    d.fall_m = o.position_m;
    d.fall_mps = o.velocity_mps;
    d.rest_yaw_rad = o.attitude_rad[0];
    let (z, vz) = (o.position_m[2].max(0.0), o.velocity_mps[2]);
    let t = (vz + (vz * vz + 2.0 * g * z).sqrt()) / g;
    d.rest_m = [
        o.position_m[0] + o.velocity_mps[0] * t,
        o.position_m[1] + o.velocity_mps[1] * t,
        0.0,
    ];
}

fn check_config(c: &VirtualFleetConfig) -> Result<(), SimBridgeError> {
    let bad = |place: &str, message: String| {
        Err(SimBridgeError::Setting {
            place: place.to_string(),
            message,
        })
    };
    if c.drones.is_empty() {
        return bad("drones", "the fleet has no drones".into());
    }
    if c.drones.len() > MAX_FLEET_DRONES {
        return bad(
            "drones",
            format!(
                "{} drones, more than {MAX_FLEET_DRONES} in one fleet",
                c.drones.len()
            ),
        );
    }
    for (name, x) in [
        ("battery_flight_s", c.battery_flight_s),
        ("max_catch_up_s", c.max_catch_up_s),
    ] {
        if !(x.is_finite() && x > 0.0) {
            return bad(
                name,
                format!("must be a positive number of seconds, found {x}"),
            );
        }
    }
    Ok(())
}
