//! `point_mass_rotation`: an agent that flies at the commanded speed but turns at most
//! `theta_max` per second (spec §4.2).

use coflyers_abi::{AgentObservation, UpperCommand};

use super::masks::BottomMask;
use super::params::PointMassRotationParams;
use super::point_mass::cap_norm;
use crate::math::{V3, add, cross, dot, norm, scale};

/// One agent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Agent {
    position_m: V3,
    velocity_mps: V3,
    /// Bottom command: the new velocity, m/s.
    cmd_mps: V3,
    /// Where the agent holds while its mode is unknown (latched on entry), m.
    hold_m: Option<V3>,
}

/// A swarm of point-mass + rotation agents.
#[derive(Clone, Debug)]
pub struct PointMassRotationSwarm {
    p: PointMassRotationParams,
    agents: Vec<Agent>,
}

impl PointMassRotationSwarm {
    /// Agents at the given positions (m) and velocities (m/s), zero command.
    pub fn new(p: &PointMassRotationParams, positions_m: &[V3], velocities_mps: &[V3]) -> Self {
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

    /// Writes position, velocity, zero acceleration (dstates rows 4–6 are always 0) and zero
    /// attitude.
    pub fn observe(&self, out: &mut [AgentObservation]) {
        assert_eq!(
            out.len(),
            self.agents.len(),
            "one observation slot per agent"
        );
        for (o, a) in out.iter_mut().zip(&self.agents) {
            o.position_m = a.position_m;
            o.velocity_mps = a.velocity_mps;
            o.acceleration_mps2 = [0.0; 3];
            o.attitude_rad = [0.0; 3];
        }
    }

    /// `pmr_control`: the new velocity per agent; the turn per call is limited to
    /// theta_max·`period_s` (the bottom period, s).
    ///
    /// Modes 2..=7 use the point-mass mask table as the original does. Mode 8, which the
    /// original's pmr table lacks, and unknown modes hold the agent where it was when such a
    /// mode began, like HOVER there with no feed-forward.
    ///
    /// As in the original, a position hold is not stable with this model: rounding-level
    /// errors grow into an orbit of radius about speed_max/theta_max around the target.
    pub fn bottom_control(&mut self, commands: &[UpperCommand], period_s: f64) {
        assert_eq!(commands.len(), self.agents.len(), "one command per agent");
        let p = &self.p;
        let max_turn_rad = p.theta_max * period_s;
        for (a, c) in self.agents.iter_mut().zip(commands) {
            a.cmd_mps = match BottomMask::for_mode(c.mode, false) {
                Some(m) => {
                    a.hold_m = None;
                    control(p, max_turn_rad, m, a.position_m, a.velocity_mps, c)
                }
                None => {
                    let target = *a.hold_m.get_or_insert(a.position_m);
                    let hold = UpperCommand {
                        position_m: target,
                        ..UpperCommand::default()
                    };
                    let m = BottomMask::POSITION;
                    control(p, max_turn_rad, m, a.position_m, a.velocity_mps, &hold)
                }
            };
        }
    }

    /// `pmr_dynamics_update`: x += v_new·dt (the **new** velocity), v = v_new.
    pub fn step(&mut self, dt_s: f64) {
        for a in &mut self.agents {
            a.velocity_mps = a.cmd_mps;
            for k in 0..3 {
                a.position_m[k] += a.cmd_mps[k] * dt_s;
            }
        }
    }

    /// Applies `f` to every agent's position (for the periodic wrap).
    pub(crate) fn for_each_position(&mut self, f: impl FnMut(&mut V3)) {
        self.agents
            .iter_mut()
            .map(|a| &mut a.position_m)
            .for_each(f);
    }

    /// x, y, z, vx, vy, vz of agent `i`; returns 6.
    pub fn state_rows(&self, i: usize, out: &mut [f64]) -> usize {
        let a = &self.agents[i];
        out[..3].copy_from_slice(&a.position_m);
        out[3..6].copy_from_slice(&a.velocity_mps);
        6
    }

    /// The last commanded velocity, then 0.
    pub fn bottom_rows(&self, i: usize) -> [f64; 4] {
        let c = self.agents[i].cmd_mps;
        [c[0], c[1], c[2], 0.0]
    }
}

/// MATLAB's `sign`.
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// arccos of the cosine between two non-zero vectors, the cosine clamped to [−1, 1].
#[inline]
fn angle_between(dot_uv: f64, norm_u: f64, norm_v: f64) -> f64 {
    (dot_uv / (norm_u * norm_v)).clamp(-1.0, 1.0).acos()
}

/// The new velocity of one agent with mask `m` (spec §4.2), m/s.
///
/// Divergence (bug #24): the original divides by zero when the current speed (or the desired
/// one) is 0. Here a zero desired speed gives a zero velocity (no turn), and a zero current
/// speed (no heading to turn from) takes the desired velocity at once.
fn control(
    p: &PointMassRotationParams,
    max_turn_rad: f64,
    m: BottomMask,
    x: V3,
    v: V3,
    c: &UpperCommand,
) -> V3 {
    let mut vd = if m.h_pos() || !m.v_pos() {
        let mut e = [0.0; 3];
        if m.h_pos() {
            for k in 0..3 {
                e[k] = (c.position_m[k] - x[k]) / p.t_p;
            }
        }
        e
    } else {
        [0.0, 0.0, (c.position_m[2] - x[2]) / p.t_p]
    };
    if m.h_vel() {
        vd = add(vd, c.velocity_mps);
    }
    let vd = cap_norm(vd, p.speed_max);
    if m.v_pos() {
        turn_horizontal(max_turn_rad, v, vd)
    } else {
        turn_3d(max_turn_rad, v, vd)
    }
}

/// Height-holding masks: rotate the horizontal velocity towards the desired one by at most
/// `max_turn_rad` about z, take the desired horizontal speed and vertical velocity.
fn turn_horizontal(max_turn_rad: f64, v: V3, vd: V3) -> V3 {
    let (vh, vdh) = ([v[0], v[1], 0.0], [vd[0], vd[1], 0.0]);
    let (nv, nd) = (norm(vh), norm(vdh));
    let h = if nd == 0.0 {
        [0.0, 0.0]
    } else if nv == 0.0 {
        [vd[0], vd[1]]
    } else {
        let theta = angle_between(dot(vh, vdh), nv, nd).min(max_turn_rad) * sign(cross(vh, vdh)[2]);
        let (s, co) = theta.sin_cos();
        let k = nd / nv;
        [(co * vh[0] - s * vh[1]) * k, (s * vh[0] + co * vh[1]) * k]
    };
    [h[0], h[1], vd[2]]
}

/// Other masks: rotate the 3-D velocity towards the desired one by at most `max_turn_rad`
/// (Rodrigues about v × v_d) and take the desired speed.
fn turn_3d(max_turn_rad: f64, v: V3, vd: V3) -> V3 {
    let (nv, nd) = (norm(v), norm(vd));
    if nd == 0.0 {
        return [0.0; 3];
    }
    if nv == 0.0 {
        return vd;
    }
    let axis = cross(v, vd);
    let na = norm(axis);
    let n = scale(axis, 1.0 / if na == 0.0 { 1e-16 } else { na });
    let theta = angle_between(dot(v, vd), nv, nd).min(max_turn_rad);
    let (s, co) = theta.sin_cos();
    let u = scale(v, 1.0 / nv);
    let r = add(
        add(scale(u, co), scale(cross(n, u), s)),
        scale(n, dot(n, u) * (1.0 - co)),
    );
    scale(r, nd)
}
