//! ZXY Euler angles (yaw ψ, roll φ, pitch θ) of a body-to-world quaternion (spec §4.4), with
//! `atan2` and `asin` made of plain arithmetic: the same bits on every platform, and a short
//! branch-free form for near-level attitudes that vectorises over a lane group.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use super::lanes::Wide;

/// Euler angles of one attitude plus the yaw's sine and cosine (for the controller's
/// world → heading rotation), radians.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ZxyEuler {
    pub yaw_rad: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub sin_yaw: f64,
    pub cos_yaw: f64,
}

/// The Euler angles of a lane group.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZxyEulerLanes {
    pub yaw_rad: Wide,
    pub roll_rad: Wide,
    pub pitch_rad: Wide,
    pub sin_yaw: Wide,
    pub cos_yaw: Wide,
}

impl ZxyEulerLanes {
    /// Level attitudes, yaw 0.
    pub const LEVEL: Self = Self {
        yaw_rad: Wide::ZERO,
        roll_rad: Wide::ZERO,
        pitch_rad: Wide::ZERO,
        sin_yaw: Wide::ZERO,
        cos_yaw: Wide::ONE,
    };

    /// Stores lane `l`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, e: &ZxyEuler) {
        self.yaw_rad.0[l] = e.yaw_rad;
        self.roll_rad.0[l] = e.roll_rad;
        self.pitch_rad.0[l] = e.pitch_rad;
        self.sin_yaw.0[l] = e.sin_yaw;
        self.cos_yaw.0[l] = e.cos_yaw;
    }
}

/// The terms of the conversion: ψ = atan2(yn, yd), φ = asin(s), θ = atan2(pn, pd).
#[derive(Clone, Copy, Debug)]
struct Terms {
    yn: f64,
    yd: f64,
    s: f64,
    pn: f64,
    pd: f64,
}

impl Terms {
    /// For the unit quaternion q = [qw, qx, qy, qz]: yn = 2(qw·qz − qx·qy),
    /// yd = 1 − 2(qx² + qz²), s = 2(qw·qx + qy·qz) clamped to [−1, 1], pn = 2(qw·qy − qx·qz),
    /// pd = 1 − 2(qx² + qy²).
    #[inline(always)]
    fn new(q: [f64; 4]) -> Self {
        let [w, x, y, z] = q;
        let s = 2.0 * (w * x + y * z);
        Self {
            yn: 2.0 * (w * z - x * y),
            yd: 1.0 - 2.0 * (x * x + z * z),
            s: if s > -1.0 {
                if s < 1.0 { s } else { 1.0 }
            } else {
                -1.0
            },
            pn: 2.0 * (w * y - x * z),
            pd: 1.0 - 2.0 * (x * x + y * y),
        }
    }
}

/// Bound of the near-level form: |yn/yd|, |pn/pd|, |s| ≤ 0.1 (angles ≤ 5.7°).
const SMALL: f64 = 0.1;

impl ZxyEuler {
    /// Angles of the unit quaternion `q = [qw, qx, qy, qz]` (the caller normalises, as the
    /// original does; see [`Terms::new`] for the formulas).
    #[inline]
    pub fn from_unit_quaternion(q: [f64; 4]) -> Self {
        match Self::near_level(q) {
            Some(e) => e,
            None => Self::general(q),
        }
    }

    /// The near-level form: `None` unless every angle is within [`SMALL`] (ratio); no branch
    /// on the computed values, one division for all ratios. For the lanes it accepts, this is
    /// exactly what [`ZxyEuler::from_unit_quaternion`] returns.
    #[inline(always)]
    pub fn near_level(q: [f64; 4]) -> Option<Self> {
        let t = Terms::new(q);
        let h = (t.yn * t.yn + t.yd * t.yd).sqrt();
        let small = t.yd > 0.0
            && t.yn.abs() <= SMALL * t.yd
            && t.pd > 0.0
            && t.pn.abs() <= SMALL * t.pd
            && t.s.abs() <= SMALL;
        // There yd, pd, h are all in (0.99, 1], so one reciprocal serves all three.
        let r = 1.0 / (t.yd * t.pd * h);
        let inv_h = r * t.yd * t.pd;
        let e = Self {
            yaw_rad: odd_series(t.yn * (r * t.pd * h), &ATAN_SMALL_C),
            roll_rad: odd_series(t.s, &ASIN_SMALL_C),
            pitch_rad: odd_series(t.pn * (r * t.yd * h), &ATAN_SMALL_C),
            sin_yaw: t.yn * inv_h,
            cos_yaw: t.yd * inv_h,
        };
        small.then_some(e)
    }

    /// The form for any attitude.
    fn general(q: [f64; 4]) -> Self {
        let t = Terms::new(q);
        let h = (t.yn * t.yn + t.yd * t.yd).sqrt();
        let (sin_yaw, cos_yaw) = if h == 0.0 {
            (0.0, 1.0)
        } else {
            (t.yn / h, t.yd / h)
        };
        Self {
            yaw_rad: atan2(t.yn, t.yd),
            roll_rad: asin(t.s),
            pitch_rad: atan2(t.pn, t.pd),
            sin_yaw,
            cos_yaw,
        }
    }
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
fn odd_series(t: f64, c: &[f64]) -> f64 {
    let z = t * t;
    let z = if z < 1e-200 { 0.0 } else { z };
    let mut p = c[c.len() - 1];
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
fn atan_reduced(x: f64) -> f64 {
    odd_series(x, &ATAN_C)
}

/// `y.atan2(x)` within a few ulp of libm, by arithmetic only (one division). Zero and
/// signed-zero inputs give libm's results; NaN gives NaN, and so do two infinities.
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ay, ax) = (y.abs(), x.abs());
    // First-quadrant angle of (ax, ay): reduce ay/ax to |t| ≤ tan(π/8).
    let (num, den, off) = if ay <= ax * TAN_PI_8 {
        (ay, ax, 0.0)
    } else if ay <= ax * TAN_3PI_8 {
        (ay - ax, ay + ax, FRAC_PI_4)
    } else {
        (-ax, ay, FRAC_PI_2)
    };
    let t = if ay == 0.0 && ax == 0.0 {
        0.0
    } else {
        num / den
    };
    let r = off + atan_reduced(t);
    // Second quadrant when x < 0 (or x = −0), then the sign of y.
    let r = if x.is_sign_negative() { PI - r } else { r };
    r.copysign(y)
}

/// `s.asin()` for s in [−1, 1], as atan2(s, √((1 − s)(1 + s))).
pub fn asin(s: f64) -> f64 {
    atan2(s, ((1.0 - s) * (1.0 + s)).sqrt())
}

/// Wraps an angle to [−π, π] (unchanged when already inside), radians. Branch-free and
/// without `round` (a library call on baseline x86-64), so it vectorises; exact for
/// |a| < 2³¹·2π.
#[inline(always)]
pub fn wrap_pi(a: f64) -> f64 {
    let turns = ((a * (1.0 / TAU)) + 0.5f64.copysign(a)) as i32 as f64;
    if a.abs() <= PI { a } else { a - TAU * turns }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Max |ours − libm| / max(|libm|, 1e-300) over `xs`, in units of 2^−52.
    fn worst_ulps(ours: impl Fn(f64) -> f64, libm: impl Fn(f64) -> f64, xs: &[f64]) -> f64 {
        let mut worst = 0.0f64;
        for &x in xs {
            let (r, e) = (ours(x), libm(x));
            let err = (r - e).abs() / e.abs().max(1e-300) / f64::EPSILON;
            assert!(err.is_finite(), "x = {x}: {r} vs {e}");
            worst = worst.max(err);
        }
        worst
    }

    fn grid() -> Vec<f64> {
        let mut xs = vec![
            0.0,
            1e-300,
            1e-20,
            1e-9,
            TAN_PI_8,
            f64::from_bits(TAN_PI_8.to_bits() - 1),
            f64::from_bits(TAN_PI_8.to_bits() + 1),
        ];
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
            let w = worst_ulps(|y| atan2(y, d), |y| y.atan2(d), &xs);
            assert!(w <= 4.0, "atan2(y, {d}): {w} ulp");
            let w = worst_ulps(|x| atan2(d, x), |x| d.atan2(x), &xs);
            assert!(w <= 4.0, "atan2({d}, x): {w} ulp");
        }
        // Zeros and signed zeros as libm.
        for (y, x) in [
            (0.0, 0.0),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
        ] {
            let (r, e) = (atan2(y, x), f64::atan2(y, x));
            assert!(
                r == e && r.is_sign_negative() == e.is_sign_negative(),
                "({y}, {x})"
            );
        }
        assert!(atan2(f64::NAN, 1.0).is_nan() && atan2(1.0, f64::NAN).is_nan());
    }

    #[test]
    fn asin_matches_libm() {
        let xs: Vec<f64> = (-1000..=1000)
            .map(|k| k as f64 / 1000.0)
            .chain([1e-12, -1e-300])
            .collect();
        let w = worst_ulps(asin, f64::asin, &xs);
        assert!(w <= 4.0, "asin: {w} ulp");
    }

    #[test]
    fn small_series_match_libm() {
        let ts: Vec<f64> = (-1001..=1001)
            .map(|k| k as f64 * 1e-4)
            .chain([1e-30, -1e-210])
            .collect();
        let w = worst_ulps(|t| odd_series(t, &ATAN_SMALL_C), f64::atan, &ts);
        assert!(w <= 2.0, "atan series: {w} ulp");
        let w = worst_ulps(|t| odd_series(t, &ASIN_SMALL_C), f64::asin, &ts);
        assert!(w <= 2.0, "asin series: {w} ulp");
    }

    fn unit(q: [f64; 4]) -> [f64; 4] {
        let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        q.map(|c| c / n)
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
    fn euler_matches_libm_on_both_forms() {
        let qs = [
            (unit([1.0, 0.01, -0.02, 0.03]), true),
            (unit([1.0, -0.04, 0.0, 1e-9]), true),
            (unit([0.8, 0.3, 0.4, -0.2]), false),
            (unit([0.1, -0.7, 0.2, 0.6]), false),
            (unit([-0.3, 0.1, 0.1, 0.9]), false),
        ];
        for (q, small) in qs {
            assert_eq!(ZxyEuler::near_level(q).is_some(), small);
            let e = ZxyEuler::from_unit_quaternion(q);
            let a = libm_angles(q);
            let ours = [e.yaw_rad, e.roll_rad, e.pitch_rad];
            for k in 0..3 {
                assert!(
                    (ours[k] - a[k]).abs() <= 4.0 * f64::EPSILON * a[k].abs().max(1e-3),
                    "{q:?} {k}"
                );
            }
            assert!(
                (e.sin_yaw - a[0].sin()).abs() < 1e-15 && (e.cos_yaw - a[0].cos()).abs() < 1e-15
            );
        }
    }

    #[test]
    fn euler_of_known_rotations() {
        let one = ZxyEuler::from_unit_quaternion;
        // Pure yaw ψ: q = (cos ψ/2, 0, 0, sin ψ/2).
        for psi in [-3.0f64, -1.0, 0.05, 0.3, 2.5] {
            let e = one([(psi / 2.0).cos(), 0.0, 0.0, (psi / 2.0).sin()]);
            assert!((e.yaw_rad - psi).abs() < 1e-15 && e.roll_rad.abs() < 1e-15);
            assert!((e.sin_yaw - psi.sin()).abs() < 1e-15 && (e.cos_yaw - psi.cos()).abs() < 1e-15);
        }
        // Pure roll about x and pure pitch about y.
        let e = one([0.1f64.cos(), 0.1f64.sin(), 0.0, 0.0]);
        assert!((e.roll_rad - 0.2).abs() < 1e-15 && e.pitch_rad.abs() < 1e-15);
        let e = one([0.015f64.cos(), 0.0, 0.015f64.sin(), 0.0]);
        assert!((e.pitch_rad - 0.03).abs() < 1e-16 && e.roll_rad.abs() < 1e-16);
        let level = one([1.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            level,
            ZxyEuler {
                cos_yaw: 1.0,
                ..ZxyEuler::default()
            }
        );
    }

    #[test]
    fn wrap() {
        assert_eq!(wrap_pi(1.0), 1.0);
        assert_eq!(wrap_pi(-PI), -PI);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-15);
        assert!((wrap_pi(100.0) - (100.0 - 16.0 * TAU)).abs() < 1e-13);
        assert!(wrap_pi(f64::NAN).is_nan());
    }
}
