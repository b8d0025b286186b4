//! The quadcopter's inner loop and plant, run every motion step: attitude PD + X mixer,
//! first-order motors and the rigid body, integrated by explicit Euler (spec §4.3), a lane
//! group of drones at a time.

use super::super::euler::ZxyEuler;
use super::super::lanes::Wide;
use super::super::params::QuadcopterParams;

/// Plant constants derived once from the parameters (reciprocals precomputed).
#[derive(Clone, Debug)]
pub(super) struct Plant {
    kp_att: [Wide; 3],
    kd_att: [Wide; 3],
    /// 1/ct, 1/(d·ct), 1/cm with the lever arm d = 0.7071·len_arm (the original's literal).
    inv_ct: Wide,
    inv_arm_ct: Wide,
    inv_cm: Wide,
    ct: Wide,
    /// ct·d, N·m/(rad/s)².
    ct_arm: Wide,
    cm: Wide,
    t_rotor_inverse: Wide,
    inertia: [Wide; 3],
    inv_inertia: [Wide; 3],
    inv_mass: Wide,
    gravity: Wide,
    h_ground: Wide,
}

/// The 17-row state of a lane group of drones with what is derived from it once per step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Body {
    /// x y z vx vy vz qw qx qy qz p q r w1..w4 (m, m/s, body-to-world quaternion, rad/s).
    pub s: [Wide; 17],
    /// |q|² of `s`'s quaternion.
    pub q_norm2: Wide,
    /// `s`'s quaternion divided by its norm.
    pub q_unit: [Wide; 4],
    /// Euler angles of `q_unit`.
    pub att: ZxyEuler,
    /// dstates rows 4–6 of the last step, m/s².
    pub acc: [Wide; 3],
}

impl Body {
    /// Bodies at the given states (each lane's quaternion must be non-zero).
    pub fn new(s: [Wide; 17]) -> Self {
        let mut b = Self {
            s,
            q_norm2: Wide::ONE,
            q_unit: [Wide::ZERO; 4],
            att: ZxyEuler::LEVEL,
            acc: [Wide::ZERO; 3],
        };
        b.derive();
        b
    }

    /// Recomputes the quaternion norm, unit quaternion and Euler angles from `s`.
    #[inline(always)]
    fn derive(&mut self) {
        let [w, x, y, z] = [self.s[6], self.s[7], self.s[8], self.s[9]];
        let n2 = w * w + x * x + y * y + z * z;
        let inv = inv_sqrt(n2);
        self.q_norm2 = n2;
        self.q_unit = [w * inv, x * inv, y * inv, z * inv];
        self.att = ZxyEuler::from_unit_quaternion(self.q_unit);
    }
}

/// 1/√n2 per lane. The quaternion's n2 stays within 1e-3 of 1 (the stabilisation term pulls it
/// back), and there the square root and division (slow, and on the critical path) are replaced
/// by the series 1 − ε/2 + 3ε²/8 (ε = n2 − 1, error < 4e-10) and one Newton step (error
/// < 1e-18, so within an ulp or two of `1/n2.sqrt()`). Other lanes take the exact formula; a
/// lane's result never depends on the other lanes.
#[inline(always)]
pub(super) fn inv_sqrt(n2: Wide) -> Wide {
    let eps = n2 - 1.0;
    let y0 = 1.0 + eps * (-0.5 + 0.375 * eps);
    let newton = y0 * (1.5 - 0.5 * n2 * (y0 * y0));
    let near = eps.abs().le(Wide::splat(1e-3));
    if near.all() {
        return newton;
    }
    Wide::select(near, newton, 1.0 / n2.sqrt())
}

impl Plant {
    pub(super) fn new(p: &QuadcopterParams) -> Self {
        let arm_m = 0.7071 * p.len_arm;
        Self {
            kp_att: p.kp_att.map(Wide::splat),
            kd_att: p.kd_att.map(Wide::splat),
            inv_ct: Wide::splat(1.0 / p.ct),
            inv_arm_ct: Wide::splat(1.0 / (arm_m * p.ct)),
            inv_cm: Wide::splat(1.0 / p.cm),
            ct: Wide::splat(p.ct),
            ct_arm: Wide::splat(p.ct * arm_m),
            cm: Wide::splat(p.cm),
            t_rotor_inverse: Wide::splat(p.t_rotor_inverse),
            inertia: p.inertia.map(Wide::splat),
            inv_inertia: p.inertia.map(|i| Wide::splat(1.0 / i)),
            inv_mass: Wide::splat(1.0 / p.mass),
            gravity: Wide::splat(p.gravity),
            h_ground: Wide::splat(p.h_ground),
        }
    }

    /// Advances a lane group of drones by `dt_s` under the bottom commands `cmd` = [yaw rate, roll, pitch,
    /// thrust] and stores dstates rows 4–6 in `b.acc`.
    ///
    /// Divergence (bug #25): gravity is the `gravity` parameter, not a hard-coded 9.81 (the
    /// same value by default). Kept: gravity acts only while z > h_ground, no ground contact,
    /// no motor-speed limit. Divisions by constants are multiplications by their reciprocals
    /// and q/|q| is q·(1/|q|) with [`inv_sqrt`] (each within an ulp or two).
    #[inline(always)]
    pub(super) fn step(&self, b: &mut Body, cmd: &[Wide; 4], dt_s: f64) {
        let s = &mut b.s;
        let [yaw_rate_d, roll_d, pitch_d, thrust_d] = *cmd;
        let [p, q, r] = [s[10], s[11], s[12]];

        // Attitude PD and mixer → desired motor speeds.
        let mx = self.kp_att[0] * (roll_d - b.att.roll_rad) - self.kd_att[0] * p;
        let my = self.kp_att[1] * (pitch_d - b.att.pitch_rad) - self.kd_att[1] * q;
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
        let w = [s[13], s[14], s[15], s[16]];
        let w2 = [w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3]];
        let thrust = self.ct * (w2[0] + w2[1] + w2[2] + w2[3]);
        let m_x = self.ct_arm * (-w2[0] + w2[1] + w2[2] - w2[3]);
        let m_y = self.ct_arm * (-w2[0] - w2[1] + w2[2] + w2[3]);
        let m_z = self.cm * (-w2[0] + w2[1] - w2[2] + w2[3]);

        let [hw, hx, hy, hz] = b.q_unit;
        // Third column of R(q̂) = I + 2Q² + 2·q̂w·Q, times F/m.
        let k = thrust * self.inv_mass;
        let g = Wide::select(s[2].gt(self.h_ground), self.gravity, Wide::ZERO);
        let acc = [
            2.0 * (hx * hz + hw * hy) * k,
            2.0 * (hy * hz - hw * hx) * k,
            (1.0 - 2.0 * (hx * hx + hy * hy)) * k - g,
        ];
        let stab = 2.0 * (1.0 - b.q_norm2);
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
        for k in 0..3 {
            s[k] += s[3 + k] * dt_s;
            s[3 + k] += acc[k] * dt_s;
            s[10 + k] += dw_body[k] * dt_s;
        }
        for k in 0..4 {
            s[6 + k] += dq[k] * dt_s;
            let wd = Wide::select(wd2[k].lt(Wide::ZERO), Wide::ZERO, wd2[k].sqrt());
            s[13 + k] += self.t_rotor_inverse * (wd - w[k]) * dt_s;
        }
        b.acc = acc;
        b.derive();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inv_sqrt_is_within_two_ulp() {
        for k in -2000..=2000 {
            let n2 = 1.0 + k as f64 * 1.5e-6;
            let ours = inv_sqrt(Wide::splat(n2)).0[0];
            let exact = 1.0 / n2.sqrt();
            assert!((ours - exact).abs() <= 2.0 * f64::EPSILON, "n2 = {n2}: {ours} vs {exact}");
        }
        let mut v = Wide::splat(1.0 + 1e-7);
        v.0[3] = 4.0;
        let r = inv_sqrt(v);
        assert_eq!(r.0[3], 0.5);
        assert_eq!(r.0[0].to_bits(), inv_sqrt(Wide::splat(1.0 + 1e-7)).0[0].to_bits());
    }
}
