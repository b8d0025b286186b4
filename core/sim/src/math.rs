//! Small fixed-size vector helpers on `[f64; 3]`.
//!
//! **Where the workspace uses nalgebra and where not.** The simulator's and the plugins' vector
//! math (this module, the motion models, the metrics, the plugins' `[f64; 3]` helpers such as
//! couzin2002's `vec3`) is hand-written rather than nalgebra so that the order of every
//! floating-point operation is explicit and fixed: the reference comparisons with the original
//! (to 1e-12 on a unit call, 1e-9 over 200 motion steps, the Vicsek run over 400 s) and the
//! bit-identical vector and scalar kernel copies depend on it. Where no result is compared bit
//! for bit with the original, nalgebra is used as the field expects: the CMA-ES
//! eigen-decomposition and the attitude quaternions of the run outputs (coflyers-lab).

pub type V3 = [f64; 3];

#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`; zero stays zero.
#[inline]
pub fn normalize(a: V3) -> V3 {
    let n = norm(a);
    if n > 0.0 { scale(a, 1.0 / n) } else { a }
}

/// Rotation matrix about x by `t` radians.
pub fn rot_x(t: f64) -> [V3; 3] {
    let (s, c) = t.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Rotation matrix about y by `t` radians.
pub fn rot_y(t: f64) -> [V3; 3] {
    let (s, c) = t.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Rotation matrix about z by `t` radians.
pub fn rot_z(t: f64) -> [V3; 3] {
    let (s, c) = t.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Matrix product `a · b`.
pub fn mat_mul(a: &[V3; 3], b: &[V3; 3]) -> [V3; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// Matrix–vector product `m · v`.
#[inline]
pub fn mat_vec(m: &[V3; 3], v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// The map-model rotation of the original: R = Ry(t2)·Rx(t1)·Rz(t3), angles in radians.
pub fn map_rotation(rot_rad: V3) -> [V3; 3] {
    mat_mul(
        &mat_mul(&rot_y(rot_rad[1]), &rot_x(rot_rad[0])),
        &rot_z(rot_rad[2]),
    )
}
