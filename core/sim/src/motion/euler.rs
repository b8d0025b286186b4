//! ZXY Euler angles (yaw ψ, roll φ, pitch θ) of a body-to-world quaternion (spec §4.4), four
//! agents at a time, with an `atan2` made of plain arithmetic so that it vectorises.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use super::lanes::F4;

/// Euler angles of four attitudes plus the yaw's sine and cosine (for the controller's
/// world → heading rotation), radians.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ZxyEuler4 {
    pub yaw_rad: F4,
    pub roll_rad: F4,
    pub pitch_rad: F4,
    pub sin_yaw: F4,
    pub cos_yaw: F4,
}

impl ZxyEuler4 {
    /// Level attitude, yaw 0.
    pub const LEVEL: Self = Self {
        yaw_rad: F4::ZERO,
        roll_rad: F4::ZERO,
        pitch_rad: F4::ZERO,
        sin_yaw: F4::ZERO,
        cos_yaw: F4::ONE,
    };

    /// Angles of the unit quaternion `q = [qw, qx, qy, qz]` (the original normalises before
    /// converting; the integrated quaternion drifts off unit norm by ~1e-6, and the reference
    /// trace needs the division): ψ = atan2(2(qw·qz − qx·qy), 1 − 2(qx² + qz²)),
    /// φ = asin(2(qw·qx + qy·qz)), θ = atan2(2(qw·qy − qx·qz), 1 − 2(qx² + qy²)). The asin
    /// argument is clamped to [−1, 1].
    #[inline(always)]
    pub fn from_unit_quaternion(q: [F4; 4]) -> Self {
        let [w, x, y, z] = q;
        let yn = 2.0 * (w * z - x * y);
        let yd = 1.0 - 2.0 * (x * x + z * z);
        let s = (2.0 * (w * x + y * z)).clamp(F4::splat(-1.0), F4::ONE);
        let pn = 2.0 * (w * y - x * z);
        let pd = 1.0 - 2.0 * (x * x + y * y);
        let h = (yn * yn + yd * yd).sqrt();
        let zero = h.eq(F4::ZERO);
        let inv_h = 1.0 / F4::select(zero, F4::ONE, h);
        Self {
            yaw_rad: atan2(yn, yd),
            roll_rad: asin(s),
            pitch_rad: atan2(pn, pd),
            sin_yaw: F4::select(zero, F4::ZERO, yn * inv_h),
            cos_yaw: F4::select(zero, F4::ONE, yd * inv_h),
        }
    }
}

/// Coefficients c0..c10 of atan(x) = x + x·z·Σ c_k z^k, z = x², |x| ≤ 0.42: a Chebyshev fit
/// (max error 4e-17 in the sum, so < 1e-17 relative in atan).
const ATAN_C: [f64; 11] = [
    -0.3333333333333333,
    0.19999999999994186,
    -0.14285714284392143,
    0.11111110993508115,
    -0.09090903707302482,
    0.07692163253238672,
    -0.0666423465062631,
    0.05855778830331415,
    -0.050732239862383594,
    0.03888347327373704,
    -0.018756495398877842,
];

/// tan(π/8) and tan(3π/8): the reduction thresholds.
const TAN_PI_8: f64 = 0.41421356237309503;
const TAN_3PI_8: f64 = 2.414213562373095;

/// atan(x) for |x| ≤ 0.42.
#[inline(always)]
fn atan_reduced(x: F4) -> F4 {
    let z = x * x;
    let mut p = F4::splat(ATAN_C[10]);
    for &c in ATAN_C[..10].iter().rev() {
        p = p * z + c;
    }
    x + x * (z * p)
}

/// `y.atan2(x)` per lane, within a few ulp of libm, with one division and no branch.
/// Zero and signed-zero inputs give libm's results; infinite inputs give NaN.
#[inline(always)]
pub fn atan2(y: F4, x: F4) -> F4 {
    let (ay, ax) = (y.abs(), x.abs());
    // First-quadrant angle of (ax, ay): reduce ay/ax to |t| ≤ tan(π/8) with one division.
    let small = ay.le(ax * TAN_PI_8);
    let mid = ay.le(ax * TAN_3PI_8).and(small.not());
    let num = F4::select(small, ay, F4::select(mid, ay - ax, -ax));
    let den = F4::select(small, ax, F4::select(mid, ay + ax, ay));
    let off = F4::select(small, F4::ZERO, F4::select(mid, F4::splat(FRAC_PI_4), F4::splat(FRAC_PI_2)));
    let both_zero = ay.eq(F4::ZERO).and(ax.eq(F4::ZERO));
    let t = num / F4::select(both_zero, F4::ONE, den);
    let r = off + atan_reduced(t);
    // Second quadrant when x < 0 (or x = −0), then the sign of y.
    let r = F4::select(x.sign_negative(), PI - r, r);
    r.copysign(y)
}

/// `s.asin()` per lane for s in [−1, 1], as atan2(s, √((1 − s)(1 + s))).
#[inline(always)]
pub fn asin(s: F4) -> F4 {
    atan2(s, ((1.0 - s) * (1.0 + s)).sqrt())
}

/// Wraps an angle to [−π, π] (unchanged when already inside), radians.
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    if (-PI..=PI).contains(&a) { a } else { a - TAU * (a / TAU).round() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Max |ours − libm| / max(|libm|, 1e-300) over the grid, in units of 2^−52.
    fn worst_ulps(ours: impl Fn(F4) -> F4, libm: impl Fn(f64) -> f64, xs: &[f64]) -> f64 {
        let mut worst = 0.0f64;
        for c in xs.chunks(4) {
            let mut v = [0.0; 4];
            v[..c.len()].copy_from_slice(c);
            let r = ours(F4(v));
            for (k, &x) in c.iter().enumerate() {
                let e = libm(x);
                let err = (r.0[k] - e).abs() / e.abs().max(1e-300) / f64::EPSILON;
                assert!(err.is_finite(), "x = {x}: {} vs {e}", r.0[k]);
                worst = worst.max(err);
            }
        }
        worst
    }

    fn grid() -> Vec<f64> {
        let mut xs = vec![0.0, 1e-300, 1e-20, 1e-9, 0.4142135623730950, 0.41421356237309515];
        let mut x = 1e-6f64;
        while x < 1e6 {
            xs.extend([x, -x, x * 1.000_000_1, TAN_3PI_8 * (1.0 + 1e-16 * x)]);
            x *= 1.013;
        }
        xs
    }

    #[test]
    fn atan2_matches_libm() {
        let xs = grid();
        for d in [1.0, -1.0, 0.3, -7.0] {
            let w = worst_ulps(|y| atan2(y, F4::splat(d)), |y| y.atan2(d), &xs);
            assert!(w <= 4.0, "atan2(y, {d}): {w} ulp");
            let w = worst_ulps(|x| atan2(F4::splat(d), x), |x| d.atan2(x), &xs);
            assert!(w <= 4.0, "atan2({d}, x): {w} ulp");
        }
        // Zeros and signed zeros as libm.
        for (y, x) in [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (0.0, -1.0), (-0.0, -1.0)]
        {
            let r = atan2(F4::splat(y), F4::splat(x)).0[0];
            let e = f64::atan2(y, x);
            assert!(r == e && r.is_sign_negative() == e.is_sign_negative(), "({y}, {x})");
        }
        assert!(atan2(F4::splat(f64::NAN), F4::ONE).0[0].is_nan());
        assert!(atan2(F4::ONE, F4::splat(f64::NAN)).0[0].is_nan());
    }

    #[test]
    fn asin_matches_libm() {
        let xs: Vec<f64> = (-1000..=1000).map(|k| k as f64 / 1000.0).chain([1e-12, -1e-300]).collect();
        let w = worst_ulps(asin, f64::asin, &xs);
        assert!(w <= 4.0, "asin: {w} ulp");
    }

    #[test]
    fn euler_of_known_rotations() {
        let one = |q: [f64; 4]| ZxyEuler4::from_unit_quaternion(q.map(F4::splat));
        // Pure yaw ψ: q = (cos ψ/2, 0, 0, sin ψ/2).
        for psi in [-3.0f64, -1.0, 0.3, 2.5] {
            let e = one([(psi / 2.0).cos(), 0.0, 0.0, (psi / 2.0).sin()]);
            assert!((e.yaw_rad.0[0] - psi).abs() < 1e-15 && e.roll_rad.0[0].abs() < 1e-15);
            assert!((e.sin_yaw.0[0] - psi.sin()).abs() < 1e-15);
            assert!((e.cos_yaw.0[0] - psi.cos()).abs() < 1e-15);
        }
        // Pure roll about x and pure pitch about y.
        let e = one([0.1f64.cos(), 0.1f64.sin(), 0.0, 0.0]);
        assert!((e.roll_rad.0[0] - 0.2).abs() < 1e-15 && e.pitch_rad.0[0].abs() < 1e-15);
        let e = one([0.15f64.cos(), 0.0, 0.15f64.sin(), 0.0]);
        assert!((e.pitch_rad.0[0] - 0.3).abs() < 1e-15 && e.roll_rad.0[0].abs() < 1e-15);
        assert_eq!(one([1.0, 0.0, 0.0, 0.0]), ZxyEuler4::LEVEL);
    }

    #[test]
    fn wrap() {
        assert_eq!(wrap_pi(1.0), 1.0);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-15);
    }
}
