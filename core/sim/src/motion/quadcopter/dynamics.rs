//! The quadcopter's inner loop and plant, run every motion step: attitude PD + X mixer,
//! first-order motors and the rigid body, integrated by explicit Euler (spec §4.3).

use super::super::euler::ZxyEuler;
use super::super::params::QuadcopterParams;

/// Plant constants derived once from the parameters.
#[derive(Clone, Debug)]
pub(super) struct Plant {
    kp_att: [f64; 3],
    kd_att: [f64; 3],
    /// Motor lever arm d = 0.7071·len_arm (the original's literal), m.
    arm_m: f64,
    ct: f64,
    cm: f64,
    /// ct·d, N·m/(rad/s)².
    ct_arm: f64,
    t_rotor_inverse: f64,
    inertia: [f64; 3],
    mass: f64,
    gravity: f64,
    h_ground: f64,
}

impl Plant {
    pub(super) fn new(p: &QuadcopterParams) -> Self {
        let arm_m = 0.7071 * p.len_arm;
        Self {
            kp_att: p.kp_att,
            kd_att: p.kd_att,
            arm_m,
            ct: p.ct,
            cm: p.cm,
            ct_arm: p.ct * arm_m,
            t_rotor_inverse: p.t_rotor_inverse,
            inertia: p.inertia,
            mass: p.mass,
            gravity: p.gravity,
            h_ground: p.h_ground,
        }
    }

    /// Advances the 17-row state `s` (x y z vx vy vz qw qx qy qz p q r w1..w4) by `dt_s` under
    /// the bottom command `cmd` = [yaw rate, roll, pitch, thrust]; `att` are the Euler angles of
    /// `s`'s quaternion. Returns the acceleration (dstates rows 4–6), m/s².
    ///
    /// Divergence (bug #25): gravity is the `gravity` parameter, not a hard-coded 9.81 (the
    /// same value by default). Kept: gravity acts only while z > h_ground, no ground contact,
    /// no motor-speed limit.
    #[inline]
    pub(super) fn step(&self, s: &mut [f64; 17], cmd: &[f64; 4], att: &ZxyEuler, dt_s: f64) -> [f64; 3] {
        let [yaw_rate_d, roll_d, pitch_d, thrust_d] = *cmd;
        let [p, q, r] = [s[10], s[11], s[12]];

        // Attitude PD and mixer → desired motor speeds.
        let mx = self.kp_att[0] * (roll_d - att.roll_rad) - self.kd_att[0] * p;
        let my = self.kp_att[1] * (pitch_d - att.pitch_rad) - self.kd_att[1] * q;
        let mz = self.kd_att[2] * (yaw_rate_d - r);
        let f = thrust_d / self.ct;
        let bx = mx / (self.arm_m * self.ct);
        let by = my / (self.arm_m * self.ct);
        let bz = mz / self.cm;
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

        let [qw, qx, qy, qz] = [s[6], s[7], s[8], s[9]];
        let n2 = qw * qw + qx * qx + qy * qy + qz * qz;
        let inv = 1.0 / n2.sqrt();
        let [hw, hx, hy, hz] = [qw * inv, qx * inv, qy * inv, qz * inv];
        // Third column of R(q̂) = I + 2Q² + 2·q̂w·Q, times F/m.
        let k = thrust / self.mass;
        let g = if s[2] > self.h_ground { self.gravity } else { 0.0 };
        let acc = [
            2.0 * (hx * hz + hw * hy) * k,
            2.0 * (hy * hz - hw * hx) * k,
            (1.0 - 2.0 * (hx * hx + hy * hy)) * k - g,
        ];
        let stab = 2.0 * (1.0 - n2);
        let dq = [
            -0.5 * (p * hx + q * hy + r * hz) + stab * hw,
            0.5 * (p * hw + r * hy - q * hz) + stab * hx,
            0.5 * (q * hw - r * hx + p * hz) + stab * hy,
            0.5 * (r * hw + q * hx - p * hy) + stab * hz,
        ];
        let [ix, iy, iz] = self.inertia;
        let dw_body = [
            (m_x - (q * (iz * r) - r * (iy * q))) / ix,
            (m_y - (r * (ix * p) - p * (iz * r))) / iy,
            (m_z - (p * (iy * q) - q * (ix * p))) / iz,
        ];

        // Explicit Euler of all 17 rows (position with the old velocity).
        for k in 0..3 {
            s[k] += s[3 + k] * dt_s;
            s[3 + k] += acc[k] * dt_s;
            s[10 + k] += dw_body[k] * dt_s;
        }
        for k in 0..4 {
            s[6 + k] += dq[k] * dt_s;
            let wd = if wd2[k] < 0.0 { 0.0 } else { wd2[k].sqrt() };
            s[13 + k] += self.t_rotor_inverse * (wd - w[k]) * dt_s;
        }
        acc
    }
}
