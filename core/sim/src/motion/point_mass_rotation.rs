//! `point_mass_rotation`: an agent that flies at the commanded speed but turns at most
//! `theta_max` per second (spec §4.2).

use coflyers_abi::{AgentObservation, ControlMode, UpperCommand};

use super::masks::BottomMask;
use super::params::PointMassRotationParams;
use super::point_mass::cap_norm;
use crate::math::{V3, add, cross, dot, norm, scale};
use coflyers_fastmath::{Simd, multiversion};

/// A swarm of point-mass + rotation agents.
///
/// Structure of arrays (one `Vec` per coordinate), so the per-step loops run over contiguous
/// lanes and vectorise. The velocity and the bottom command live in two buffers that swap
/// roles instead of being copied: a step makes the command the velocity (`v = v_new`) by
/// pointing the velocity at the command's buffer, and the next control call writes its
/// command into the other one.
#[derive(Clone, Debug)]
pub struct PointMassRotationSwarm {
    p: PointMassRotationParams,
    /// Positions x, y, z, m.
    position_m: [Vec<f64>; 3],
    /// Two velocity buffers (x, y, z each), m/s: `buf[vel]` is the velocity, `buf[cmd]` the
    /// bottom command (the new velocity); equal indices after a step.
    buf_mps: [[Vec<f64>; 3]; 2],
    vel: usize,
    cmd: usize,
    /// Where each agent holds while its mode is unknown (latched on entry), m.
    hold_m: Vec<Option<V3>>,
    /// Number of `Some` in `hold_m` (0 lets the common all-known case skip the latch).
    holding: usize,
    simd: Simd,
}

impl PointMassRotationSwarm {
    /// Agents at the given positions (m) and velocities (m/s), zero command.
    pub fn new(p: &PointMassRotationParams, positions_m: &[V3], velocities_mps: &[V3]) -> Self {
        assert_eq!(
            positions_m.len(),
            velocities_mps.len(),
            "one velocity per position"
        );
        let n = positions_m.len();
        let column = |rows: &[V3], k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let zeros = || [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        Self {
            p: p.clone(),
            position_m: [0, 1, 2].map(|k| column(positions_m, k)),
            buf_mps: [[0, 1, 2].map(|k| column(velocities_mps, k)), zeros()],
            vel: 0,
            cmd: 1,
            hold_m: vec![None; n],
            holding: 0,
            simd: Simd::detect(),
        }
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.hold_m.len()
    }

    /// Writes position, velocity, zero acceleration (dstates rows 4–6 are always 0) and zero
    /// attitude.
    pub fn observe(&self, out: &mut [AgentObservation]) {
        self.observe_kinematics(out);
        for o in out.iter_mut() {
            o.acceleration_mps2 = [0.0; 3];
            o.attitude_rad = [0.0; 3];
        }
    }

    /// The position and velocity parts of [`Self::observe`] only (the rest is constant).
    pub fn observe_kinematics(&self, out: &mut [AgentObservation]) {
        assert_eq!(out.len(), self.n_agents(), "one observation slot per agent");
        let n = out.len();
        let [x, y, z] = &self.position_m;
        let (x, y, z) = (&x[..n], &y[..n], &z[..n]);
        let [vx, vy, vz] = &self.buf_mps[self.vel];
        let (vx, vy, vz) = (&vx[..n], &vy[..n], &vz[..n]);
        for (i, o) in out.iter_mut().enumerate() {
            o.position_m = [x[i], y[i], z[i]];
            o.velocity_mps = [vx[i], vy[i], vz[i]];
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
    ///
    /// When every agent has the same known mode and none holds (the shipped algorithms), one
    /// vectorised loop with that mode's mask built in computes every agent with the same IEEE
    /// operations as the per-agent path.
    pub fn bottom_control(&mut self, commands: &[UpperCommand], period_s: f64) {
        assert_eq!(commands.len(), self.n_agents(), "one command per agent");
        let limit = TurnLimit::new(self.p.theta_max * period_s);
        let cmd = 1 - self.vel;
        self.cmd = cmd;
        let (first, second) = self.buf_mps.split_at_mut(1);
        let (v, out) = if cmd == 1 {
            (&first[0], &mut second[0])
        } else {
            (&second[0], &mut first[0])
        };
        let [vx, vy, vz] = v;
        let [ox, oy, oz] = out;
        let (v, out) = (
            [&vx[..], &vy[..], &vz[..]],
            [&mut ox[..], &mut oy[..], &mut oz[..]],
        );
        let x = [
            &self.position_m[0][..],
            &self.position_m[1][..],
            &self.position_m[2][..],
        ];
        let mode = commands.first().map_or(ControlMode::NONE, |c| c.mode);
        let mask = BottomMask::for_mode(mode, false);
        let uniform =
            mask.is_some() && self.holding == 0 && commands.iter().all(|c| c.mode == mode);
        let (p, simd) = (&self.p, self.simd);
        match mask {
            Some(BottomMask::POSITION) if uniform => {
                control_simd::<{ BottomMask::POSITION.0 }>(simd, p, &limit, x, v, commands, out)
            }
            Some(BottomMask::VELOCITY) if uniform => {
                control_simd::<{ BottomMask::VELOCITY.0 }>(simd, p, &limit, x, v, commands, out)
            }
            Some(BottomMask::VELOCITY_HORIZONTAL) if uniform => {
                const M: u8 = BottomMask::VELOCITY_HORIZONTAL.0;
                control_simd::<M>(simd, p, &limit, x, v, commands, out)
            }
            _ => {
                for (i, c) in commands.iter().enumerate() {
                    let xi = [x[0][i], x[1][i], x[2][i]];
                    let vi = [v[0][i], v[1][i], v[2][i]];
                    let hold = &mut self.hold_m[i];
                    let r = match BottomMask::for_mode(c.mode, false) {
                        Some(m) => {
                            if hold.take().is_some() {
                                self.holding -= 1;
                            }
                            control(p, &limit, m, xi, vi, c)
                        }
                        None => {
                            if hold.is_none() {
                                self.holding += 1;
                            }
                            let target = *hold.get_or_insert(xi);
                            let hold = UpperCommand {
                                position_m: target,
                                ..UpperCommand::default()
                            };
                            control(p, &limit, BottomMask::POSITION, xi, vi, &hold)
                        }
                    };
                    for k in 0..3 {
                        out[k][i] = r[k];
                    }
                }
            }
        }
    }

    /// `pmr_dynamics_update`: x += v_new·dt (the **new** velocity), v = v_new.
    pub fn step(&mut self, dt_s: f64) {
        self.step_wrapped(dt_s, [0.0; 3], [0.0; 3], 0);
    }

    /// [`Self::step`], then the periodic wrap of [`Self::wrap_periodic`], in one pass.
    pub fn step_wrapped(&mut self, dt_s: f64, min_m: V3, max_m: V3, axes_mask: u32) {
        self.vel = self.cmd;
        let c = &self.buf_mps[self.cmd];
        for k in 0..3 {
            let wrap = axes_mask & (1 << k) != 0;
            let (lo, hi) = (min_m[k], max_m[k]);
            step_axis_simd(
                self.simd,
                &mut self.position_m[k],
                &c[k],
                dt_s,
                wrap,
                lo,
                hi,
            );
        }
    }

    /// The periodic wrap of spec §5.9 on the axes of `axes_mask` (see
    /// [`super::MotionSwarm::wrap_periodic`]).
    pub fn wrap_periodic(&mut self, min_m: V3, max_m: V3, axes_mask: u32) {
        for k in 0..3 {
            if axes_mask & (1 << k) != 0 {
                for x in &mut self.position_m[k] {
                    *x = wrap_coordinate(*x, min_m[k], max_m[k]);
                }
            }
        }
    }

    /// x, y, z, vx, vy, vz of agent `i`; returns 6.
    pub fn state_rows(&self, i: usize, out: &mut [f64]) -> usize {
        let v = &self.buf_mps[self.vel];
        for k in 0..3 {
            out[k] = self.position_m[k][i];
            out[3 + k] = v[k][i];
        }
        6
    }

    /// The last commanded velocity, then 0.
    pub fn bottom_rows(&self, i: usize) -> [f64; 4] {
        let c = &self.buf_mps[self.cmd];
        [c[0][i], c[1][i], c[2][i], 0.0]
    }
}

/// One wrap of coordinate `x` into [`lo`, `hi`]: +(hi − lo) below, −(hi − lo) above (the
/// span is computed as the original does, per coordinate, from the same two values).
#[inline(always)]
fn wrap_coordinate(x: f64, lo: f64, hi: f64) -> f64 {
    let span = hi - lo;
    if x < lo {
        x + span
    } else if x > hi {
        x - span
    } else {
        x
    }
}

/// One axis of the dynamics update, `x += c·dt`, then the wrap when `wrap`; branch-free per
/// lane (both candidates computed, one selected) so it vectorises.
#[inline(always)]
fn step_axis(x: &mut [f64], c: &[f64], dt_s: f64, wrap: bool, lo: f64, hi: f64) {
    let c = &c[..x.len()];
    if wrap {
        for (x, c) in x.iter_mut().zip(c) {
            *x = wrap_coordinate(*x + c * dt_s, lo, hi);
        }
    } else {
        for (x, c) in x.iter_mut().zip(c) {
            *x += c * dt_s;
        }
    }
}

multiversion! {
    /// [`step_axis`] in the copy for `simd`.
    fn step_axis_simd(x: &mut [f64], c: &[f64], dt_s: f64, wrap: bool, lo: f64, hi: f64) => step_axis
}

/// The per-agent [`control`] of every agent with the constant mask `MASK`, as one loop over
/// the lanes: the mask's branches fold away and the data-dependent ones become selects, so
/// the compiler vectorises it, with the same IEEE operations on every lane as `control`.
#[inline(always)]
fn control_all<const MASK: u8>(
    p: &PointMassRotationParams,
    limit: &TurnLimit,
    x: [&[f64]; 3],
    v: [&[f64]; 3],
    commands: &[UpperCommand],
    out: [&mut [f64]; 3],
) {
    let n = commands.len();
    let (x0, x1, x2) = (&x[0][..n], &x[1][..n], &x[2][..n]);
    let (v0, v1, v2) = (&v[0][..n], &v[1][..n], &v[2][..n]);
    let [o0, o1, o2] = out;
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    for i in 0..n {
        let r = control(
            p,
            limit,
            BottomMask(MASK),
            [x0[i], x1[i], x2[i]],
            [v0[i], v1[i], v2[i]],
            &commands[i],
        );
        o0[i] = r[0];
        o1[i] = r[1];
        o2[i] = r[2];
    }
}

multiversion! {
    /// [`control_all`] in the copy for `simd`.
    fn control_simd<const MASK: u8>(
        p: &PointMassRotationParams,
        limit: &TurnLimit,
        x: [&[f64]; 3],
        v: [&[f64]; 3],
        commands: &[UpperCommand],
        out: [&mut [f64]; 3],
    ) => control_all
}

/// MATLAB's `sign`.
#[inline(always)]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The turn budget of one bottom call: at most `max_rad` (rad), with its cosine and sine
/// computed once per call, so no agent needs an inverse cosine or a sine.
#[derive(Clone, Copy, Debug)]
struct TurnLimit {
    max_rad: f64,
    cos_max: f64,
    sin_max: f64,
}

impl TurnLimit {
    fn new(max_rad: f64) -> Self {
        let (sin_max, cos_max) = max_rad.sin_cos();
        Self {
            max_rad,
            cos_max,
            sin_max,
        }
    }

    /// Whether the angle between two non-zero vectors (`dot_uv`, `norm_u`, `norm_v`) is within
    /// the budget: `acos(clamp(cos)) ≤ max_rad` decided on the cosine (acos is decreasing on
    /// [−1, 1]). As `f64::min` in the angle form, a NaN cosine is not within and a NaN budget
    /// limits nothing.
    #[inline(always)]
    fn reaches(&self, dot_uv: f64, norm_u: f64, norm_v: f64) -> bool {
        let c = (dot_uv / (norm_u * norm_v)).clamp(-1.0, 1.0);
        self.max_rad >= std::f64::consts::PI
            || self.max_rad.is_nan()
            || (self.max_rad >= 0.0 && c >= self.cos_max)
    }

    /// Sine and cosine of the clamped turn `max_rad · sign` (sign −1, 0 or 1).
    #[inline(always)]
    fn signed_sin_cos(&self, sign: f64) -> (f64, f64) {
        if sign == 0.0 {
            (0.0, 1.0)
        } else {
            (sign * self.sin_max, self.cos_max)
        }
    }
}

/// The new velocity of one agent with mask `m` (spec §4.2), m/s.
///
/// Divergence (bug #24): the original divides by zero when the current speed (or the desired
/// one) is 0. Here a zero desired speed gives a zero velocity (no turn), and a zero current
/// speed (no heading to turn from) takes the desired velocity at once.
#[inline(always)]
fn control(
    p: &PointMassRotationParams,
    limit: &TurnLimit,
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
        turn_horizontal(limit, v, vd)
    } else {
        turn_3d(limit, v, vd)
    }
}

/// Height-holding masks: rotate the horizontal velocity towards the desired one by at most
/// the budget about z, take the desired horizontal speed and vertical velocity.
///
/// Within the budget the rotation by the exact angle, rescaled to the desired speed, is the
/// desired horizontal velocity itself, so it is taken directly; beyond it the velocity turns
/// by ±max (the sign of the z of v × v_d; none when they are parallel or opposite).
#[inline(always)]
fn turn_horizontal(limit: &TurnLimit, v: V3, vd: V3) -> V3 {
    let (vh, vdh) = ([v[0], v[1], 0.0], [vd[0], vd[1], 0.0]);
    let (nv, nd) = (norm(vh), norm(vdh));
    let h = if nd == 0.0 {
        [0.0, 0.0]
    } else if nv == 0.0 || limit.reaches(dot(vh, vdh), nv, nd) {
        [vd[0], vd[1]]
    } else {
        let (s, co) = limit.signed_sin_cos(sign(cross(vh, vdh)[2]));
        let k = nd / nv;
        [(co * vh[0] - s * vh[1]) * k, (s * vh[0] + co * vh[1]) * k]
    };
    [h[0], h[1], vd[2]]
}

/// Other masks: rotate the 3-D velocity towards the desired one by at most the budget
/// (Rodrigues about v × v_d) and take the desired speed; within the budget that is the
/// desired velocity itself.
#[inline(always)]
fn turn_3d(limit: &TurnLimit, v: V3, vd: V3) -> V3 {
    let (nv, nd) = (norm(v), norm(vd));
    if nd == 0.0 {
        return [0.0; 3];
    }
    if nv == 0.0 || limit.reaches(dot(v, vd), nv, nd) {
        return vd;
    }
    let axis = cross(v, vd);
    let na = norm(axis);
    let n = scale(axis, 1.0 / if na == 0.0 { 1e-16 } else { na });
    let (s, co) = limit.signed_sin_cos(1.0);
    let u = scale(v, 1.0 / nv);
    let r = add(
        add(scale(u, co), scale(cross(n, u), s)),
        scale(n, dot(n, u) * (1.0 - co)),
    );
    scale(r, nd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The angle form of spec §4.2: rotate by min(acos(clamped cosine), max), then rescale.
    fn horizontal_by_angle(max_rad: f64, v: V3, vd: V3) -> V3 {
        let (vh, vdh) = ([v[0], v[1], 0.0], [vd[0], vd[1], 0.0]);
        let (nv, nd) = (norm(vh), norm(vdh));
        let angle = (dot(vh, vdh) / (nv * nd)).clamp(-1.0, 1.0).acos();
        let theta = angle.min(max_rad) * sign(cross(vh, vdh)[2]);
        let (s, co) = theta.sin_cos();
        let k = nd / nv;
        [
            (co * vh[0] - s * vh[1]) * k,
            (s * vh[0] + co * vh[1]) * k,
            vd[2],
        ]
    }

    fn spatial_by_angle(max_rad: f64, v: V3, vd: V3) -> V3 {
        let (nv, nd) = (norm(v), norm(vd));
        let axis = cross(v, vd);
        let n = scale(axis, 1.0 / norm(axis));
        let theta = (dot(v, vd) / (nv * nd))
            .clamp(-1.0, 1.0)
            .acos()
            .min(max_rad);
        let (s, co) = theta.sin_cos();
        let u = scale(v, 1.0 / nv);
        let r = add(
            add(scale(u, co), scale(cross(n, u), s)),
            scale(n, dot(n, u) * (1.0 - co)),
        );
        scale(r, nd)
    }

    #[test]
    fn the_cosine_test_turns_as_the_angle_form() {
        let mut s = 5u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut clamped = [0usize; 2];
        for k in 0..20_000 {
            let max_rad = [0.07, 0.3, 1.0, 3.0][k % 4];
            let limit = TurnLimit::new(max_rad);
            let v = [rnd(), rnd(), rnd()];
            // Desired velocities near and far from the current heading.
            let spread = if k % 2 == 0 { 0.05 } else { 1.0 };
            let vd = [
                v[0] + spread * rnd(),
                v[1] + spread * rnd(),
                v[2] + spread * rnd(),
            ];
            // The angle form is the less accurate one near a zero turn (acos of a cosine near 1
            // loses about δ/sin θ of the angle), hence the tolerance (speeds below 2 m/s).
            let close = |a: V3, b: V3| (0..3).all(|i| (a[i] - b[i]).abs() <= 1e-8);
            let (h, h_ref) = (
                turn_horizontal(&limit, v, vd),
                horizontal_by_angle(max_rad, v, vd),
            );
            assert!(close(h, h_ref), "{k}: {h:?} vs {h_ref:?}");
            let (t, t_ref) = (turn_3d(&limit, v, vd), spatial_by_angle(max_rad, v, vd));
            assert!(close(t, t_ref), "{k}: {t:?} vs {t_ref:?}");
            let (vh, vdh) = ([v[0], v[1], 0.0], [vd[0], vd[1], 0.0]);
            clamped[0] += usize::from(!limit.reaches(dot(vh, vdh), norm(vh), norm(vdh)));
            clamped[1] += usize::from(!limit.reaches(dot(v, vd), norm(v), norm(vd)));
        }
        // Both branches are exercised.
        assert!(
            clamped.iter().all(|&c| c > 1000 && c < 19_000),
            "{clamped:?}"
        );
    }

    /// Random states with the special cases mixed in: zero, parallel and opposite velocities,
    /// desired speeds above the cap, commanded positions at the agent.
    fn random_swarm(n: usize, seed: u64) -> (Vec<V3>, Vec<V3>, Vec<UpperCommand>) {
        let mut s = seed;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut xs, mut vs, mut cs) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let x = [rnd() * 5.0, rnd() * 5.0, 1.0 + rnd()];
            let mut v = [rnd() * 0.2, rnd() * 0.2, rnd() * 0.1];
            let mut cv = [rnd() * 0.2, rnd() * 0.2, rnd() * 0.1];
            let mut cp = [x[0] + rnd(), x[1] + rnd(), x[2] + rnd()];
            match i % 7 {
                0 => v = [0.0; 3],
                1 => cv = [0.0; 3],
                2 => cv = scale(v, 3.0),
                3 => cv = scale(v, -1.0),
                4 => cp = x,
                5 => v = [v[0], v[1], 0.0],
                _ => {}
            }
            xs.push(x);
            vs.push(v);
            cs.push(UpperCommand {
                position_m: cp,
                velocity_mps: cv,
                ..UpperCommand::default()
            });
        }
        (xs, vs, cs)
    }

    /// A Vicsek-like swarm: height held exactly, commanded speed at the cap (so rounding caps
    /// some lanes) or below it in every other block, headings near the current ones (within
    /// the turn budget) except in every third block.
    fn aligned_swarm(n: usize) -> (Vec<V3>, Vec<V3>, Vec<UpperCommand>) {
        let (mut xs, mut vs, mut cs) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let a = i as f64 * 0.37;
            let block = i / 8;
            let turn = if block % 3 == 2 {
                0.5
            } else {
                0.01 * (i % 5) as f64
            };
            let speed = if block % 2 == 0 { 0.1 } else { 0.09 };
            let x = [a.sin() * 4.0, a.cos() * 3.0, 1.0];
            xs.push(x);
            vs.push([0.1 * a.cos(), 0.1 * a.sin(), 0.0]);
            cs.push(UpperCommand {
                position_m: [x[0], x[1], 1.0],
                velocity_mps: [speed * (a + turn).cos(), speed * (a + turn).sin(), 0.0],
                ..UpperCommand::default()
            });
        }
        (xs, vs, cs)
    }

    /// Every kernel copy of the one-mode loop gives the per-agent function's bits, for each
    /// mode, over several steps (so velocities come from previous commands), on random and
    /// on Vicsek-like swarms (whose blocks take the shortcuts), and the mixed-mode path (with
    /// holds) the same as the per-agent function.
    #[test]
    fn vector_loop_is_bit_identical_to_the_per_agent_control() {
        let p = PointMassRotationParams {
            speed_max: 0.1,
            theta_max: 0.7,
            t_p: 0.1,
        };
        let cases = [random_swarm(203, 11), aligned_swarm(203)];
        let modes = [
            ControlMode::HOVER,
            ControlMode::VELOCITY,
            ControlMode::VELOCITY_HORIZONTAL,
        ];
        for ((xs, vs, cs), mode) in cases.iter().flat_map(|c| modes.map(|m| (c, m))) {
            for simd in Simd::available() {
                let (xs, vs, mut cs) = (xs.clone(), vs.clone(), cs.clone());
                cs.iter_mut().for_each(|c| c.mode = mode);
                let mut swarm = PointMassRotationSwarm::new(&p, &xs, &vs);
                swarm.simd = simd;
                let mut reference = swarm.clone();
                reference.simd = Simd::SCALAR;
                for step in 0..4 {
                    let limit = TurnLimit::new(p.theta_max * 0.1);
                    let m = BottomMask::for_mode(mode, false).unwrap();
                    let expected: Vec<V3> = (0..xs.len())
                        .map(|i| {
                            let mut r = [0.0; 6];
                            reference.state_rows(i, &mut r);
                            let (x, v) = ([r[0], r[1], r[2]], [r[3], r[4], r[5]]);
                            control(&p, &limit, m, x, v, &cs[i])
                        })
                        .collect();
                    swarm.bottom_control(&cs, 0.1);
                    for (i, e) in expected.iter().enumerate() {
                        let got = swarm.bottom_rows(i);
                        for k in 0..3 {
                            assert_eq!(
                                got[k].to_bits(),
                                e[k].to_bits(),
                                "{mode:?} {simd:?} step {step} agent {i} axis {k}"
                            );
                        }
                    }
                    swarm.step_wrapped(0.1, [-4.0; 3], [4.0; 3], 0b011);
                    reference = swarm.clone();
                }
            }
        }
        // Mixed modes, an unknown one among them: per agent, with the hold latched.
        let (xs, vs, mut cs) = random_swarm(50, 3);
        for (i, c) in cs.iter_mut().enumerate() {
            c.mode = ControlMode([6, 7, 5, 8, 0][i % 5]);
        }
        let mut swarm = PointMassRotationSwarm::new(&p, &xs, &vs);
        let limit = TurnLimit::new(p.theta_max * 0.1);
        swarm.bottom_control(&cs, 0.1);
        assert_eq!(swarm.holding, 20);
        for i in 0..xs.len() {
            let e = match BottomMask::for_mode(cs[i].mode, false) {
                Some(m) => control(&p, &limit, m, xs[i], vs[i], &cs[i]),
                None => {
                    let hold = UpperCommand {
                        position_m: xs[i],
                        ..UpperCommand::default()
                    };
                    control(&p, &limit, BottomMask::POSITION, xs[i], vs[i], &hold)
                }
            };
            assert_eq!(swarm.bottom_rows(i)[..3], e[..], "agent {i}");
        }
        // Back to one known mode: the holds are released and the vector loop runs.
        cs.iter_mut().for_each(|c| c.mode = ControlMode::VELOCITY);
        swarm.bottom_control(&cs, 0.1);
        assert_eq!(swarm.holding, 0);
        assert!(swarm.hold_m.iter().all(Option::is_none));
    }

    /// The fused step and wrap equal a step followed by the wrap.
    #[test]
    fn fused_step_and_wrap_equal_the_two_passes() {
        let p = PointMassRotationParams::default();
        let (xs, vs, mut cs) = random_swarm(77, 5);
        cs.iter_mut().for_each(|c| c.mode = ControlMode::VELOCITY);
        for simd in Simd::available() {
            let mut a = PointMassRotationSwarm::new(&p, &xs, &vs);
            a.simd = simd;
            a.bottom_control(&cs, 0.1);
            let mut b = a.clone();
            a.step_wrapped(40.0, [-3.0, -2.0, 0.5], [3.0, 2.0, 1.5], 0b101);
            b.step(40.0);
            b.wrap_periodic([-3.0, -2.0, 0.5], [3.0, 2.0, 1.5], 0b101);
            assert_eq!(a.position_m, b.position_m, "{simd:?}");
            assert_eq!(a.buf_mps[a.vel], b.buf_mps[b.vel]);
        }
    }

    #[test]
    fn opposite_and_zero_velocities_keep_their_rules() {
        let limit = TurnLimit::new(0.07);
        // Opposite: no turn direction (sign 0), the speed becomes the desired one.
        assert_eq!(
            turn_horizontal(&limit, [1.0, 0.0, 0.0], [-2.0, 0.0, 0.5]),
            [2.0, 0.0, 0.5]
        );
        assert_eq!(
            turn_horizontal(&limit, [0.0; 3], [0.3, 0.4, 0.0]),
            [0.3, 0.4, 0.0]
        );
        assert_eq!(turn_3d(&limit, [1.0, 0.0, 0.0], [0.0; 3]), [0.0; 3]);
        // Within the budget the desired velocity is taken as it is.
        let vd = [0.999, 0.01, 0.02];
        assert_eq!(turn_3d(&limit, [1.0, 0.0, 0.0], vd), vd);
    }
}
