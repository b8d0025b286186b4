//! Attitude conversion: ZXY Euler angles (yaw, roll, pitch) to a unit quaternion, with
//! nalgebra's `UnitQuaternion`.

use nalgebra::{UnitQuaternion, Vector3};

/// A unit quaternion `[x, y, z, w]` (Foxglove's field order).
pub type Quat = [f64; 4];

/// Quaternion of R = Rz(yaw)·Rx(roll)·Ry(pitch), the original's ZXY attitude convention.
pub fn quat_from_yaw_roll_pitch(yaw: f64, roll: f64, pitch: f64) -> Quat {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
    let c = q.coords;
    [c[0], c[1], c[2], c[3]]
}

/// Rotates `v` by the unit quaternion `q` (`[x, y, z, w]`, renormalised).
pub fn rotate(q: Quat, v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    let r = q * Vector3::from(v);
    [r[0], r[1], r[2]]
}
