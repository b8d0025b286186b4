//! Lane loops compiled for AVX-512 and AVX2 (where the CPU has them, through the crate's
//! [`Simd`] dispatch as the plugins use it) give exactly the bits of the scalar calls: the
//! functions use no operation whose result depends on the instruction set.

use coflyers_fastmath::{Level, Simd, multiversion, rsqrt, rsqrt_mid, rsqrt_normal, sin_cos};

/// Inputs covering the quadrants, tiny and special values, and a spread of magnitudes.
fn inputs() -> Vec<f64> {
    let mut v: Vec<f64> = (0..40_000)
        .map(|i| (i as f64 - 20_000.0) * 1.7e-3 + (i as f64) * 1e-9)
        .collect();
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    for _ in 0..40_000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        // Random bit patterns: every magnitude, both signs, NaNs and infinities.
        v.push(f64::from_bits(s));
    }
    v.extend([
        0.0,
        -0.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        f64::MIN_POSITIVE,
        f64::from_bits(1),
        f64::MAX,
        std::f64::consts::PI,
        -std::f64::consts::FRAC_PI_4,
    ]);
    v
}

/// The lane loop: inputs, then sin, cos and rsqrt outputs (the rsqrt output holds the three
/// rsqrt variants' results added up, NaN-propagating).
#[inline(always)]
fn lanes(x: &[f64], sin: &mut [f64], cos: &mut [f64], rs: &mut [f64]) {
    for (((&x, s), c), r) in x.iter().zip(sin).zip(cos).zip(rs) {
        let (a, b) = sin_cos(x);
        *s = a;
        *c = b;
        // Outside their domains rsqrt_normal and rsqrt_mid give unspecified values, but the
        // same on every path; the sum keeps all three comparable in one array.
        *r = rsqrt(x) + rsqrt_normal(x) + rsqrt_mid(x);
    }
}

multiversion! {
    /// [`lanes`] through the copy compiled for `simd`.
    fn lanes_simd(x: &[f64], sin: &mut [f64], cos: &mut [f64], rs: &mut [f64]) => lanes
}

/// Bits of the results, NaNs collapsed to one pattern (a NaN's payload is not specified).
fn bits(v: &[f64]) -> Vec<u64> {
    v.iter()
        .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
        .collect()
}

#[test]
fn vector_lane_loops_give_the_scalar_bits() {
    let x = inputs();
    let n = x.len();
    // The scalar reference, one non-inlined call at a time.
    let scalar_sin: Vec<f64> = x
        .iter()
        .map(|&x| std::hint::black_box(sin_cos)(x).0)
        .collect();
    let scalar_cos: Vec<f64> = x
        .iter()
        .map(|&x| std::hint::black_box(sin_cos)(x).1)
        .collect();
    let scalar_rs: Vec<f64> = x
        .iter()
        .map(|&x| {
            std::hint::black_box(rsqrt)(x)
                + std::hint::black_box(rsqrt_normal)(x)
                + std::hint::black_box(rsqrt_mid)(x)
        })
        .collect();
    for simd in Simd::available() {
        let name = simd.level();
        let (mut s, mut c, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        lanes_simd(simd, &x, &mut s, &mut c, &mut r);
        assert!(bits(&s) == bits(&scalar_sin), "sin differs ({name:?})");
        assert!(bits(&c) == bits(&scalar_cos), "cos differs ({name:?})");
        assert!(bits(&r) == bits(&scalar_rs), "rsqrt differs ({name:?})");
        println!("{name:?}: {n} inputs, same bits");
    }
}

/// The dispatch offers exactly the levels the CPU reports, the scalar one always, the widest
/// as the detected one.
#[test]
fn simd_offers_what_the_cpu_has() {
    let available: Vec<Simd> = Simd::available().collect();
    assert_eq!(available.first(), Some(&Simd::SCALAR));
    assert_eq!(available.last(), Some(&Simd::detect()));
    let mut levels = vec![Level::Scalar];
    #[cfg(target_arch = "x86_64")]
    {
        levels.push(Level::Avx2);
        levels.push(Level::Avx512);
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        let avx512 = std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq");
        assert_eq!(Simd::new(Level::Avx2).is_some(), avx2);
        assert_eq!(Simd::new(Level::Avx512).is_some(), avx512);
    }
    for level in levels {
        let made = Simd::new(level);
        assert_eq!(made.is_some(), level.is_supported(), "{level:?}");
        assert_eq!(made.is_some(), available.iter().any(|s| s.level() == level));
        if let Some(s) = made {
            assert_eq!(s.level(), level);
        }
    }
    println!("available: {available:?}");
}
