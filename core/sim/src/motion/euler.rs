//! ZXY Euler angles (yaw ψ, roll φ, pitch θ) of a body-to-world quaternion (spec §4.4), a lane
//! group at a time, with `atan2` and `asin` made of plain arithmetic so that they vectorise.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use super::lanes::{Wide, WideMask};

/// Euler angles of a lane group's attitudes plus the yaw's sine and cosine (for the controller's
/// world → heading rotation), radians.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ZxyEuler {
    pub yaw_rad: Wide,
    pub roll_rad: Wide,
    pub pitch_rad: Wide,
    pub sin_yaw: Wide,
    pub cos_yaw: Wide,
}

impl ZxyEuler {
    /// Level attitude, yaw 0.
    pub const LEVEL: Self = Self {
        yaw_rad: Wide::ZERO,
        roll_rad: Wide::ZERO,
        pitch_rad: Wide::ZERO,
        sin_yaw: Wide::ZERO,
        cos_yaw: Wide::ONE,
    };

    /// Angles of the unit quaternion `q = [qw, qx, qy, qz]` (the original normalises before
    /// converting; the integrated quaternion drifts off unit norm by ~1e-6, and the reference
    /// trace needs the division): ψ = atan2(2(qw·qz − qx·qy), 1 − 2(qx² + qz²)),
    /// φ = asin(2(qw·qx + qy·qz)), θ = atan2(2(qw·qy − qx·qz), 1 − 2(qx² + qy²)). The asin
    /// argument is clamped to [−1, 1].
    ///
    /// Each lane's result depends on that lane alone: when every lane is within ~5.7° of level
    /// and of yaw 0, a cheaper path runs (one division for the three ratios and 1/h, short
    /// series), and the general path computes exactly the same for such a lane.
    #[inline(always)]
    pub fn from_unit_quaternion(q: [Wide; 4]) -> Self {
        let [w, x, y, z] = q;
        let yn = 2.0 * (w * z - x * y);
        let yd = 1.0 - 2.0 * (x * x + z * z);
        let s = (2.0 * (w * x + y * z)).clamp(Wide::splat(-1.0), Wide::ONE);
        let pn = 2.0 * (w * y - x * z);
        let pd = 1.0 - 2.0 * (x * x + y * y);
        let h = (yn * yn + yd * yd).sqrt();
        let small = is_small(yn, yd).and(is_small(pn, pd)).and(s.abs().le(Wide::splat(SMALL)));
        // Small lanes: yd, pd, h are all in (0.99, 1], so one reciprocal serves all three.
        let r = 1.0 / (yd * pd * h);
        let fast = Self {
            yaw_rad: odd_series(yn * (r * pd * h), &ATAN_SMALL_C),
            roll_rad: odd_series(s, &ASIN_SMALL_C),
            pitch_rad: odd_series(pn * (r * yd * h), &ATAN_SMALL_C),
            sin_yaw: yn * (r * yd * pd),
            cos_yaw: yd * (r * yd * pd),
        };
        if small.all() {
            return fast;
        }
        let zero = h.eq(Wide::ZERO);
        let inv_h = 1.0 / Wide::select(zero, Wide::ONE, h);
        let pick = |f: Wide, g: Wide| Wide::select(small, f, g);
        Self {
            yaw_rad: pick(fast.yaw_rad, atan2(yn, yd)),
            roll_rad: pick(fast.roll_rad, asin(s)),
            pitch_rad: pick(fast.pitch_rad, atan2(pn, pd)),
            sin_yaw: pick(fast.sin_yaw, Wide::select(zero, Wide::ZERO, yn * inv_h)),
            cos_yaw: pick(fast.cos_yaw, Wide::select(zero, Wide::ONE, yd * inv_h)),
        }
    }
}

/// Bound of the small-angle path: |atan2 argument ratio| or |asin argument| ≤ 0.1.
const SMALL: f64 = 0.1;

/// Lanes with x > 0 and |y| ≤ SMALL·x (|atan2(y, x)| ≤ 5.7°).
#[inline(always)]
fn is_small(y: Wide, x: Wide) -> WideMask {
    x.gt(Wide::ZERO).and(y.abs().le(x * SMALL))
}

/// Coefficients of atan(t) = t + t·z·Σ c_k z^k, z = t², |t| ≤ 0.1001 (Chebyshev fit,
/// < 4e-19 relative).
const ATAN_SMALL_C: [f64; 6] = [
    -0.3333333333333333,
    0.19999999999976942,
    -0.14285714258849633,
    0.11111099656714282,
    -0.09088698897535295,
    0.07495185104045683,
];

/// Coefficients of asin(s) = s + s·z·Σ c_k z^k, z = s², |s| ≤ 0.1001 (Chebyshev fit,
/// < 1e-19 relative).
const ASIN_SMALL_C: [f64; 6] = [
    0.16666666666666666,
    0.07500000000005083,
    0.04464285708370293,
    0.03038196960213237,
    0.02236732833805037,
    0.01777915640736566,
];

/// t + t·z·Σ c_k z^k with z = t² (flushed to 0 below 1e-200 to keep subnormals, ~100×
/// slower, out of the sum; the result is then t itself, as for atan and asin).
#[inline(always)]
fn odd_series(t: Wide, c: &[f64]) -> Wide {
    let z = t * t;
    let z = Wide::select(z.lt(Wide::splat(1e-200)), Wide::ZERO, z);
    let mut p = Wide::splat(c[c.len() - 1]);
    for &ck in c[..c.len() - 1].iter().rev() {
        p = p * z + ck;
    }
    t + t * (z * p)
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
fn atan_reduced(x: Wide) -> Wide {
    odd_series(x, &ATAN_C)
}

/// `y.atan2(x)` per lane, within a few ulp of libm, with one division and no branch.
/// Zero and signed-zero inputs give libm's results; NaN gives NaN, and so do two infinities.
#[inline(always)]
pub fn atan2(y: Wide, x: Wide) -> Wide {
    let (ay, ax) = (y.abs(), x.abs());
    // First-quadrant angle of (ax, ay): reduce ay/ax to |t| ≤ tan(π/8) with one division.
    let small = ay.le(ax * TAN_PI_8);
    let mid = ay.le(ax * TAN_3PI_8).and(small.not());
    let num = Wide::select(small, ay, Wide::select(mid, ay - ax, -ax));
    let den = Wide::select(small, ax, Wide::select(mid, ay + ax, ay));
    let off = Wide::select(small, Wide::ZERO, Wide::select(mid, Wide::splat(FRAC_PI_4), Wide::splat(FRAC_PI_2)));
    let both_zero = ay.eq(Wide::ZERO).and(ax.eq(Wide::ZERO));
    let t = num / Wide::select(both_zero, Wide::ONE, den);
    let r = off + atan_reduced(t);
    // Second quadrant when x < 0 (or x = −0), then the sign of y.
    let r = Wide::select(x.sign_negative(), PI - r, r);
    r.copysign(y)
}

/// `s.asin()` per lane for s in [−1, 1], as atan2(s, √((1 − s)(1 + s))).
#[inline(always)]
pub fn asin(s: Wide) -> Wide {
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
    use crate::motion::lanes::LANES;

    /// Max |ours − libm| / max(|libm|, 1e-300) over `xs`, in units of 2^−52.
    fn worst_ulps(ours: impl Fn(Wide) -> Wide, libm: impl Fn(f64) -> f64, xs: &[f64]) -> f64 {
        let mut worst = 0.0f64;
        for c in xs.chunks(LANES) {
            let mut v = Wide::ZERO;
            v.0[..c.len()].copy_from_slice(c);
            let r = ours(v);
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
            let w = worst_ulps(|y| atan2(y, Wide::splat(d)), |y| y.atan2(d), &xs);
            assert!(w <= 4.0, "atan2(y, {d}): {w} ulp");
            let w = worst_ulps(|x| atan2(Wide::splat(d), x), |x| d.atan2(x), &xs);
            assert!(w <= 4.0, "atan2({d}, x): {w} ulp");
        }
        // Zeros and signed zeros as libm.
        for (y, x) in [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (0.0, -1.0), (-0.0, -1.0)]
        {
            let r = atan2(Wide::splat(y), Wide::splat(x)).0[0];
            let e = f64::atan2(y, x);
            assert!(r == e && r.is_sign_negative() == e.is_sign_negative(), "({y}, {x})");
        }
        assert!(atan2(Wide::splat(f64::NAN), Wide::ONE).0[0].is_nan());
        assert!(atan2(Wide::ONE, Wide::splat(f64::NAN)).0[0].is_nan());
    }

    #[test]
    fn asin_matches_libm() {
        let xs: Vec<f64> = (-1000..=1000).map(|k| k as f64 / 1000.0).chain([1e-12, -1e-300]).collect();
        let w = worst_ulps(asin, f64::asin, &xs);
        assert!(w <= 4.0, "asin: {w} ulp");
    }

    #[test]
    fn small_series_match_libm() {
        let ts: Vec<f64> = (-1001..=1001).map(|k| k as f64 * 1e-4).chain([1e-30, -1e-210]).collect();
        let w = worst_ulps(|t| odd_series(t, &ATAN_SMALL_C), f64::atan, &ts);
        assert!(w <= 2.0, "atan series: {w} ulp");
        let w = worst_ulps(|t| odd_series(t, &ASIN_SMALL_C), f64::asin, &ts);
        assert!(w <= 2.0, "asin series: {w} ulp");
    }

    fn unit(q: [f64; 4]) -> [f64; 4] {
        let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        q.map(|c| c / n)
    }

    /// The angles of `qs[l]` in lane l (lanes past `qs.len()` repeat the last).
    fn group(qs: &[[f64; 4]]) -> ZxyEuler {
        let lane = |l: usize| qs[l.min(qs.len() - 1)];
        ZxyEuler::from_unit_quaternion(std::array::from_fn(|k| Wide(std::array::from_fn(|l| lane(l)[k]))))
    }

    /// libm's [yaw, roll, pitch] by the spec's formulas.
    fn libm_angles(q: [f64; 4]) -> [f64; 3] {
        let [w, x, y, z] = q;
        [
            (2.0 * (w * z - x * y)).atan2(1.0 - 2.0 * (x * x + z * z)),
            (2.0 * (w * x + y * z)).asin(),
            (2.0 * (w * y - x * z)).atan2(1.0 - 2.0 * (x * x + y * y)),
        ]
    }

    #[test]
    fn euler_matches_libm_on_both_paths() {
        let qs = [
            unit([1.0, 0.01, -0.02, 0.03]),
            unit([1.0, -0.04, 0.0, 1e-9]),
            unit([0.8, 0.3, 0.4, -0.2]),
            unit([0.1, -0.7, 0.2, 0.6]),
            unit([-0.3, 0.1, 0.1, 0.9]),
        ];
        // The first two are small: a group of them takes the fast path, all five the general one.
        for (e, count) in [(group(&qs[..2]), 2), (group(&qs), 5)] {
            for (l, q) in qs.iter().enumerate().take(count) {
                let a = libm_angles(*q);
                let ours = [e.yaw_rad.0[l], e.roll_rad.0[l], e.pitch_rad.0[l]];
                for k in 0..3 {
                    assert!((ours[k] - a[k]).abs() <= 4.0 * f64::EPSILON * a[k].abs().max(1e-3), "{l} {k}");
                }
                assert!((e.sin_yaw.0[l] - a[0].sin()).abs() < 1e-15);
                assert!((e.cos_yaw.0[l] - a[0].cos()).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn lanes_do_not_affect_each_other() {
        // A small-angle attitude gives the same bits whether its group takes the fast path
        // (all lanes small) or the general one (another lane tilted).
        let small = unit([1.0, 0.01, -0.02, 0.03]);
        let big = unit([0.8, 0.3, 0.4, -0.2]);
        let fast = group(&[small]);
        let mixed = group(&[small, big]);
        let alone = group(&[big]);
        let fields: [fn(&ZxyEuler) -> Wide; 5] =
            [|e| e.yaw_rad, |e| e.roll_rad, |e| e.pitch_rad, |e| e.sin_yaw, |e| e.cos_yaw];
        for f in fields {
            assert_eq!(f(&fast).0[0].to_bits(), f(&mixed).0[0].to_bits());
            assert_eq!(f(&alone).0[0].to_bits(), f(&mixed).0[1].to_bits());
        }
    }

    #[test]
    fn euler_of_known_rotations() {
        let one = |q: [f64; 4]| group(&[q]);
        // Pure yaw ψ: q = (cos ψ/2, 0, 0, sin ψ/2).
        for psi in [-3.0f64, -1.0, 0.05, 0.3, 2.5] {
            let e = one([(psi / 2.0).cos(), 0.0, 0.0, (psi / 2.0).sin()]);
            assert!((e.yaw_rad.0[0] - psi).abs() < 1e-15 && e.roll_rad.0[0].abs() < 1e-15);
            assert!((e.sin_yaw.0[0] - psi.sin()).abs() < 1e-15);
            assert!((e.cos_yaw.0[0] - psi.cos()).abs() < 1e-15);
        }
        // Pure roll about x and pure pitch about y.
        let e = one([0.1f64.cos(), 0.1f64.sin(), 0.0, 0.0]);
        assert!((e.roll_rad.0[0] - 0.2).abs() < 1e-15 && e.pitch_rad.0[0].abs() < 1e-15);
        let e = one([0.015f64.cos(), 0.0, 0.015f64.sin(), 0.0]);
        assert!((e.pitch_rad.0[0] - 0.03).abs() < 1e-16 && e.roll_rad.0[0].abs() < 1e-16);
        assert_eq!(one([1.0, 0.0, 0.0, 0.0]), ZxyEuler::LEVEL);
    }

    #[test]
    fn wrap() {
        assert_eq!(wrap_pi(1.0), 1.0);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-15);
    }
}
