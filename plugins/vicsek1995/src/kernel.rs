//! The neighbour sums: for each agent `i`, the sum of the velocities of the agents `j` with
//! `dx² + dy² < squared_bound(r_com)` (`(dx, dy) = p_j − p_i`; itself included), in one fixed
//! order on every code path.
//!
//! The agents are taken in groups of up to [`LANES`] consecutive sorted slots of one row of
//! cells, one agent per lane. Every candidate `j` of the group's window (its runs bottom row
//! first, each run in slot order) is tested against all lanes at once and added to the lanes
//! that keep it: per agent, a plain sequential sum over its neighbours in window order. The
//! AVX-512 path holds the lanes in one register, the AVX2 path in two, the scalar path in an
//! array; all use IEEE sub, mul, add and compare only (no fused multiply-add), so they give the
//! same bits. No horizontal reductions and no per-agent window: the window and its loop
//! overhead are shared by the group.

use coflyers_fastmath::{Level, Simd};

use crate::cells::{Cells, LANES};

/// Scratch of [`velocity_sums`]: the sums by sorted slot, with [`LANES`] spare slots (a
/// group's vector store may run past its last agent into the next group's slots, which that
/// group overwrites later).
pub(crate) struct Scratch {
    sx: Vec<f64>,
    sy: Vec<f64>,
}

impl Scratch {
    /// Room for `max_agents`.
    pub(crate) fn with_capacity(max_agents: usize) -> Self {
        Self {
            sx: vec![0.0; max_agents + LANES],
            sy: vec![0.0; max_agents + LANES],
        }
    }
}

/// Writes into `mx[i]`, `my[i]` (by agent index) the velocity sums of every sorted agent:
/// `+0.0` for agents without a finite position (they see no one, not even themselves, as
/// `NaN < b` is false). `simd` picks the path: AVX-512 (one 8-lane register per sum), AVX2
/// (two 4-lane registers) or scalar.
pub(crate) fn velocity_sums(
    simd: Simd,
    cells: &Cells,
    bound_sq: f64,
    scratch: &mut Scratch,
    mx: &mut [f64],
    my: &mut [f64],
) {
    let (sx, sy) = (&mut scratch.sx, &mut scratch.sy);
    match simd.level() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Simd` is only made for a level the CPU supports.
        Level::Avx512 => unsafe { sums_avx512(cells, bound_sq, sx, sy) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Level::Avx2 => unsafe { sums_avx2(cells, bound_sq, sx, sy) },
        Level::Scalar => sums_scalar(cells, bound_sq, sx, sy),
    }
    let (finite, all) = (cells.finite(), cells.len());
    for ((&i, &x), &y) in cells.order[..finite]
        .iter()
        .zip(&sx[..finite])
        .zip(&sy[..finite])
    {
        mx[i as usize] = x;
        my[i as usize] = y;
    }
    for &i in &cells.order[finite..all] {
        mx[i as usize] = 0.0;
        my[i as usize] = 0.0;
    }
}

/// Runs `$body` with `$g0..$g1` the slots of each group, row by row.
macro_rules! for_each_group {
    ($cells:expr, |$g0:ident, $g1:ident| $body:block) => {{
        let cells: &Cells = $cells;
        for row in 0..cells.rows() {
            let (start, end) = cells.row_slots(row);
            let mut $g0 = start;
            while $g0 < end {
                let $g1 = ($g0 + LANES).min(end);
                $body
                $g0 = $g1;
            }
        }
    }};
}

/// Most rows a group's window meets: the group lies in one row and rows are at least `reach`
/// tall, so three, or four when rounding puts `y ± reach` just across a row edge.
const MAX_RUNS: usize = 4;

/// Runs `$body` with `$j` each candidate slot of the window `$w`, bottom row first, each run
/// in slot order. The non-empty runs are compacted first and then walked as one sequence: the
/// step from one run to the next is a select, not a loop exit, so the only data-dependent
/// branch is the end of the whole window.
macro_rules! for_each_candidate {
    ($cells:expr, $w:expr, |$j:ident| $body:block) => {{
        let cells: &Cells = $cells;
        let w = $w;
        if w.r1 - w.r0 < MAX_RUNS {
            // One spare slot: the step past the last run reads it.
            let mut runs = [(0usize, 0usize); MAX_RUNS + 1];
            let (mut m, mut total) = (0, 0);
            for row in w.r0..=w.r1 {
                let (s, e) = cells.run(&w, row);
                runs[m] = (s, e);
                m += usize::from(e > s);
                total += e - s;
            }
            let (mut $j, mut end) = runs[0];
            let mut next = 1;
            for _ in 0..total {
                $body
                $j += 1;
                let done = $j == end;
                let (s, e) = runs[next.min(MAX_RUNS)];
                $j = if done { s } else { $j };
                end = if done { e } else { end };
                next += usize::from(done);
            }
        } else {
            for row in w.r0..=w.r1 {
                let (s, e) = cells.run(&w, row);
                for $j in s..e {
                    $body
                }
            }
        }
    }};
}

/// The scalar path: the lanes as arrays.
fn sums_scalar(cells: &Cells, bound_sq: f64, sx: &mut [f64], sy: &mut [f64]) {
    for_each_group!(cells, |g0, g1| {
        let n = g1 - g0;
        let (tx, ty) = (&cells.x[g0..g1], &cells.y[g0..g1]);
        let (mut ax, mut ay) = ([0.0; LANES], [0.0; LANES]);
        for_each_candidate!(cells, cells.window(g0, g1), |j| {
            let (qx, qy, wx, wy) = (cells.x[j], cells.y[j], cells.vx[j], cells.vy[j]);
            for l in 0..n {
                let (dx, dy) = (qx - tx[l], qy - ty[l]);
                if dx * dx + dy * dy < bound_sq {
                    ax[l] += wx;
                    ay[l] += wy;
                }
            }
        });
        sx[g0..g1].copy_from_slice(&ax[..n]);
        sy[g0..g1].copy_from_slice(&ay[..n]);
    });
}

/// The agents (by index) each sorted slot's sum takes, in summation order (for tests).
#[cfg(test)]
pub(crate) fn kept(cells: &Cells, bound_sq: f64, out: &mut [Vec<u32>]) {
    for_each_group!(cells, |g0, g1| {
        for_each_candidate!(cells, cells.window(g0, g1), |j| {
            for k in g0..g1 {
                let (dx, dy) = (cells.x[j] - cells.x[k], cells.y[j] - cells.y[k]);
                if dx * dx + dy * dy < bound_sq {
                    out[cells.order[k] as usize].push(cells.order[j]);
                }
            }
        });
    });
}

/// The AVX-512 path: one lane per agent of the group, candidates broadcast.
///
/// The AVX-512 intrinsics (and the `avx512f` target feature) are stable since Rust 1.89.
/// Measured ~35 % faster than the auto-vectorised lane loop (masked reductions for the window,
/// masked adds).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sums_avx512(cells: &Cells, bound_sq: f64, sx: &mut [f64], sy: &mut [f64]) {
    use std::arch::x86_64::*;
    let b = _mm512_set1_pd(bound_sq);
    let (px, py) = (cells.x.as_ptr(), cells.y.as_ptr());
    let (pvx, pvy) = (cells.vx.as_ptr(), cells.vy.as_ptr());
    assert!(sx.len() >= cells.len() + LANES && sy.len() >= cells.len() + LANES);
    assert!(cells.x.len() >= cells.len() + LANES && cells.y.len() >= cells.len() + LANES);
    for_each_group!(cells, |g0, g1| {
        // SAFETY: g0 < len, and the arrays hold len + LANES values (asserted above).
        let (tx, ty) = unsafe { (_mm512_loadu_pd(px.add(g0)), _mm512_loadu_pd(py.add(g0))) };
        let live = ((1u32 << (g1 - g0)) - 1) as __mmask8;
        let w = cells.window_of(
            [
                _mm512_mask_reduce_min_pd(live, tx),
                _mm512_mask_reduce_min_pd(live, ty),
            ],
            [
                _mm512_mask_reduce_max_pd(live, tx),
                _mm512_mask_reduce_max_pd(live, ty),
            ],
        );
        let (mut ax, mut ay) = (_mm512_setzero_pd(), _mm512_setzero_pd());
        for_each_candidate!(cells, w, |j| {
            // SAFETY: j < len (a sorted slot).
            let (qx, qy, wx, wy) = unsafe {
                (
                    _mm512_set1_pd(*px.add(j)),
                    _mm512_set1_pd(*py.add(j)),
                    _mm512_set1_pd(*pvx.add(j)),
                    _mm512_set1_pd(*pvy.add(j)),
                )
            };
            let dx = _mm512_sub_pd(qx, tx);
            let dy = _mm512_sub_pd(qy, ty);
            let d2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let keep = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d2, b);
            ax = _mm512_mask_add_pd(ax, keep, ax, wx);
            ay = _mm512_mask_add_pd(ay, keep, ay, wy);
        });
        // Lanes past g1 hold garbage; the next group (or the spare slots) takes them.
        // SAFETY: g0 + LANES ≤ len + LANES ≤ the scratch length (asserted above).
        unsafe {
            _mm512_storeu_pd(sx.as_mut_ptr().add(g0), ax);
            _mm512_storeu_pd(sy.as_mut_ptr().add(g0), ay);
        }
    });
}

/// The AVX2 path: lanes 0..4 and 4..8 in two registers, candidates broadcast.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sums_avx2(cells: &Cells, bound_sq: f64, sx: &mut [f64], sy: &mut [f64]) {
    use std::arch::x86_64::*;
    let b = _mm256_set1_pd(bound_sq);
    let (px, py) = (cells.x.as_ptr(), cells.y.as_ptr());
    let (pvx, pvy) = (cells.vx.as_ptr(), cells.vy.as_ptr());
    assert!(sx.len() >= cells.len() + LANES && sy.len() >= cells.len() + LANES);
    assert!(cells.x.len() >= cells.len() + LANES && cells.y.len() >= cells.len() + LANES);
    for_each_group!(cells, |g0, g1| {
        // SAFETY: g0 < len, and the arrays hold len + LANES values (asserted above).
        let (tx0, tx1, ty0, ty1) = unsafe {
            (
                _mm256_loadu_pd(px.add(g0)),
                _mm256_loadu_pd(px.add(g0 + 4)),
                _mm256_loadu_pd(py.add(g0)),
                _mm256_loadu_pd(py.add(g0 + 4)),
            )
        };
        let z = _mm256_setzero_pd();
        let (mut ax0, mut ax1, mut ay0, mut ay1) = (z, z, z, z);
        for_each_candidate!(cells, cells.window(g0, g1), |j| {
            // SAFETY: j < len (a sorted slot).
            let (qx, qy, wx, wy) = unsafe {
                (
                    _mm256_set1_pd(*px.add(j)),
                    _mm256_set1_pd(*py.add(j)),
                    _mm256_set1_pd(*pvx.add(j)),
                    _mm256_set1_pd(*pvy.add(j)),
                )
            };
            let keep0 = in_range_256(qx, qy, tx0, ty0, b);
            let keep1 = in_range_256(qx, qy, tx1, ty1, b);
            // Kept lanes take acc + v, the others keep acc (as the AVX-512 masked add).
            ax0 = _mm256_blendv_pd(ax0, _mm256_add_pd(ax0, wx), keep0);
            ay0 = _mm256_blendv_pd(ay0, _mm256_add_pd(ay0, wy), keep0);
            ax1 = _mm256_blendv_pd(ax1, _mm256_add_pd(ax1, wx), keep1);
            ay1 = _mm256_blendv_pd(ay1, _mm256_add_pd(ay1, wy), keep1);
        });
        // SAFETY: g0 + LANES ≤ len + LANES ≤ the scratch length (asserted above).
        unsafe {
            _mm256_storeu_pd(sx.as_mut_ptr().add(g0), ax0);
            _mm256_storeu_pd(sx.as_mut_ptr().add(g0 + 4), ax1);
            _mm256_storeu_pd(sy.as_mut_ptr().add(g0), ay0);
            _mm256_storeu_pd(sy.as_mut_ptr().add(g0 + 4), ay1);
        }
    });
}

/// All-ones lanes where `(qx − tx)² + (qy − ty)² < b` (products and sum rounded apart).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn in_range_256(
    qx: std::arch::x86_64::__m256d,
    qy: std::arch::x86_64::__m256d,
    tx: std::arch::x86_64::__m256d,
    ty: std::arch::x86_64::__m256d,
    b: std::arch::x86_64::__m256d,
) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    let dx = _mm256_sub_pd(qx, tx);
    let dy = _mm256_sub_pd(qy, ty);
    let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
    _mm256_cmp_pd::<_CMP_LT_OQ>(d2, b)
}
