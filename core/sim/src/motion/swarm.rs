//! [`MotionSwarm`]: the selected motion model behind one interface.

use coflyers_abi::{AgentObservation, UpperCommand};

use super::params::{MotionModelKind, MotionParams};
use super::point_mass::PointMassSwarm;
use super::point_mass_rotation::PointMassRotationSwarm;
use super::quadcopter::QuadcopterSwarm;
use crate::math::V3;

/// The agents' true states under one motion model, with their bottom controllers.
///
/// Everything is allocated in [`MotionSwarm::new`]; `observe`, `bottom_control`, `step` and
/// `wrap_periodic` never allocate.
#[derive(Clone, Debug)]
pub enum MotionSwarm {
    PointMass(PointMassSwarm),
    /// Boxed: its coordinate and double-buffered velocity arrays make it several times the
    /// point mass's size.
    PointMassRotation(Box<PointMassRotationSwarm>),
    /// Boxed: much larger than the point models (lane-group constants and buffers).
    Quadcopter(Box<QuadcopterSwarm>),
}

/// Calls `$body` with `$m` bound to the inner model.
macro_rules! each {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            MotionSwarm::PointMass($m) => $body,
            MotionSwarm::PointMassRotation($m) => $body,
            MotionSwarm::Quadcopter($m) => $body,
        }
    };
}

impl MotionSwarm {
    /// A swarm of `positions_m.len()` agents of model `kind` at the given positions (m) and
    /// velocities (m/s); the quadcopter starts level with zero rates and motors stopped, every
    /// model with zero acceleration and bottom command (spec §0.1, §5.8).
    ///
    /// # Panics
    /// If the two slices differ in length.
    pub fn new(
        kind: MotionModelKind,
        params: &MotionParams,
        positions_m: &[V3],
        velocities_mps: &[V3],
    ) -> Self {
        match kind {
            MotionModelKind::PointMass => Self::PointMass(PointMassSwarm::new(
                &params.point_mass,
                positions_m,
                velocities_mps,
            )),
            MotionModelKind::PointMassRotation => {
                Self::PointMassRotation(Box::new(PointMassRotationSwarm::new(
                    &params.point_mass_rotation,
                    positions_m,
                    velocities_mps,
                )))
            }
            MotionModelKind::Quadcopter => Self::Quadcopter(Box::new(QuadcopterSwarm::new(
                &params.quadcopter,
                positions_m,
                velocities_mps,
            ))),
        }
    }

    /// The model.
    pub fn kind(&self) -> MotionModelKind {
        match self {
            Self::PointMass(_) => MotionModelKind::PointMass,
            Self::PointMassRotation(_) => MotionModelKind::PointMassRotation,
            Self::Quadcopter(_) => MotionModelKind::Quadcopter,
        }
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        each!(self, m => m.n_agents())
    }

    /// Rows of [`MotionSwarm::state_rows`]: 6 (point models) or 17 (quadcopter).
    pub fn state_len(&self) -> usize {
        match self {
            Self::Quadcopter(_) => super::quadcopter::STATE_ROWS,
            _ => 6,
        }
    }

    /// The observation of spec §0.2: sets position, velocity, acceleration (dstates rows 4–6
    /// of the last step; 0 before the first and always 0 for point_mass_rotation) and attitude
    /// (quadcopter: ZXY [yaw, roll, pitch] rad; point models: 0). `id` and `flags` are untouched.
    ///
    /// # Panics
    /// If `out.len() != n_agents()`.
    pub fn observe(&self, out: &mut [AgentObservation]) {
        each!(self, m => m.observe(out))
    }

    /// [`Self::observe`] into `out` that holds an observation of this swarm already (from
    /// `observe` or this, untouched since): rewrites only what the model can change
    /// (point_mass_rotation: positions and velocities; acceleration and attitude stay 0).
    ///
    /// # Panics
    /// If `out.len() != n_agents()`.
    pub fn observe_update(&self, out: &mut [AgentObservation]) {
        match self {
            Self::PointMassRotation(m) => m.observe_kinematics(out),
            _ => self.observe(out),
        }
    }

    /// Runs the bottom controllers on the true states and stores each agent's bottom command;
    /// `period_s` is the bottom sample time (the PID step, and pmr's turn budget
    /// theta_max·period). `reset` is the original's t = 0 call (resets the quadcopter PIDs).
    ///
    /// Modes the model does not define (outside 2..=8, or 8 on point_mass_rotation) never panic:
    /// the agent holds the position (and yaw) it had when such a mode began, like HOVER there
    /// with no feed-forward.
    ///
    /// # Panics
    /// If `commands.len() != n_agents()`.
    pub fn bottom_control(&mut self, reset: bool, commands: &[UpperCommand], period_s: f64) {
        match self {
            Self::PointMass(m) => m.bottom_control(commands),
            Self::PointMassRotation(m) => m.bottom_control(commands, period_s),
            Self::Quadcopter(m) => m.bottom_control(reset, commands, period_s),
        }
    }

    /// One motion step of `dt_s` seconds under the stored bottom commands.
    pub fn step(&mut self, dt_s: f64) {
        each!(self, m => m.step(dt_s))
    }

    /// Periodic boundary (spec §5.9): for every axis k with bit k of `axes_mask` set, a
    /// coordinate below `min_m[k]` gets +(max − min) and one above `max_m[k]` gets −(max − min),
    /// once per call.
    pub fn wrap_periodic(&mut self, min_m: V3, max_m: V3, axes_mask: u32) {
        if axes_mask & 0b111 == 0 {
            return;
        }
        let wrap = |x: &mut [f64; 3]| wrap_once(x, min_m, max_m, axes_mask);
        match self {
            Self::PointMass(m) => m.for_each_position(wrap),
            Self::PointMassRotation(m) => m.wrap_periodic(min_m, max_m, axes_mask),
            Self::Quadcopter(m) => m.for_each_position(wrap),
        }
    }

    /// Applies `f` to every agent's velocity, in agent order; `false` (nothing done) for
    /// point_mass_rotation, whose velocity follows from its heading and speed.
    pub(crate) fn for_each_velocity(&mut self, f: impl FnMut(&mut V3)) -> bool {
        match self {
            Self::PointMass(m) => m.for_each_velocity(f),
            Self::PointMassRotation(_) => return false,
            Self::Quadcopter(m) => m.for_each_velocity(f),
        }
        true
    }

    /// [`Self::step`] then [`Self::wrap_periodic`] (fused in one pass for
    /// point_mass_rotation).
    pub fn step_wrapped(&mut self, dt_s: f64, min_m: V3, max_m: V3, axes_mask: u32) {
        match self {
            Self::PointMassRotation(m) => m.step_wrapped(dt_s, min_m, max_m, axes_mask & 0b111),
            _ => {
                self.step(dt_s);
                self.wrap_periodic(min_m, max_m, axes_mask);
            }
        }
    }

    /// The full internal state of agent `i` in the original's row order (6 rows: x y z vx vy vz;
    /// quadcopter 17: … qw qx qy qz p q r w1..w4); returns the number of rows written.
    ///
    /// # Panics
    /// If `i` is out of range or `out` is shorter than [`MotionSwarm::state_len`].
    pub fn state_rows(&self, i: usize, out: &mut [f64]) -> usize {
        each!(self, m => m.state_rows(i, out))
    }

    /// The last bottom command of agent `i`: quadcopter [yaw rate rad/s, roll rad, pitch rad,
    /// thrust N]; point_mass [ax, ay, az, 0] m/s²; point_mass_rotation [vx, vy, vz, 0] m/s.
    ///
    /// # Panics
    /// If `i` is out of range.
    pub fn bottom_rows(&self, i: usize) -> [f64; 4] {
        each!(self, m => m.bottom_rows(i))
    }
}

/// One wrap of position `x` (3 rows) into the box on the axes of `axes_mask`.
#[inline]
fn wrap_once(x: &mut V3, min_m: V3, max_m: V3, axes_mask: u32) {
    for k in 0..3 {
        if axes_mask & (1 << k) != 0 {
            let span = max_m[k] - min_m[k];
            if x[k] < min_m[k] {
                x[k] += span;
            } else if x[k] > max_m[k] {
                x[k] -= span;
            }
        }
    }
}
