//! The quadcopter's outer controller `qm_control`: cascaded position/velocity PID, feed-forward
//! masks, limits and the map to attitude + thrust commands (spec §4.3 steps 1–8), a lane group
//! of drones at a time.

use coflyers_abi::UpperCommand;

use super::super::euler::{ZxyEulerLanes, wrap_pi};
use super::super::lanes::{LANES, Wide};
use super::super::masks::BottomMask;
use super::super::params::QuadcopterParams;
use super::super::pid::{PidClock, PidGains, PidMemory, clamp};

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
    inv_gravity: f64,
    mass: f64,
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
    h_pos: [bool; LANES],
    /// Bit 3: keep the vertical position-PID output.
    v_pos: [bool; LANES],
    /// Bit 0 or 1: keep the horizontal velocity-PID output (and the yaw rate).
    h_any: [bool; LANES],
    /// Bit 3 or 4: keep the vertical velocity-PID output.
    v_any: [bool; LANES],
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
        for (t, &x) in self.target.iter_mut().zip(&r[..4]) {
            t.0[l] = x;
        }
        self.vel_ff[0].0[l] = on(m.h_vel(), r[4]);
        self.vel_ff[1].0[l] = on(m.h_vel(), r[5]);
        self.vel_ff[2].0[l] = on(m.v_vel(), r[6]);
        self.vel_ff[3].0[l] = on(m.h_vel(), r[7]);
        self.acc_ff[0].0[l] = on(m.h_acc(), r[8]);
        self.acc_ff[1].0[l] = on(m.h_acc(), r[9]);
        self.acc_ff[2].0[l] = on(m.v_acc(), r[10]);
        self.acc_ff[3].0[l] = on(m.h_acc(), r[11]);
        self.h_pos[l] = m.h_pos();
        self.v_pos[l] = m.v_pos();
        self.h_any[l] = m.h_pos() || m.h_vel();
        self.v_any[l] = m.v_pos() || m.v_vel();
    }
}

/// Scales (x, y) of the flagged lanes down to norm `max` where longer. The per-lane loops only
/// flag lanes with x² + y² > max²·(1 − 1e-9) (a cap is rare; √ and ÷ are slow), and
/// √(x² + y²) > max implies that.
fn cap_flagged(x: &mut Wide, y: &mut Wide, flagged: &[bool; LANES], max: f64) {
    for l in (0..LANES).filter(|&l| flagged[l]) {
        let n = (x.0[l] * x.0[l] + y.0[l] * y.0[l]).sqrt();
        if n > max {
            let k = max / n;
            x.0[l] *= k;
            y.0[l] *= k;
        }
    }
}

/// True if any lane is flagged.
#[inline(always)]
fn any(flags: &[bool; LANES]) -> bool {
    flags.iter().fold(false, |a, &f| a | f)
}

impl Controller {
    pub(super) fn new(p: &QuadcopterParams) -> Self {
        Self {
            pos: PidGains::new(
                p.kp_pos,
                p.ki_pos,
                p.kd_pos,
                p.cd_filter_pos,
                p.lb_pos_pid,
                p.ub_pos_pid,
            ),
            vel: PidGains::new(
                p.kp_vel,
                p.ki_vel,
                p.kd_vel,
                p.cd_filter_vel,
                p.lb_vel_pid,
                p.ub_vel_pid,
            ),
            v_max_h: p.v_max_h,
            v_max_v: p.v_max_v,
            yaw_rate_max: p.yaw_rate_max,
            a_max_h: p.a_max_h,
            a_max_v: p.a_max_v,
            euler_max: p.euler_max,
            thrust_max: p.thrust_max,
            gravity: p.gravity,
            inv_gravity: 1.0 / p.gravity,
            mass: p.mass,
        }
    }

    /// The bottom commands [yaw rate (rad/s), roll (rad), pitch (rad), thrust (N)] of a lane
    /// group at positions `x` (m), velocities `v` (m/s) and attitudes `att`.
    ///
    /// Divergences from the original, neither of which changes the reference trace: the yaw
    /// error is wrapped to [−π, π]; the PID memory is per drone (bug #13, see [`PidMemory`]).
    /// Kept as in the original: without bit 0 the position PID's yaw-rate output is dropped
    /// too (mode 7 does not hold yaw); no anti-windup; limits are MATLAB's min/max. Divisions
    /// by g are multiplications by 1/g (within an ulp).
    // The lane loops index a dozen arrays by lane: plain indices read best.
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    #[inline(always)]
    pub(super) fn command(
        &self,
        mem: &mut ControlMemory,
        reset: bool,
        clock: &PidClock,
        inp: &ControlInput,
        x: &[Wide],
        v: &[Wide],
        att: &ZxyEulerLanes,
        cmd: &mut [Wide; 4],
    ) {
        let cap2 = |max: f64| max * max * (1.0 - 1e-9);
        // Position PID → velocity command (vx, vy, vz, yaw rate) with feed-forward.
        let mut vc = [Wide::ZERO; 4];
        let mut over = [false; LANES];
        for l in 0..LANES {
            let t = |k: usize| inp.target[k].0[l];
            let e_p = [
                t(0) - x[0].0[l],
                t(1) - x[1].0[l],
                t(2) - x[2].0[l],
                wrap_pi(t(3) - att.yaw_rad.0[l]),
            ];
            let u = mem.pos.update(l, &self.pos, e_p, reset, clock);
            let (h, z) = (inp.h_pos[l], inp.v_pos[l]);
            let ff = |k: usize| inp.vel_ff[k].0[l];
            let keep = |b: bool, u: f64| if b { u } else { 0.0 };
            let vx = keep(h, u[0]) + ff(0);
            let vy = keep(h, u[1]) + ff(1);
            vc[0].0[l] = vx;
            vc[1].0[l] = vy;
            vc[2].0[l] = keep(z, u[2]) + ff(2);
            vc[3].0[l] = keep(h, u[3]) + ff(3);
            over[l] = vx * vx + vy * vy > cap2(self.v_max_h);
        }
        if any(&over) {
            let [vx, vy, ..] = &mut vc;
            cap_flagged(vx, vy, &over, self.v_max_h);
        }

        // Velocity PID → acceleration command with feed-forward.
        let mut ac = [Wide::ZERO; 4];
        for l in 0..LANES {
            let vz = clamp(vc[2].0[l], -self.v_max_v, self.v_max_v);
            let yr = clamp(vc[3].0[l], -self.yaw_rate_max, self.yaw_rate_max);
            let e_v = [
                vc[0].0[l] - v[0].0[l],
                vc[1].0[l] - v[1].0[l],
                vz - v[2].0[l],
            ];
            let a = mem.vel.update(l, &self.vel, e_v, reset, clock);
            let (h, z) = (inp.h_any[l], inp.v_any[l]);
            let ff = |k: usize| inp.acc_ff[k].0[l];
            let keep = |b: bool, u: f64| if b { u } else { 0.0 };
            let ax = keep(h, a[0]) + ff(0);
            let ay = keep(h, a[1]) + ff(1);
            ac[0].0[l] = ax;
            ac[1].0[l] = ay;
            ac[2].0[l] = keep(z, a[2]) + ff(2);
            ac[3].0[l] = keep(h, yr) + ff(3);
            over[l] = ax * ax + ay * ay > cap2(self.a_max_h);
        }
        if any(&over) {
            let [ax, ay, ..] = &mut ac;
            cap_flagged(ax, ay, &over, self.a_max_h);
        }

        // Attitude and thrust.
        let em = self.euler_max;
        for l in 0..LANES {
            let (ax, ay) = (ac[0].0[l], ac[1].0[l]);
            let az = clamp(ac[2].0[l], -self.a_max_v, self.a_max_v);
            let (s, c) = (att.sin_yaw.0[l], att.cos_yaw.0[l]);
            cmd[0].0[l] = ac[3].0[l];
            cmd[1].0[l] = clamp((ax * s - ay * c) * self.inv_gravity, -em, em);
            cmd[2].0[l] = clamp((ax * c + ay * s) * self.inv_gravity, -em, em);
            cmd[3].0[l] = clamp(
                (az + self.gravity) * self.mass,
                -self.thrust_max,
                self.thrust_max,
            );
        }
    }
}
