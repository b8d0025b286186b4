//! Sine and cosine together, by Cody–Waite reduction to |r| ≲ π/4 and Taylor polynomials.

use std::f64::consts::FRAC_2_PI;

/// Largest |x| (rad) that [`sin_cos`] reduces accurately; beyond it (and for ±∞, NaN) both
/// results are NaN. 2^20 keeps k = round(x·2/π) below 2^20, so the products k·P1 and k·P2 of
/// the reduction are exact.
pub const SIN_COS_MAX_ABS_RAD: f64 = 1_048_576.0;

/// 1.5·2^52: adding it to |y| < 2^51 rounds y to the nearest integer (ties to even) and leaves
/// that integer, plus 2^51, in the low mantissa bits of the sum; subtracting it again gives
/// the integer exactly as an f64.
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

/// π/2 split in three (Cody–Waite): P1 and P2 have 33 significant bits each, so k·P1 and k·P2
/// are exact for |k| < 2^20; P3 is the rest rounded to 53 bits. P1 + P2 + P3 equals π/2 to
/// about 2^-120 (computed with 300-bit arithmetic).
const P1: f64 = 1.570_796_326_734_125_6; // 0x1.921fb544p+0
const P2: f64 = 6.077_100_506_303_966e-11; // 0x1.0b4611a6p-34
const P3: f64 = 2.022_266_248_795_950_6e-21; // 0x1.3198a2e037073p-69

/// Taylor coefficients of sin r = r + r³·(S3 + r²·(S5 + …)), (−1)^k/(2k+1)! rounded to f64.
/// Truncating after r^17 leaves |r|^19/19! ≤ 8e-20 at |r| = π/4 + 2^-40 (relative ≤ 1.1e-19,
/// far below an ulp).
const S3: f64 = -1.0 / 6.0;
const S5: f64 = 1.0 / 120.0;
const S7: f64 = -1.0 / 5040.0;
const S9: f64 = 1.0 / 362_880.0;
const S11: f64 = -1.0 / 39_916_800.0;
const S13: f64 = 1.0 / 6_227_020_800.0;
const S15: f64 = -1.0 / 1_307_674_368_000.0;
const S17: f64 = 1.0 / 355_687_428_096_000.0;

/// Taylor coefficients of cos r = 1 − r²/2 + r⁴·(C4 + r²·(C6 + …)), (−1)^k/(2k)! rounded to
/// f64 (each quotient of exact integers is one correctly rounded division at compile time).
/// Truncating after r^16 leaves |r|^18/18! ≤ 2e-18 at |r| = π/4 (relative 3e-18).
const C4: f64 = 1.0 / 24.0;
const C6: f64 = -1.0 / 720.0;
const C8: f64 = 1.0 / 40_320.0;
const C10: f64 = -1.0 / 3_628_800.0;
const C12: f64 = 1.0 / 479_001_600.0;
const C14: f64 = -1.0 / 87_178_291_200.0;
const C16: f64 = 1.0 / 20_922_789_888_000.0;

/// Below this |r| the sine is r itself (r²/6 < 2^-56: the correction is under half an ulp);
/// it also keeps the sign of −0.
const SIN_TINY: f64 = 7.450_580_596_923_828e-9; // 2^-27

/// `(sin x, cos x)` for |x| ≤ [`SIN_COS_MAX_ABS_RAD`], within 1 ulp of the correctly rounded
/// values on |x| ≤ π (measured in this crate's tests); NaN for larger |x|, ±∞ and NaN.
///
/// x = k·π/2 + r with k the nearest integer to x·2/π and |r| ≤ π/4 + (a rounding-level
/// excess); sin and cos of r by polynomials; the quadrant k mod 4 swaps and negates them.
/// Only IEEE +, −, ×, rounding and integer bit operations, no branches: a loop over lanes
/// vectorises and gives the same bits as the scalar call.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let shifted = x * FRAC_2_PI + ROUND_SHIFT;
    let k = shifted - ROUND_SHIFT;
    // The low mantissa bits of `shifted` hold 2^51 + k; 2^51 ≡ 0 (mod 4), so the two lowest
    // bits are k mod 4 (also for negative k, by two's complement).
    let quadrant = shifted.to_bits();
    // x − k·P1 is exact (both terms are within a factor 2 of each other, or k = 0), k·P1 and
    // k·P2 are exact products; the reduction error is ~|k|·2^-120 + an ulp of r.
    let r = ((x - k * P1) - k * P2) - k * P3;
    let (s, c) = sin_cos_reduced(r);
    let swap = (quadrant & 1).wrapping_neg();
    let (sb, cb) = (s.to_bits(), c.to_bits());
    // Quadrant 1: (c, −s); 2: (−s, −c); 3: (−c, s).
    let sin_bits = ((sb & !swap) | (cb & swap)) ^ ((quadrant & 2) << 62);
    let cos_bits = ((cb & !swap) | (sb & swap)) ^ ((quadrant.wrapping_add(1) & 2) << 62);
    let ok = x.abs() <= SIN_COS_MAX_ABS_RAD;
    let sin = if ok {
        f64::from_bits(sin_bits)
    } else {
        f64::NAN
    };
    let cos = if ok {
        f64::from_bits(cos_bits)
    } else {
        f64::NAN
    };
    (sin, cos)
}

/// sin r and cos r for |r| ≲ π/4.
#[inline(always)]
fn sin_cos_reduced(r: f64) -> (f64, f64) {
    let z = r * r;
    let ps = S3 + z * (S5 + z * (S7 + z * (S9 + z * (S11 + z * (S13 + z * (S15 + z * S17))))));
    // r + r³·P: the tail is < r/6, so its rounding error is below a third of an ulp of r.
    let s_poly = r + (r * z) * ps;
    let s = if r.abs() < SIN_TINY { r } else { s_poly };
    let pc = C4 + z * (C6 + z * (C8 + z * (C10 + z * (C12 + z * (C14 + z * C16)))));
    // 1 − z/2 rounded to w, plus the exact rounding error (1 − w) − z/2 (Sterbenz: w ≥ 0.69,
    // so 1 − w is exact, and z/2 − (1 − w) is exactly representable), plus the small tail.
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + (z * z) * pc);
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |a − b| in units of the last place of `b` (b's spacing at its magnitude).
    pub(crate) fn ulps(a: f64, b: f64) -> f64 {
        let spacing = if b == 0.0 {
            f64::from_bits(1)
        } else {
            let e = b.abs().to_bits() >> 52;
            if e <= 52 {
                f64::from_bits(1)
            } else {
                f64::from_bits((e - 52) << 52)
            }
        };
        ((a - b) / spacing).abs()
    }

    fn max_err_over(lo: f64, hi: f64, n: usize) -> (f64, f64) {
        let (mut es, mut ec) = (0.0f64, 0.0f64);
        for i in 0..=n {
            let x = lo + (hi - lo) * (i as f64 / n as f64);
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            es = es.max(ulps(s, s0));
            ec = ec.max(ulps(c, c0));
        }
        (es, ec)
    }

    #[test]
    fn within_one_ulp_of_std_on_minus_pi_to_pi() {
        let pi = std::f64::consts::PI;
        let (es, ec) = max_err_over(-pi, pi, 2_000_000);
        println!("sin_cos on [-pi, pi], 2e6 points: sin {es} ulp, cos {ec} ulp");
        assert!(es <= 1.0 && ec <= 1.0, "sin {es} ulp, cos {ec} ulp");
        // Small angles, where sin x ≈ x.
        let (es, ec) = max_err_over(-1e-3, 1e-3, 200_000);
        println!("sin_cos on [-1e-3, 1e-3]: sin {es} ulp, cos {ec} ulp");
        assert!(es <= 1.0 && ec <= 1.0, "sin {es} ulp, cos {ec} ulp");
    }

    #[test]
    fn accurate_on_the_wider_domain() {
        // Noise angles sigma·z reach tens of radians; the reduction is good far beyond that.
        let (es, ec) = max_err_over(-100.0, 100.0, 1_000_000);
        println!("sin_cos on [-100, 100]: sin {es} ulp, cos {ec} ulp");
        assert!(es <= 2.0 && ec <= 2.0, "sin {es} ulp, cos {ec} ulp");
        let (es, ec) = max_err_over(-SIN_COS_MAX_ABS_RAD, SIN_COS_MAX_ABS_RAD, 200_000);
        println!("sin_cos on [-2^20, 2^20]: sin {es} ulp, cos {ec} ulp");
        assert!(es <= 2.0 && ec <= 2.0, "sin {es} ulp, cos {ec} ulp");
    }

    #[test]
    fn special_values() {
        let bits = |(s, c): (f64, f64)| (s.to_bits(), c.to_bits());
        assert_eq!(bits(sin_cos(0.0)), bits((0.0, 1.0)));
        assert_eq!(bits(sin_cos(-0.0)), bits((-0.0, 1.0)));
        let tiny = 1e-300;
        assert_eq!(bits(sin_cos(tiny)), bits((tiny, 1.0)));
        assert_eq!(bits(sin_cos(-tiny)), bits((-tiny, 1.0)));
        let sub = f64::from_bits(3);
        assert_eq!(bits(sin_cos(sub)), bits((sub, 1.0)));
        for x in [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            SIN_COS_MAX_ABS_RAD * 1.0000001,
            -1e300,
        ] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
        let (s, c) = sin_cos(SIN_COS_MAX_ABS_RAD);
        assert!(s.is_finite() && c.is_finite());
        // Exact quadrant values where the correctly rounded result is known.
        let half_pi = std::f64::consts::FRAC_PI_2;
        assert_eq!(sin_cos(half_pi).0, 1.0);
        assert_eq!(sin_cos(-half_pi).0, -1.0);
        assert_eq!(sin_cos(std::f64::consts::PI).1, -1.0);
        let (s, c) = sin_cos(std::f64::consts::PI);
        assert!(ulps(s, std::f64::consts::PI.sin()) <= 1.0 && c == -1.0);
    }
}
