//! `quadcopter`: rigid body with an X mixer, first-order motors, attitude PD and a cascaded
//! position/velocity PID (spec §4.3).

mod control;
mod dynamics;

use coflyers_abi::{AgentObservation, UpperCommand};

use super::euler::ZxyEuler;
use super::masks::BottomMask;
use super::params::QuadcopterParams;
use crate::math::V3;
use control::{ControlMemory, Controller};
use dynamics::Plant;

/// Rows of the quadcopter state.
pub const STATE_ROWS: usize = 17;

/// One drone: the original's 17-row state plus everything derived from it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Agent {
    /// x y z vx vy vz qw qx qy qz p q r w1..w4 (m, m/s, body-to-world quaternion, rad/s).
    s: [f64; STATE_ROWS],
    /// dstates rows 4–6 of the last step, m/s².
    acc_mps2: V3,
    /// Euler angles of `s`'s quaternion, updated with it (computed once per step).
    att: ZxyEuler,
    /// Bottom command [yaw rate rad/s, roll rad, pitch rad, thrust N].
    cmd: [f64; 4],
    mem: ControlMemory,
    /// Position (m) and yaw (rad) held while the mode is unknown (latched on entry).
    hold: Option<[f64; 4]>,
}

/// A swarm of quadcopters.
#[derive(Clone, Debug)]
pub struct QuadcopterSwarm {
    controller: Controller,
    plant: Plant,
    agents: Vec<Agent>,
}

impl QuadcopterSwarm {
    /// Drones at the given positions (m) and velocities (m/s), level (identity quaternion),
    /// zero body rates, motors stopped, zero bottom command.
    pub fn new(p: &QuadcopterParams, positions_m: &[V3], velocities_mps: &[V3]) -> Self {
        assert_eq!(positions_m.len(), velocities_mps.len(), "one velocity per position");
        let agents = positions_m
            .iter()
            .zip(velocities_mps)
            .map(|(x, v)| {
                let mut s = [0.0; STATE_ROWS];
                s[..3].copy_from_slice(x);
                s[3..6].copy_from_slice(v);
                s[6] = 1.0;
                Agent {
                    s,
                    acc_mps2: [0.0; 3],
                    att: ZxyEuler::LEVEL,
                    cmd: [0.0; 4],
                    mem: ControlMemory::default(),
                    hold: None,
                }
            })
            .collect();
        Self { controller: Controller::new(p), plant: Plant::new(p), agents }
    }

    /// Number of drones.
    pub fn n_agents(&self) -> usize {
        self.agents.len()
    }

    /// Writes position, velocity, acceleration (last dstates) and ZXY attitude [yaw, roll, pitch].
    pub fn observe(&self, out: &mut [AgentObservation]) {
        assert_eq!(out.len(), self.agents.len(), "one observation slot per agent");
        for (o, a) in out.iter_mut().zip(&self.agents) {
            o.position_m = [a.s[0], a.s[1], a.s[2]];
            o.velocity_mps = [a.s[3], a.s[4], a.s[5]];
            o.acceleration_mps2 = a.acc_mps2;
            o.attitude_rad = [a.att.yaw_rad, a.att.roll_rad, a.att.pitch_rad];
        }
    }

    /// `qm_control` for every drone with PID time step `period_s` (the bottom period, s);
    /// `reset` starts the PID memories afresh (the original's t = 0 call).
    ///
    /// An unknown mode (not 2..=8; the original would fail on it) holds the drone at the
    /// position and yaw it had when the unknown mode began, like HOVER there with no
    /// feed-forward.
    pub fn bottom_control(&mut self, reset: bool, commands: &[UpperCommand], period_s: f64) {
        assert_eq!(commands.len(), self.agents.len(), "one command per agent");
        let ctl = &self.controller;
        for (a, c) in self.agents.iter_mut().zip(commands) {
            let (x, v) = (&a.s[0..3], &a.s[3..6]);
            a.cmd = match BottomMask::for_mode(c.mode, true) {
                Some(m) => {
                    a.hold = None;
                    ctl.command(&mut a.mem, reset, period_s, m, x, v, &a.att, c)
                }
                None => {
                    let h = *a.hold.get_or_insert([x[0], x[1], x[2], a.att.yaw_rad]);
                    let hold = UpperCommand {
                        position_m: [h[0], h[1], h[2]],
                        yaw_rad: h[3],
                        ..UpperCommand::default()
                    };
                    let m = BottomMask::POSITION;
                    ctl.command(&mut a.mem, reset, period_s, m, x, v, &a.att, &hold)
                }
            };
        }
    }

    /// One motion step of `dt_s` for every drone under its stored bottom command.
    pub fn step(&mut self, dt_s: f64) {
        let plant = &self.plant;
        for a in &mut self.agents {
            a.acc_mps2 = plant.step(&mut a.s, &a.cmd, &a.att, dt_s);
            a.att = ZxyEuler::from_quaternion([a.s[6], a.s[7], a.s[8], a.s[9]]);
        }
    }

    /// Positions, for the periodic wrap.
    pub(crate) fn positions_mut(&mut self) -> impl Iterator<Item = &mut [f64]> {
        self.agents.iter_mut().map(|a| &mut a.s[..3])
    }

    /// The 17 state rows of drone `i`; returns 17.
    pub fn state_rows(&self, i: usize, out: &mut [f64]) -> usize {
        out[..STATE_ROWS].copy_from_slice(&self.agents[i].s);
        STATE_ROWS
    }

    /// The last bottom command [yaw rate, roll, pitch, thrust].
    pub fn bottom_rows(&self, i: usize) -> [f64; 4] {
        self.agents[i].cmd
    }
}
