//! The quadcopter's outer controller `qm_control`: cascaded position/velocity PID, feed-forward
//! masks, limits and the map to attitude + thrust commands (spec §4.3 steps 1–8).

use coflyers_abi::UpperCommand;

use super::super::euler::{ZxyEuler, wrap_pi};
use super::super::masks::BottomMask;
use super::super::params::QuadcopterParams;
use super::super::pid::{PidGains, PidMemory};

/// Controller constants derived once from the parameters.
#[derive(Clone, Debug)]
pub(super) struct Controller {
    pos: PidGains<4>,
    vel: PidGains<3>,
    v_max_h: f64,
    v_max_v: f64,
    yaw_rate_max: f64,
    a_max_h: f64,
    a_max_v: f64,
    euler_max: f64,
    thrust_max: f64,
    gravity: f64,
    mass: f64,
}

/// The PID memories of one agent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct ControlMemory {
    pos: PidMemory<4>,
    vel: PidMemory<3>,
}

/// Clamps `x` to [−max, max]; never panics (a NaN `x` gives −max, like MATLAB's max/min).
#[inline]
fn clamp_sym(x: f64, max: f64) -> f64 {
    x.max(-max).min(max)
}

/// Scales (x, y) down to norm `max` if longer.
#[inline]
fn cap_xy(x: &mut f64, y: &mut f64, max: f64) {
    let n = (*x * *x + *y * *y).sqrt();
    if n > max {
        let k = max / n;
        *x *= k;
        *y *= k;
    }
}

impl Controller {
    pub(super) fn new(p: &QuadcopterParams) -> Self {
        Self {
            pos: PidGains {
                kp: p.kp_pos,
                ki: p.ki_pos,
                kd: p.kd_pos,
                cd_filter: p.cd_filter_pos,
                lb: p.lb_pos_pid,
                ub: p.ub_pos_pid,
            },
            vel: PidGains {
                kp: p.kp_vel,
                ki: p.ki_vel,
                kd: p.kd_vel,
                cd_filter: p.cd_filter_vel,
                lb: p.lb_vel_pid,
                ub: p.ub_vel_pid,
            },
            v_max_h: p.v_max_h,
            v_max_v: p.v_max_v,
            yaw_rate_max: p.yaw_rate_max,
            a_max_h: p.a_max_h,
            a_max_v: p.a_max_v,
            euler_max: p.euler_max,
            thrust_max: p.thrust_max,
            gravity: p.gravity,
            mass: p.mass,
        }
    }

    /// The bottom command [yaw rate (rad/s), roll (rad), pitch (rad), thrust (N)] of one agent
    /// at position `x` (m), velocity `v` (m/s) and attitude `att`, with mask `m` and the PID
    /// time step `period_s`.
    ///
    /// Divergences from the original, none of which changes the reference trace:
    /// * bug #12: the vertical velocity feed-forward is masked by bit 4 (vertical velocity), not
    ///   bit 3, so mode 6 keeps its commanded vz (mode 7 drops its vz, which is 0 there);
    /// * the yaw error is wrapped to [−π, π];
    /// * bug #13: the PID memory is per agent (see [`PidMemory`]).
    ///
    /// Kept as in the original: without bit 0 the position PID's yaw-rate output is dropped too
    /// (mode 7 does not hold yaw), the yaw-rate feed-forward follows bit 1, the yaw
    /// acceleration (row 12) is added to the yaw rate under bit 2, no anti-windup.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(super) fn command(
        &self,
        mem: &mut ControlMemory,
        reset: bool,
        period_s: f64,
        m: BottomMask,
        x: &[f64],
        v: &[f64],
        att: &ZxyEuler,
        c: &UpperCommand,
    ) -> [f64; 4] {
        let e_p = [
            c.position_m[0] - x[0],
            c.position_m[1] - x[1],
            c.position_m[2] - x[2],
            wrap_pi(c.yaw_rad - att.yaw_rad),
        ];
        let u = mem.pos.update(&self.pos, e_p, reset, period_s);
        let mut vc = if m.h_pos() { u } else { [0.0, 0.0, u[2], 0.0] };
        if !m.v_pos() {
            vc[2] = 0.0;
        }
        if m.h_vel() {
            vc[0] += c.velocity_mps[0];
            vc[1] += c.velocity_mps[1];
            vc[3] += c.yaw_rate_radps;
        }
        if m.v_vel() {
            vc[2] += c.velocity_mps[2];
        }
        let [mut vx, mut vy, vz, yr] = vc;
        cap_xy(&mut vx, &mut vy, self.v_max_h);
        let vz = clamp_sym(vz, self.v_max_v);
        
        let yr = clamp_sym(yr, self.yaw_rate_max);

        let e_v = [vx - v[0], vy - v[1], vz - v[2]];
        let a = mem.vel.update(&self.vel, e_v, reset, period_s);
        let mut ac = [a[0], a[1], a[2], yr];
        if !(m.h_pos() || m.h_vel()) {
            ac[0] = 0.0;
            ac[1] = 0.0;
            ac[3] = 0.0;
        }
        if !(m.v_pos() || m.v_vel()) {
            ac[2] = 0.0;
        }
        if m.h_acc() {
            ac[0] += c.acceleration_mps2[0];
            ac[1] += c.acceleration_mps2[1];
            ac[3] += c.yaw_acceleration_radps2;
        }
        if m.v_acc() {
            ac[2] += c.acceleration_mps2[2];
        }
        let [mut ax, mut ay, az, yaw_rate] = ac;
        cap_xy(&mut ax, &mut ay, self.a_max_h);
        let az = clamp_sym(az, self.a_max_v);

        let g = self.gravity;
        let (s, co) = (att.sin_yaw, att.cos_yaw);
        let em = self.euler_max;
        let roll = clamp_sym((ax * s - ay * co) / g, em);
        let pitch = clamp_sym((ax * co + ay * s) / g, em);
        let thrust = clamp_sym((az + g) * self.mass, self.thrust_max);
        [yaw_rate, roll, pitch, thrust]
    }
}
