//! The quadcopter's inner loop and plant, run every motion step: attitude PD + X mixer,
//! first-order motors and the rigid body, integrated by explicit Euler (spec §4.3).

use super::super::euler::{ZxyEuler, ZxyEulerLanes};
use super::super::lanes::{LANES, Wide};
use super::super::params::QuadcopterParams;

/// Plant constants derived once from the parameters (reciprocals precomputed).
#[derive(Clone, Debug)]
pub(super) struct Plant {
    kp_att: [f64; 3],
    kd_att: [f64; 3],
    /// 1/ct, 1/(d·ct), 1/cm with the lever arm d = 0.7071·len_arm (the original's literal).
    inv_ct: f64,
    inv_arm_ct: f64,
    inv_cm: f64,
    ct: f64,
    /// ct·d, N·m/(rad/s)².
    ct_arm: f64,
    cm: f64,
    t_rotor_inverse: f64,
    inertia: [f64; 3],
    inv_inertia: [f64; 3],
    inv_mass: f64,
    gravity: f64,
    h_ground: f64,
}

/// The 17-row state of a lane group with what is derived from it once per step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Body {
    /// x y z vx vy vz qw qx qy qz p q r w1..w4 (m, m/s, body-to-world quaternion, rad/s).
    pub s: [Wide; 17],
    /// |q|² of `s`'s quaternion.
    pub q_norm2: Wide,
    /// `s`'s quaternion divided by its norm.
    pub q_unit: [Wide; 4],
    /// Euler angles of `q_unit`.
    pub att: ZxyEulerLanes,
    /// dstates rows 4–6 of the last step, m/s².
    pub acc: [Wide; 3],
}

/// |q|² and 1/|q| of a quaternion, the latter when |q|² is within 1e-3 of 1 (else `None`).
///
/// The quaternion stays that close to unit norm (the stabilisation term pulls it back), and
/// there the square root and division (slow, and on the critical path) are replaced by the
/// series 1 − ε/2 + 3ε²/8 (ε = |q|² − 1, error < 4e-10) and one Newton step (error < 1e-18),
/// within an ulp or two of `1/n2.sqrt()`.
#[inline(always)]
fn near_unit_inv_norm(q: [f64; 4]) -> (f64, Option<f64>) {
    let n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    let eps = n2 - 1.0;
    let y0 = 1.0 + eps * (-0.5 + 0.375 * eps);
    let y = y0 * (1.5 - 0.5 * n2 * (y0 * y0));
    (n2, (eps.abs() <= 1e-3).then_some(y))
}

impl Body {
    /// Bodies at the given states (each lane's quaternion must be non-zero).
    pub fn new(s: [Wide; 17]) -> Self {
        let mut b = Self {
            s,
            q_norm2: Wide::ONE,
            q_unit: [Wide::ZERO; 4],
            att: ZxyEulerLanes::LEVEL,
            acc: [Wide::ZERO; 3],
        };
        for l in 0..LANES {
            b.derive(l);
        }
        b
    }

    /// The quaternion of lane `l`.
    #[inline(always)]
    fn quaternion(&self, l: usize) -> [f64; 4] {
        [
            self.s[6].0[l],
            self.s[7].0[l],
            self.s[8].0[l],
            self.s[9].0[l],
        ]
    }

    /// Stores the derived quantities of lane `l`.
    #[inline(always)]
    fn set_derived(&mut self, l: usize, n2: f64, q_unit: [f64; 4], att: &ZxyEuler) {
        self.q_norm2.0[l] = n2;
        for (u, &c) in self.q_unit.iter_mut().zip(&q_unit) {
            u.0[l] = c;
        }
        self.att.set(l, att);
    }

    /// Recomputes lane `l`'s |q|², unit quaternion and Euler angles from `s` (any attitude).
    fn derive(&mut self, l: usize) {
        let q = self.quaternion(l);
        let (n2, near) = near_unit_inv_norm(q);
        let inv = near.unwrap_or_else(|| 1.0 / n2.sqrt());
        let u = q.map(|c| c * inv);
        self.set_derived(l, n2, u, &ZxyEuler::from_unit_quaternion(u));
    }
}

impl Plant {
    pub(super) fn new(p: &QuadcopterParams) -> Self {
        // The original's literal, not 1/√2.
        #[allow(clippy::approx_constant)]
        let arm_m = 0.7071 * p.len_arm;
        Self {
            kp_att: p.kp_att,
            kd_att: p.kd_att,
            inv_ct: 1.0 / p.ct,
            inv_arm_ct: 1.0 / (arm_m * p.ct),
            inv_cm: 1.0 / p.cm,
            ct: p.ct,
            ct_arm: p.ct * arm_m,
            cm: p.cm,
            t_rotor_inverse: p.t_rotor_inverse,
            inertia: p.inertia,
            inv_inertia: p.inertia.map(|i| 1.0 / i),
            inv_mass: 1.0 / p.mass,
            gravity: p.gravity,
            h_ground: p.h_ground,
        }
    }

    /// Advances a lane group by `dt_s` under the bottom commands `cmd` = [yaw rate, roll,
    /// pitch, thrust] and stores dstates rows 4–6 in `b.acc`.
    ///
    /// Divergence (bug #25): gravity is the `gravity` parameter, not a hard-coded 9.81 (the
    /// same value by default). Kept: gravity acts only while z > h_ground, no ground contact,
    /// no motor-speed limit. Divisions by constants are multiplications by their reciprocals,
    /// and q/|q| is q·(1/|q|) (each within an ulp or two).
    // The lane loop indexes a dozen arrays by lane and row: plain indices read best.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(super) fn step(&self, b: &mut Body, cmd: &[Wide; 4], dt_s: f64) {
        // Lanes whose new attitude is not near-level with a near-unit quaternion.
        let mut redo = [false; LANES];
        for l in 0..LANES {
            let s = |k: usize| b.s[k].0[l];
            let [yaw_rate_d, roll_d, pitch_d, thrust_d] =
                [cmd[0].0[l], cmd[1].0[l], cmd[2].0[l], cmd[3].0[l]];
            let [p, q, r] = [s(10), s(11), s(12)];

            // Attitude PD and mixer → desired motor speeds.
            let mx = self.kp_att[0] * (roll_d - b.att.roll_rad.0[l]) - self.kd_att[0] * p;
            let my = self.kp_att[1] * (pitch_d - b.att.pitch_rad.0[l]) - self.kd_att[1] * q;
            let mz = self.kd_att[2] * (yaw_rate_d - r);
            let f = thrust_d * self.inv_ct;
            let bx = mx * self.inv_arm_ct;
            let by = my * self.inv_arm_ct;
            let bz = mz * self.inv_cm;
            let wd2 = [
                0.25 * (f - bx - by - bz),
                0.25 * (f + bx - by + bz),
                0.25 * (f + bx + by - bz),
                0.25 * (f - bx + by + bz),
            ];

            // Rigid body from the current motor speeds.
            let w = [s(13), s(14), s(15), s(16)];
            let w2 = [w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3]];
            let thrust = self.ct * (w2[0] + w2[1] + w2[2] + w2[3]);
            let m_x = self.ct_arm * (-w2[0] + w2[1] + w2[2] - w2[3]);
            let m_y = self.ct_arm * (-w2[0] - w2[1] + w2[2] + w2[3]);
            let m_z = self.cm * (-w2[0] + w2[1] - w2[2] + w2[3]);

            let u = &b.q_unit;
            let [hw, hx, hy, hz] = [u[0].0[l], u[1].0[l], u[2].0[l], u[3].0[l]];
            // Third column of R(q̂) = I + 2Q² + 2·q̂w·Q, times F/m.
            let k = thrust * self.inv_mass;
            let g = if s(2) > self.h_ground {
                self.gravity
            } else {
                0.0
            };
            let acc = [
                2.0 * (hx * hz + hw * hy) * k,
                2.0 * (hy * hz - hw * hx) * k,
                (1.0 - 2.0 * (hx * hx + hy * hy)) * k - g,
            ];
            let stab = 2.0 * (1.0 - b.q_norm2.0[l]);
            let dq = [
                -0.5 * (p * hx + q * hy + r * hz) + stab * hw,
                0.5 * (p * hw + r * hy - q * hz) + stab * hx,
                0.5 * (q * hw - r * hx + p * hz) + stab * hy,
                0.5 * (r * hw + q * hx - p * hy) + stab * hz,
            ];
            let [ix, iy, iz] = self.inertia;
            let dw_body = [
                (m_x - (q * (iz * r) - r * (iy * q))) * self.inv_inertia[0],
                (m_y - (r * (ix * p) - p * (iz * r))) * self.inv_inertia[1],
                (m_z - (p * (iy * q) - q * (ix * p))) * self.inv_inertia[2],
            ];

            // Explicit Euler of all 17 rows (position with the old velocity).
            let mut n = [0.0; 17];
            for k in 0..3 {
                n[k] = s(k) + s(3 + k) * dt_s;
                n[3 + k] = s(3 + k) + acc[k] * dt_s;
                n[10 + k] = s(10 + k) + dw_body[k] * dt_s;
            }
            for k in 0..4 {
                n[6 + k] = s(6 + k) + dq[k] * dt_s;
                let wd = if wd2[k] < 0.0 { 0.0 } else { wd2[k].sqrt() };
                n[13 + k] = w[k] + self.t_rotor_inverse * (wd - w[k]) * dt_s;
            }
            for k in 0..17 {
                b.s[k].0[l] = n[k];
            }
            for k in 0..3 {
                b.acc[k].0[l] = acc[k];
            }

            // The new state's derived quantities, near-level form (others are redone below).
            let qn = [n[6], n[7], n[8], n[9]];
            let (n2, inv) = near_unit_inv_norm(qn);
            let k = inv.unwrap_or(1.0);
            let u = [qn[0] * k, qn[1] * k, qn[2] * k, qn[3] * k];
            let att = ZxyEuler::near_level(u);
            redo[l] = inv.is_none() || att.is_none();
            b.set_derived(l, n2, u, &att.unwrap_or_default());
        }
        if redo.iter().fold(false, |a, &r| a | r) {
            for (l, _) in redo.iter().enumerate().filter(|(_, r)| **r) {
                b.derive(l);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_unit_inv_norm_is_within_two_ulp() {
        for k in -700..=700 {
            let n2 = 1.0 + k as f64 * 1.4e-6;
            let (m2, inv) = near_unit_inv_norm([n2.sqrt(), 0.0, 0.0, 0.0]);
            let exact = 1.0 / m2.sqrt();
            let ours = inv.expect("near unit");
            assert!(
                (ours - exact).abs() <= 2.0 * f64::EPSILON,
                "n2 = {n2}: {ours} vs {exact}"
            );
        }
        assert_eq!(near_unit_inv_norm([2.0, 0.0, 0.0, 0.0]), (4.0, None));
    }

    #[test]
    fn derived_quantities_do_not_depend_on_other_lanes() {
        // Lane 0 near-level; lane 1 tilted and off unit norm: lane 0 gets the same bits as in
        // a group where every lane is near-level.
        let mut s = [Wide::ZERO; 17];
        let q0 = [0.999, 0.01, -0.02, 0.03];
        for l in 0..LANES {
            for k in 0..4 {
                s[6 + k].0[l] = q0[k];
            }
        }
        let alone = Body::new(s);
        for (k, c) in [1.2, 0.5, 0.4, -0.2].iter().enumerate() {
            s[6 + k].0[1] = *c;
        }
        let mixed = Body::new(s);
        let bits = |b: &Body, l: usize| {
            [
                b.att.yaw_rad,
                b.att.roll_rad,
                b.att.pitch_rad,
                b.att.sin_yaw,
                b.q_unit[1],
            ]
            .map(|w| w.0[l].to_bits())
        };
        assert_eq!(bits(&alone, 0), bits(&mixed, 0));
        assert_ne!(bits(&alone, 1), bits(&mixed, 1));
    }
}
