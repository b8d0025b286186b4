//! The quadcopter's outer controller `qm_control`: cascaded position/velocity PID, feed-forward
//! masks, limits and the map to attitude + thrust commands (spec §4.3 steps 1–8), a lane group
//! of drones at a time.

use coflyers_abi::UpperCommand;

use super::super::euler::{ZxyEuler, wrap_pi};
use super::super::lanes::{Wide, WideMask};
use super::super::masks::BottomMask;
use super::super::params::QuadcopterParams;
use super::super::pid::{PidClock, PidGains, PidMemory};

/// Controller constants derived once from the parameters.
#[derive(Clone, Debug)]
pub(super) struct Controller {
    pos: PidGains<4>,
    vel: PidGains<3>,
    v_max_h: f64,
    v_max_v: Wide,
    yaw_rate_max: Wide,
    a_max_h: f64,
    a_max_v: Wide,
    euler_max: Wide,
    thrust_max: Wide,
    gravity: Wide,
    inv_gravity: Wide,
    mass: Wide,
}

/// The PID memories of a lane group.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct ControlMemory {
    pos: PidMemory<4>,
    vel: PidMemory<3>,
}

/// One lane group's upper commands with their masks applied to the feed-forward rows.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ControlInput {
    /// Desired x, y, z (m) and yaw (rad).
    target: [Wide; 4],
    /// Velocity feed-forward vx, vy, vz (m/s) and yaw rate (rad/s), already masked.
    vel_ff: [Wide; 4],
    /// Acceleration feed-forward ax, ay, az (m/s²) and yaw acceleration (rad/s²), already masked.
    acc_ff: [Wide; 4],
    /// Bit 0: keep the horizontal (and yaw) position-PID output.
    h_pos: WideMask,
    /// Bit 3: keep the vertical position-PID output.
    v_pos: WideMask,
    /// Bit 0 or 1: keep the horizontal velocity-PID output (and the yaw rate).
    h_any: WideMask,
    /// Bit 3 or 4: keep the vertical velocity-PID output.
    v_any: WideMask,
}

impl ControlInput {
    /// Sets lane `l` from command `c` under mask `m`.
    ///
    /// Divergence (bug #12): the vertical velocity feed-forward is masked by bit 4 (vertical
    /// velocity), not bit 3, so mode 6 keeps its commanded vz (mode 7 drops its vz, which the
    /// shipped algorithms set to 0). Kept as in the original: the yaw-rate feed-forward follows
    /// bit 1, the yaw acceleration (row 12) is added to the yaw rate under bit 2.
    #[inline]
    pub(super) fn set_lane(&mut self, l: usize, m: BottomMask, c: &UpperCommand) {
        let r = c.rows();
        let on = |b: bool, x: f64| if b { x } else { 0.0 };
        for k in 0..4 {
            self.target[k].0[l] = r[k];
        }
        self.vel_ff[0].0[l] = on(m.h_vel(), r[4]);
        self.vel_ff[1].0[l] = on(m.h_vel(), r[5]);
        self.vel_ff[2].0[l] = on(m.v_vel(), r[6]);
        self.vel_ff[3].0[l] = on(m.h_vel(), r[7]);
        self.acc_ff[0].0[l] = on(m.h_acc(), r[8]);
        self.acc_ff[1].0[l] = on(m.h_acc(), r[9]);
        self.acc_ff[2].0[l] = on(m.v_acc(), r[10]);
        self.acc_ff[3].0[l] = on(m.h_acc(), r[11]);
        self.h_pos.0[l] = m.h_pos();
        self.v_pos.0[l] = m.v_pos();
        self.h_any.0[l] = m.h_pos() || m.h_vel();
        self.v_any.0[l] = m.v_pos() || m.v_vel();
    }
}

/// Scales (x, y) down to norm `max` where longer (per lane).
#[inline(always)]
fn cap_xy(x: &mut Wide, y: &mut Wide, max: f64) {
    let n2 = *x * *x + *y * *y;
    // Fast path: no lane can exceed (√n2 ≤ max follows from n2 ≤ max²·(1 − 1e-9)).
    if !n2.gt(Wide::splat(max * max * (1.0 - 1e-9))).any() {
        return;
    }
    let n = n2.sqrt();
    let over = n.gt(Wide::splat(max));
    let k = Wide::splat(max) / Wide::select(over, n, Wide::ONE);
    *x = Wide::select(over, *x * k, *x);
    *y = Wide::select(over, *y * k, *y);
}

/// The yaw error ψ_d − ψ wrapped to [−π, π] (per lane; the wrap is rarely needed).
#[inline(always)]
fn yaw_error(target: Wide, yaw: Wide) -> Wide {
    let e = target - yaw;
    let pi = Wide::splat(std::f64::consts::PI);
    if e.abs().gt(pi).any() {
        return Wide(e.0.map(wrap_pi));
    }
    e
}

impl Controller {
    pub(super) fn new(p: &QuadcopterParams) -> Self {
        Self {
            pos: PidGains::new(p.kp_pos, p.ki_pos, p.kd_pos, p.cd_filter_pos, p.lb_pos_pid, p.ub_pos_pid),
            vel: PidGains::new(p.kp_vel, p.ki_vel, p.kd_vel, p.cd_filter_vel, p.lb_vel_pid, p.ub_vel_pid),
            v_max_h: p.v_max_h,
            v_max_v: Wide::splat(p.v_max_v),
            yaw_rate_max: Wide::splat(p.yaw_rate_max),
            a_max_h: p.a_max_h,
            a_max_v: Wide::splat(p.a_max_v),
            euler_max: Wide::splat(p.euler_max),
            thrust_max: Wide::splat(p.thrust_max),
            gravity: Wide::splat(p.gravity),
            inv_gravity: Wide::splat(1.0 / p.gravity),
            mass: Wide::splat(p.mass),
        }
    }

    /// The bottom commands [yaw rate (rad/s), roll (rad), pitch (rad), thrust (N)] of a lane
    /// group at positions `x` (m), velocities `v` (m/s) and attitudes `att`.
    ///
    /// Divergences from the original, neither of which changes the reference trace: the yaw
    /// error is wrapped to [−π, π]; the PID memory is per drone (bug #13, see [`PidMemory`]).
    /// Kept as in the original: without bit 0 the position PID's yaw-rate output is dropped
    /// too (mode 7 does not hold yaw); no anti-windup. Divisions by g are multiplications by
    /// 1/g (within an ulp).
    #[inline(always)]
    pub(super) fn command(
        &self,
        mem: &mut ControlMemory,
        reset: bool,
        clock: &PidClock,
        inp: &ControlInput,
        x: &[Wide],
        v: &[Wide],
        att: &ZxyEuler,
    ) -> [Wide; 4] {
        let t = &inp.target;
        let e_p = [t[0] - x[0], t[1] - x[1], t[2] - x[2], yaw_error(t[3], att.yaw_rad)];
        let u = mem.pos.update(&self.pos, e_p, reset, clock);
        let ff = &inp.vel_ff;
        let mut vx = u[0].keep(inp.h_pos) + ff[0];
        let mut vy = u[1].keep(inp.h_pos) + ff[1];
        let vz = u[2].keep(inp.v_pos) + ff[2];
        let yr = u[3].keep(inp.h_pos) + ff[3];
        cap_xy(&mut vx, &mut vy, self.v_max_h);
        let vz = vz.clamp(-self.v_max_v, self.v_max_v);
        let yr = yr.clamp(-self.yaw_rate_max, self.yaw_rate_max);

        let e_v = [vx - v[0], vy - v[1], vz - v[2]];
        let a = mem.vel.update(&self.vel, e_v, reset, clock);
        let ff = &inp.acc_ff;
        let mut ax = a[0].keep(inp.h_any) + ff[0];
        let mut ay = a[1].keep(inp.h_any) + ff[1];
        let az = a[2].keep(inp.v_any) + ff[2];
        let yaw_rate = yr.keep(inp.h_any) + ff[3];
        cap_xy(&mut ax, &mut ay, self.a_max_h);
        let az = az.clamp(-self.a_max_v, self.a_max_v);

        let (s, c) = (att.sin_yaw, att.cos_yaw);
        let em = self.euler_max;
        let roll = ((ax * s - ay * c) * self.inv_gravity).clamp(-em, em);
        let pitch = ((ax * c + ay * s) * self.inv_gravity).clamp(-em, em);
        let thrust = ((az + self.gravity) * self.mass).clamp(-self.thrust_max, self.thrust_max);
        [yaw_rate, roll, pitch, thrust]
    }
}
