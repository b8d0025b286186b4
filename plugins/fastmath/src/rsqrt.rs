//! 1/√x by an integer bit trick and Newton steps.

/// Start value constant: for normal x > 0, f64::from_bits(MAGIC − (x.to_bits() >> 1)) is
/// within 3.5 % of 1/√x. Halving the bit pattern halves the biased exponent (≈ log2 of x),
/// subtracting from the constant negates it; the constant's mantissa part balances the
/// linear interpolation error over a binade (the well-known 64-bit "fast inverse square root"
/// constant).
const MAGIC: u64 = 0x5FE6_EB50_C7B5_37A9;

/// Newton steps y ← y·(1.5 − ½x·y²): the relative error e goes to about 1.5·e², so 3.5 %
/// becomes 1.8e-3, 4.6e-6, 3.2e-11 and then ~1e-21, below the rounding (four steps).
const NEWTON_STEPS: usize = 4;

/// 2^54 and 2^27: a subnormal x is scaled up by 2^54 into the normal range before the
/// start value (whose bit trick needs a normal exponent) and the result scaled by 2^27
/// (1/√(x·2^54) · 2^27 = 1/√x); both scalings are exact.
const SUBNORMAL_UP: f64 = 18_014_398_509_481_984.0;
const SUBNORMAL_RESULT: f64 = 134_217_728.0;

/// The core of [`rsqrt`] without its special-value selects, for hot loops whose inputs are known to be in
/// [`RSQRT_NORMAL_MIN`], [`f64::MAX`]: there it gives exactly the bits of [`rsqrt`] (the same
/// start value and Newton steps). For other inputs the result is unspecified but the same on
/// every CPU and code path (finite, infinite or NaN, never undefined behaviour), so a caller
/// masks those lanes out.
#[inline]
pub fn rsqrt_normal(x: f64) -> f64 {
    let half_x = 0.5 * x; // exact for x ≥ 2^-1021
    let mut y = f64::from_bits(MAGIC.wrapping_sub(x.to_bits() >> 1));
    for _ in 0..NEWTON_STEPS - 1 {
        y *= 1.5 - half_x * y * y;
    }
    // The last step as y + y·(½ − ½x·y²): the correction is ~1e-11·y, so the roundings of
    // ½x·y² (≈ ½) cost only ~2^-54 relative and the final sum rounds once (measured: 1.3·2^-52
    // relative worst case instead of 1.9·2^-52 for the plain form).
    y + y * (0.5 - (half_x * y) * y)
}

/// Domain of [`rsqrt_mid`]: [2^-120, 2^120] (an f32 holds these as normal numbers with room
/// for the rounding).
pub const RSQRT_MID_MIN: f64 = 7.523_163_845_262_64e-37;
/// Upper end of [`rsqrt_mid`]'s domain, 2^120.
pub const RSQRT_MID_MAX: f64 = 1.329_227_995_784_916e36;

/// 1/√x for x in [[`RSQRT_MID_MIN`], [`RSQRT_MID_MAX`]], as accurate as [`rsqrt`] and
/// cheaper where f32 square root and division are fast: the start value is the f32
/// computation 1/√(x as f32) (IEEE-rounded conversion, square root and division, the same
/// bits on every CPU), within about 2^-23 of 1/√x; two Newton steps in f64 (the second in
/// the accurate form of [`rsqrt_normal`]) take the error to 1.5·(2^-23)² ≈ 3e-14 and then
/// below the rounding. Outside the domain the result is unspecified (but the same on every
/// path), so a caller masks those lanes out.
#[inline]
pub fn rsqrt_mid(x: f64) -> f64 {
    let half_x = 0.5 * x;
    let mut y = (1.0f32 / (x as f32).sqrt()) as f64;
    y *= 1.5 - half_x * y * y;
    y + y * (0.5 - (half_x * y) * y)
}

/// Smallest input of [`rsqrt_normal`]'s domain, 2^-1021 (twice the smallest normal, so that
/// halving it is exact).
pub const RSQRT_NORMAL_MIN: f64 = 2.0 * f64::MIN_POSITIVE;

/// 1/√x within 1.3·2^-52 relative of `1.0 / x.sqrt()` (measured in this crate's tests) for every positive normal or
/// subnormal x; ±0 → ±∞, +∞ → +0, negative x and NaN → NaN (as `1.0 / x.sqrt()` gives).
///
/// Built from integer bit operations, IEEE × and − only (no division, no sqrt, no fused
/// multiply-add), without branches: vectorised loops give the scalar bits.
#[inline]
pub fn rsqrt(x: f64) -> f64 {
    // Below 2^-1021 (subnormals and the lowest binade, whose halving below would round).
    let sub = x < RSQRT_NORMAL_MIN;
    let xs = if sub { x * SUBNORMAL_UP } else { x };
    let y = rsqrt_normal(xs);
    let y = if sub { y * SUBNORMAL_RESULT } else { y };
    let y = if x == f64::INFINITY { 0.0 } else { y };
    let signed_inf = f64::from_bits(f64::INFINITY.to_bits() | (x.to_bits() & (1 << 63)));
    let y = if x == 0.0 { signed_inf } else { y };
    if x >= 0.0 { y } else { f64::NAN }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Max |rsqrt(x)·√x − 1|, in units of 2^-52 (ulps near 1), over `n` points spread
    /// log-uniformly between 2^e0 and 2^e1.
    fn max_rel_err(e0: i32, e1: i32, n: usize) -> f64 {
        let mut worst = 0.0f64;
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..n {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let t = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = 2f64.powf(e0 as f64 + (e1 - e0) as f64 * t);
            let want = 1.0 / x.sqrt();
            let got = rsqrt(x);
            // Relative error against the correctly rounded-ish reference (sqrt and div are
            // each correctly rounded: the reference itself is within 1 ulp).
            let rel = ((got - want) / want).abs() / f64::EPSILON;
            worst = worst.max(rel);
        }
        worst
    }

    #[test]
    fn within_two_ulp_over_all_magnitudes() {
        let normal = max_rel_err(-1022, 1023, 2_000_000);
        let unit = max_rel_err(-4, 4, 1_000_000);
        println!(
            "rsqrt rel. error vs 1/sqrt: {normal} eps (2^-1022..2^1023), {unit} eps (1/16..16)"
        );
        assert!(normal <= 2.0 && unit <= 2.0, "{normal} {unit}");
        // Subnormals, with the reference computed on the exactly scaled value.
        let mut worst = 0.0f64;
        for k in [1u64, 2, 3, 1000, 1 << 30, (1 << 52) - 1] {
            let x = f64::from_bits(k);
            let want = 1.0 / (x * SUBNORMAL_UP).sqrt() * SUBNORMAL_RESULT;
            worst = worst.max(((rsqrt(x) - want) / want).abs() / f64::EPSILON);
        }
        println!("rsqrt rel. error on subnormals: {worst} eps");
        assert!(worst <= 2.0, "{worst}");
    }

    #[test]
    fn rsqrt_normal_equals_rsqrt_on_its_domain() {
        let mut s = 7u64;
        for _ in 0..1_000_000 {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            // Random positive finite bit patterns at or above the domain's minimum.
            let x = f64::from_bits(s >> 2);
            if x.is_finite() && x >= RSQRT_NORMAL_MIN {
                assert_eq!(rsqrt_normal(x).to_bits(), rsqrt(x).to_bits(), "{x:e}");
            }
        }
        for x in [RSQRT_NORMAL_MIN, f64::MAX, 1.0, 2.0, 0.25] {
            assert_eq!(rsqrt_normal(x).to_bits(), rsqrt(x).to_bits(), "{x:e}");
        }
    }

    #[test]
    fn rsqrt_mid_is_as_accurate_on_its_domain() {
        assert_eq!(RSQRT_MID_MIN, 2f64.powi(-120));
        assert_eq!(RSQRT_MID_MAX, 2f64.powi(120));
        let mut worst = 0.0f64;
        let mut s = 11u64;
        for _ in 0..2_000_000 {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let t = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = 2f64.powf(-120.0 + 240.0 * t);
            let want = 1.0 / x.sqrt();
            worst = worst.max(((rsqrt_mid(x) - want) / want).abs() / f64::EPSILON);
        }
        for x in [RSQRT_MID_MIN, RSQRT_MID_MAX, 1.0, 2.0, 3.0] {
            let want = 1.0 / x.sqrt();
            worst = worst.max(((rsqrt_mid(x) - want) / want).abs() / f64::EPSILON);
        }
        println!("rsqrt_mid rel. error vs 1/sqrt: {worst} eps (2^-120..2^120)");
        assert!(worst <= 2.0, "{worst}");
    }

    #[test]
    fn powers_of_two_and_special_values() {
        for e in [-1022, -100, -2, 0, 2, 100, 1022] {
            let x = 2f64.powi(e);
            assert!(
                ((rsqrt(x) - 2f64.powi(-e / 2)) / 2f64.powi(-e / 2)).abs() <= 2.0 * f64::EPSILON,
                "{e}"
            );
        }
        assert_eq!(rsqrt(0.0), f64::INFINITY);
        assert_eq!(rsqrt(-0.0), f64::NEG_INFINITY);
        assert_eq!(rsqrt(f64::INFINITY).to_bits(), 0.0f64.to_bits());
        assert!(rsqrt(-1.0).is_nan());
        assert!(rsqrt(f64::NEG_INFINITY).is_nan());
        assert!(rsqrt(f64::NAN).is_nan());
        assert!(rsqrt(-f64::MIN_POSITIVE / 2.0).is_nan());
        let big = 1.0 / f64::MAX.sqrt();
        assert!(((rsqrt(f64::MAX) - big) / big).abs() <= 2.0 * f64::EPSILON);
    }
}
