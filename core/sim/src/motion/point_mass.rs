//! `point_mass`: double integrator with P position and velocity loops (spec §4.1).

use coflyers_abi::{AgentObservation, UpperCommand};

use super::masks::BottomMask;
use super::params::PointMassParams;
use crate::math::{V3, norm, scale};

/// One point-mass agent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Agent {
    position_m: V3,
    velocity_mps: V3,
    /// dstates rows 4–6 of the last step (the capped acceleration), m/s².
    acc_mps2: V3,
    /// Bottom command: the acceleration request before the dynamics' cap, m/s².
    cmd_mps2: V3,
    /// Where the agent holds while its mode is unknown (latched on entry), m.
    hold_m: Option<V3>,
}

/// A swarm of point-mass agents.
#[derive(Clone, Debug)]
pub struct PointMassSwarm {
    p: PointMassParams,
    agents: Vec<Agent>,
}

/// Scales `v` down to norm `max` if it is longer (3-D).
#[inline(always)]
pub(crate) fn cap_norm(v: V3, max: f64) -> V3 {
    let n = norm(v);
    if n > max { scale(v, max / n) } else { v }
}

impl PointMassSwarm {
    /// Agents at the given positions (m) and velocities (m/s), zero acceleration and command.
    pub fn new(p: &PointMassParams, positions_m: &[V3], velocities_mps: &[V3]) -> Self {
        assert_eq!(
            positions_m.len(),
            velocities_mps.len(),
            "one velocity per position"
        );
        let agents = positions_m
            .iter()
            .zip(velocities_mps)
            .map(|(&x, &v)| Agent {
                position_m: x,
                velocity_mps: v,
                ..Agent::default()
            })
            .collect();
        Self {
            p: p.clone(),
            agents,
        }
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.agents.len()
    }

    /// Writes position, velocity, acceleration (last dstates) and zero attitude.
    pub fn observe(&self, out: &mut [AgentObservation]) {
        assert_eq!(
            out.len(),
            self.agents.len(),
            "one observation slot per agent"
        );
        for (o, a) in out.iter_mut().zip(&self.agents) {
            o.position_m = a.position_m;
            o.velocity_mps = a.velocity_mps;
            o.acceleration_mps2 = a.acc_mps2;
            o.attitude_rad = [0.0; 3];
        }
    }

    /// `pm_control`: the acceleration request per agent (no PID memory, so `reset` is unused).
    ///
    /// An unknown mode (not 2..=8; the original would fail on it) holds the agent where it was
    /// when the unknown mode began, like HOVER there with no feed-forward.
    pub fn bottom_control(&mut self, commands: &[UpperCommand]) {
        assert_eq!(commands.len(), self.agents.len(), "one command per agent");
        let p = &self.p;
        for (a, c) in self.agents.iter_mut().zip(commands) {
            a.cmd_mps2 = match BottomMask::for_mode(c.mode, true) {
                Some(m) => {
                    a.hold_m = None;
                    control(p, m, a.position_m, a.velocity_mps, c)
                }
                None => {
                    let target = *a.hold_m.get_or_insert(a.position_m);
                    let hold = UpperCommand {
                        position_m: target,
                        ..UpperCommand::default()
                    };
                    control(p, BottomMask::POSITION, a.position_m, a.velocity_mps, &hold)
                }
            };
        }
    }

    /// `pm_dynamics_update`: cap a, x += v·dt (old v), v += a·dt, cap v.
    pub fn step(&mut self, dt_s: f64) {
        let (a_max, v_max) = (self.p.a_max, self.p.v_max);
        for ag in &mut self.agents {
            let a = cap_norm(ag.cmd_mps2, a_max);
            ag.acc_mps2 = a;
            let (x, v) = (&mut ag.position_m, &mut ag.velocity_mps);
            for k in 0..3 {
                x[k] += v[k] * dt_s;
                v[k] += a[k] * dt_s;
            }
            *v = cap_norm(*v, v_max);
        }
    }

    /// Applies `f` to every agent's position (for the periodic wrap).
    pub(crate) fn for_each_position(&mut self, f: impl FnMut(&mut V3)) {
        self.agents
            .iter_mut()
            .map(|a| &mut a.position_m)
            .for_each(f);
    }

    /// Applies `f` to every agent's velocity (the unit model's outer noise).
    pub(crate) fn for_each_velocity(&mut self, f: impl FnMut(&mut V3)) {
        self.agents
            .iter_mut()
            .map(|a| &mut a.velocity_mps)
            .for_each(f);
    }

    /// x, y, z, vx, vy, vz of agent `i`; returns 6.
    pub fn state_rows(&self, i: usize, out: &mut [f64]) -> usize {
        let a = &self.agents[i];
        out[..3].copy_from_slice(&a.position_m);
        out[3..6].copy_from_slice(&a.velocity_mps);
        6
    }

    /// The last acceleration request, then 0.
    pub fn bottom_rows(&self, i: usize) -> [f64; 4] {
        let c = self.agents[i].cmd_mps2;
        [c[0], c[1], c[2], 0.0]
    }
}

/// The controller of one agent with mask `m` (spec §4.1 steps 1–5), m/s².
fn control(p: &PointMassParams, m: BottomMask, x: V3, v: V3, c: &UpperCommand) -> V3 {
    let mut vd = [0.0; 3];
    for k in 0..3 {
        vd[k] = (c.position_m[k] - x[k]) / p.t_p;
    }
    if !m.h_pos() {
        vd[0] = 0.0;
        vd[1] = 0.0;
    }
    if !m.v_pos() {
        vd[2] = 0.0;
    }
    if m.h_vel() {
        vd[0] += c.velocity_mps[0];
        vd[1] += c.velocity_mps[1];
    }
    if m.v_vel() {
        vd[2] += c.velocity_mps[2];
    }
    let vd = cap_norm(vd, p.v_max);
    let mut a = [0.0; 3];
    for k in 0..3 {
        a[k] = (vd[k] - v[k]) / p.t_v;
    }
    if !(m.h_pos() || m.h_vel()) {
        a[0] = 0.0;
        a[1] = 0.0;
    }
    if !(m.v_pos() || m.v_vel()) {
        a[2] = 0.0;
    }
    if m.h_acc() {
        a[0] += c.acceleration_mps2[0];
        a[1] += c.acceleration_mps2[1];
    }
    if m.v_acc() {
        a[2] += c.acceleration_mps2[2];
    }
    a
}
