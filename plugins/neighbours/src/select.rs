//! Metric-range and k-topological selection.

use crate::grid::Grid2;
use crate::position::Position;
use crate::space::Space;

/// Writes into `out` the indices `j` (ascending) of `points` with
/// `space.distance(centre, points[j]) < r_m` (strict), skipping `skip` (e.g. the agent itself;
/// `None` keeps a point at the centre). Returns how many were written.
///
/// # Panics
/// If a match does not fit in `out` (size `out` like `points` to be safe).
pub fn metric<P: Position>(
    points: &[P],
    centre: [f64; 3],
    space: &Space,
    r_m: f64,
    skip: Option<usize>,
    out: &mut [u32],
) -> usize {
    let mut n = 0;
    for (j, p) in points.iter().enumerate() {
        if Some(j) == skip {
            continue;
        }
        if space.distance(centre, p.position_m()) < r_m {
            out[n] = j as u32;
            n += 1;
        }
    }
    n
}

/// Puts grid candidates in ascending index order (the order an all-pairs loop sums in). When the
/// window holds a large share of all `n` points, every index is listed instead of sorting; the
/// exact per-candidate tests then skip the far ones.
pub fn in_index_order(candidates: &mut Vec<u32>, n: usize) {
    if candidates.len() * 4 > n {
        candidates.clear();
        candidates.extend(0..n as u32);
    } else {
        candidates.sort_unstable();
    }
}

/// [`metric`] on a non-periodic horizontal space through `grid` (built over the same points'
/// x, y): identical output, but only the cells within `r_m` are visited. `candidates` is
/// scratch with capacity for every point. Periodic spaces fall back to [`metric`].
#[allow(clippy::too_many_arguments)]
pub fn metric_in_grid<P: Position>(
    grid: &Grid2,
    points: &[P],
    centre: [f64; 3],
    space: &Space,
    r_m: f64,
    skip: Option<usize>,
    candidates: &mut Vec<u32>,
    out: &mut [u32],
) -> usize {
    if space.is_periodic() || space.dims() != 2 {
        return metric(points, centre, space, r_m, skip, out);
    }
    candidates.clear();
    grid.query([centre[0], centre[1]], r_m, candidates);
    in_index_order(candidates, points.len());
    let mut n = 0;
    for &j in candidates.iter() {
        if Some(j as usize) == skip {
            continue;
        }
        if space.distance(centre, points[j as usize].position_m()) < r_m {
            out[n] = j;
            n += 1;
        }
    }
    n
}

/// Writes into `out` the indices of the `k` points nearest to `centre` (MATLAB `mink`), ordered
/// by (distance, index), so equal distances go to the lower index; `skip` is left out and NaN
/// distances never count. `distances_m` is scratch receiving the matching distances. Returns
/// `min(k, candidates)`.
///
/// Cost O(N·k): meant for the small k of topological interaction rules.
///
/// # Panics
/// If `out` or `distances_m` is shorter than the number of indices returned.
pub fn topological<P: Position>(
    points: &[P],
    centre: [f64; 3],
    space: &Space,
    k: usize,
    skip: Option<usize>,
    distances_m: &mut [f64],
    out: &mut [u32],
) -> usize {
    let mut m = 0;
    if k == 0 {
        return 0;
    }
    for (j, p) in points.iter().enumerate() {
        if Some(j) == skip {
            continue;
        }
        let d = space.distance(centre, p.position_m());
        if d.is_nan() || (m == k && d >= distances_m[m - 1]) {
            continue;
        }
        // First slot with a strictly larger distance: earlier (lower) indices stay first.
        let mut at = m;
        while at > 0 && distances_m[at - 1] > d {
            at -= 1;
        }
        let end = if m < k { m } else { m - 1 };
        let mut s = end;
        while s > at {
            distances_m[s] = distances_m[s - 1];
            out[s] = out[s - 1];
            s -= 1;
        }
        distances_m[at] = d;
        out[at] = j as u32;
        if m < k {
            m += 1;
        }
    }
    m
}
