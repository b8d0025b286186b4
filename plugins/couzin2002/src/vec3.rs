//! Small 3-vector helpers.

/// A 3-vector.
pub type V3 = [f64; 3];

/// a + b.
#[inline(always)]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a·s.
#[inline(always)]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a·b, summed x, y, z in that order.
#[inline(always)]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b.
#[inline(always)]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// |a| = √(a·a).
#[inline(always)]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// `a/|a|`, or `a` unchanged when it is zero.
#[inline(always)]
pub fn unit_or_zero(a: V3) -> V3 {
    let n = norm(a);
    if n > 0.0 { scale(a, 1.0 / n) } else { a }
}

/// Rodrigues: `d` rotated by `phi` rad about the unit axis `e`
/// (cos φ·d + (1 − cos φ)(e·d)e + sin φ·e × d), with the deterministic
/// [`coflyers_fastmath::sin_cos`] (NaN for |phi| > 2^20 rad).
#[inline(always)]
pub fn rotate(d: V3, e: V3, phi: f64) -> V3 {
    let (s, c) = coflyers_fastmath::sin_cos(phi);
    let k = (1.0 - c) * dot(e, d);
    let x = cross(e, d);
    [
        c * d[0] + k * e[0] + s * x[0],
        c * d[1] + k * e[1] + s * x[1],
        c * d[2] + k * e[2] + s * x[2],
    ]
}
