//! Attitude conversion: ZXY Euler angles (yaw, roll, pitch) to a unit quaternion.

/// A unit quaternion `[x, y, z, w]` (Foxglove's field order).
pub type Quat = [f64; 4];

/// Quaternion of R = Rz(yaw)·Rx(roll)·Ry(pitch), the original's ZXY attitude convention.
pub fn quat_from_yaw_roll_pitch(yaw: f64, roll: f64, pitch: f64) -> Quat {
    let half = |a: f64| ((a / 2.0).sin(), (a / 2.0).cos());
    let (sz, cz) = half(yaw);
    let (sx, cx) = half(roll);
    let (sy, cy) = half(pitch);
    let qz = [0.0, 0.0, sz, cz];
    let qx = [sx, 0.0, 0.0, cx];
    let qy = [0.0, sy, 0.0, cy];
    mul(mul(qz, qx), qy)
}

/// Hamilton product `a ⊗ b` (rotation `b` first, then `a`).
pub fn mul(a: Quat, b: Quat) -> Quat {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// Rotates `v` by the unit quaternion `q`.
pub fn rotate(q: Quat, v: [f64; 3]) -> [f64; 3] {
    let p = mul(mul(q, [v[0], v[1], v[2], 0.0]), [-q[0], -q[1], -q[2], q[3]]);
    [p[0], p[1], p[2]]
}
