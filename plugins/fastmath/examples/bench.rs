//! Throughput of the kernels in vectorised lane loops, against the std operations they
//! replace: `cargo run --release -p coflyers-fastmath --example bench`. Prints ns per element
//! (min over repetitions) for the baseline, AVX2 and AVX-512 compilations.

use std::hint::black_box;
use std::time::Instant;

use coflyers_fastmath::{rsqrt, rsqrt_mid, rsqrt_normal, sin_cos};

/// Elements per pass: 4 arrays of 2048 f64 stay in L1.
const N: usize = 2048;

macro_rules! kernels {
    ($modname:ident, $($feat:literal)?) => {
        mod $modname {
            use super::*;
            $(#[target_feature(enable = $feat)])?
            pub fn rsqrt_loop(x: &[f64], out: &mut [f64]) {
                for (o, &x) in out.iter_mut().zip(x) {
                    *o = rsqrt(x);
                }
            }
            $(#[target_feature(enable = $feat)])?
            pub fn rsqrt_normal_loop(x: &[f64], out: &mut [f64]) {
                for (o, &x) in out.iter_mut().zip(x) {
                    *o = rsqrt_normal(x);
                }
            }
            $(#[target_feature(enable = $feat)])?
            pub fn rsqrt_mid_loop(x: &[f64], out: &mut [f64]) {
                for (o, &x) in out.iter_mut().zip(x) {
                    *o = rsqrt_mid(x);
                }
            }
            $(#[target_feature(enable = $feat)])?
            pub fn sqrt_div_loop(x: &[f64], out: &mut [f64]) {
                for (o, &x) in out.iter_mut().zip(x) {
                    *o = 1.0 / x.sqrt();
                }
            }
            /// Both the distance and its inverse (what a pair kernel needs when it also tests
            /// d against radii): sqrt + div against rsqrt + one multiply.
            $(#[target_feature(enable = $feat)])?
            pub fn d_and_inv_sqrt_div(x: &[f64], out: &mut [f64], out2: &mut [f64]) {
                for ((o, o2), &x) in out.iter_mut().zip(out2.iter_mut()).zip(x) {
                    let d = x.sqrt();
                    *o = d;
                    *o2 = 1.0 / d;
                }
            }
            $(#[target_feature(enable = $feat)])?
            pub fn d_and_inv_rsqrt(x: &[f64], out: &mut [f64], out2: &mut [f64]) {
                for ((o, o2), &x) in out.iter_mut().zip(out2.iter_mut()).zip(x) {
                    let r = rsqrt(x);
                    *o = x * r;
                    *o2 = r;
                }
            }
            $(#[target_feature(enable = $feat)])?
            pub fn sin_cos_loop(x: &[f64], s: &mut [f64], c: &mut [f64]) {
                for ((s, c), &x) in s.iter_mut().zip(c.iter_mut()).zip(x) {
                    (*s, *c) = sin_cos(x);
                }
            }
            $(#[target_feature(enable = $feat)])?
            pub fn std_sin_cos_loop(x: &[f64], s: &mut [f64], c: &mut [f64]) {
                for ((s, c), &x) in s.iter_mut().zip(c.iter_mut()).zip(x) {
                    (*s, *c) = x.sin_cos();
                }
            }
        }
    };
}

kernels!(base,);
#[cfg(target_arch = "x86_64")]
kernels!(avx2, "avx2");
#[cfg(target_arch = "x86_64")]
kernels!(avx512, "avx512f,avx512dq,avx512vl");

/// Min ns per element of `f` over repetitions.
fn time(mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..200 {
        let t = Instant::now();
        for _ in 0..20 {
            f();
        }
        best = best.min(t.elapsed().as_nanos() as f64 / (20 * N) as f64);
    }
    best
}

fn main() {
    let x: Vec<f64> = (0..N).map(|i| 0.5 + i as f64 * 0.13).collect();
    let a: Vec<f64> = (0..N).map(|i| -3.1 + i as f64 * (6.2 / N as f64)).collect();
    let (mut o, mut o2) = (vec![0.0; N], vec![0.0; N]);
    macro_rules! row {
        ($name:literal, $m:ident) => {{
            let rs = time(|| $m::rsqrt_loop(black_box(&x), black_box(&mut o)));
            let rn = time(|| $m::rsqrt_normal_loop(black_box(&x), black_box(&mut o)));
            let rm = time(|| $m::rsqrt_mid_loop(black_box(&x), black_box(&mut o)));
            let sd = time(|| $m::sqrt_div_loop(black_box(&x), black_box(&mut o)));
            let dr = time(|| $m::d_and_inv_rsqrt(black_box(&x), black_box(&mut o), &mut o2));
            let ds = time(|| $m::d_and_inv_sqrt_div(black_box(&x), black_box(&mut o), &mut o2));
            let sc = time(|| $m::sin_cos_loop(black_box(&a), black_box(&mut o), &mut o2));
            let ss = time(|| $m::std_sin_cos_loop(black_box(&a), black_box(&mut o), &mut o2));
            println!(
                "{:8} ns/elem: rsqrt {rs:.3} (rsqrt_normal {rn:.3}, rsqrt_mid {rm:.3}) vs 1/sqrt {sd:.3}; (d, 1/d) rsqrt {dr:.3} vs sqrt+div {ds:.3}; sin_cos {sc:.3} vs std {ss:.3}",
                $name
            );
        }};
    }
    row!("baseline", base);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY (for the calls in the macro): the CPU has AVX2.
            #[allow(unused_unsafe)]
            unsafe {
                row!("avx2", avx2);
            }
        }
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU has AVX-512F/DQ/VL.
            #[allow(unused_unsafe)]
            unsafe {
                row!("avx512", avx512);
            }
        }
    }
}
