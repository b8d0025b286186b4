//! Deterministic math kernels for the plugins' hot loops: built from IEEE add, sub, mul, div
//! and sqrt and integer bit operations only (no libm, no fused multiply-add, no approximate
//! hardware instructions), so scalar and vectorised code give the same bits on every CPU.
//!
//! Every function is `#[inline]` plain scalar code without data-dependent branches (the
//! special cases are selects), so a loop over lanes auto-vectorises when it is compiled for
//! AVX2 or AVX-512 (via a `#[target_feature]` wrapper) and still gives the scalar call's bits:
//! Rust never contracts `a * b + c` into a fused multiply-add, whatever the target features.
//!
//! [`Simd`] is the workspace's one CPU-feature dispatch (the simulator's per-step kernels, the
//! quadcopter model, the Vicsek and Couzin plugins): which compiled copy runs on this CPU, with
//! [`multiversion!`] writing the copies of a function.
//!
//! Measured accuracy (tests in this crate, against std's results): [`sin_cos`] ≤ 1 ulp on
//! |x| ≤ π (and ≤ 2 ulp up to 2^20); [`rsqrt`], [`rsqrt_normal`] and [`rsqrt_mid`] within
//! 1.3·2^-52 relative of `1.0 / x.sqrt()` on their domains.
//!
//! Throughput in a vectorised loop on the development machine (`examples/bench.rs`, ns per
//! element, AVX-512 / AVX2 / SSE2 baseline): `1.0 / x.sqrt()` 2.1 / 2.1 / 2.2 (the divider is
//! shared by vsqrtpd and vdivpd); [`rsqrt_mid`] 0.8–0.9 / 1.0–1.1 / 2.1–2.2; [`rsqrt_normal`]
//! 1.0–1.1 / 1.0–1.2 / 2.0–2.7; [`rsqrt`] with its special-value selects 2.3 / 3.0–3.6 /
//! 6–7.5 (no gain over sqrt + div); [`sin_cos`] 3.1–3.6 / 4.9–5.6 / 8.2–9.9 against std's
//! 11–20.

mod rsqrt;
mod simd;
mod sincos;

pub use rsqrt::{RSQRT_MID_MAX, RSQRT_MID_MIN, RSQRT_NORMAL_MIN, rsqrt, rsqrt_mid, rsqrt_normal};
pub use simd::{Level, Simd};
pub use sincos::{SIN_COS_MAX_ABS_RAD, sin_cos};
