//! Exact pair statistics of horizontal positions without visiting all pairs: the number of
//! pairs closer than a radius and the minimum pair distance.
//!
//! One sweep over the points sorted by (row, x), rows as tall as the *reach*, visits every pair
//! closer than the reach. The reach is the larger of the radius and 1.5 × the previous call's
//! minimum distance (swarms move little between steps); if no pair lies within it, the minimum
//! comes from an O(N log N) divide and conquer instead.
//!
//! Both give bit-for-bit the all-pairs result: every pair distance is `sqrt(dx² + dy²)` on the
//! same coordinates, and a pair is only skipped when one coordinate difference alone already
//! rules it out.

/// Growth of the previous minimum distance used as the next sweep's reach.
const REACH_GROWTH: f64 = 1.5;

/// Preallocated buffers; grows (allocating) only when called with more points than before.
#[derive(Clone, Debug, Default)]
pub(crate) struct PairScratch {
    rows: Vec<(i64, [f64; 2])>,
    points: Vec<[f64; 2]>,
    merge: Vec<[f64; 2]>,
    strip: Vec<[f64; 2]>,
    /// Minimum distance found by the previous call, m (0 before the first).
    last_min_m: f64,
}

/// Horizontal distance, m.
#[inline]
pub(crate) fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

impl PairScratch {
    /// Buffers for up to `capacity` points.
    pub fn with_capacity(capacity: usize) -> PairScratch {
        PairScratch {
            rows: Vec::with_capacity(capacity),
            points: Vec::with_capacity(capacity),
            merge: vec![[0.0; 2]; capacity],
            strip: vec![[0.0; 2]; capacity],
            last_min_m: 0.0,
        }
    }

    /// The number of unordered pairs at distance `< r_m`, and the minimum pair distance
    /// (+∞ for fewer than two points), of `points`.
    pub fn stats(&mut self, points: impl Iterator<Item = [f64; 2]>, r_m: f64) -> (u64, f64) {
        self.points.clear();
        self.points.extend(points);
        let n = self.points.len();
        if self.merge.len() < n {
            self.merge.resize(n, [0.0; 2]);
            self.strip.resize(n, [0.0; 2]);
        }
        let last = self.last_min_m;
        let guess = if last.is_finite() && last > 0.0 {
            REACH_GROWTH * last
        } else {
            0.0
        };
        let reach = r_m.max(guess);
        let (close, near_min) = if reach > 0.0 && reach.is_finite() {
            self.sweep(reach, r_m)
        } else {
            (0, f64::INFINITY)
        };
        let min = if near_min < reach {
            near_min
        } else {
            self.points.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]));
            closest(&mut self.points, &mut self.merge[..n], &mut self.strip[..n])
        };
        self.last_min_m = min;
        (close, min)
    }

    /// Visits every pair closer than `reach_m`: points sorted by (row of height ≥ reach, x) meet
    /// only the rest of their own row and the next row, within the reach in x. Returns the
    /// number of pairs closer than `r_m` (≤ reach) and the minimum distance among those visited.
    fn sweep(&mut self, reach_m: f64, r_m: f64) -> (u64, f64) {
        // Rows a hair taller than the reach, so rounding never puts a close pair two rows apart.
        let row_m = reach_m * (1.0 + 1e-9);
        self.rows.clear();
        self.rows.extend(
            self.points
                .iter()
                .map(|&p| ((p[1] / row_m).floor() as i64, p)),
        );
        self.rows
            .sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1[0].total_cmp(&b.1[0])));
        let rows = &self.rows;
        let (mut count, mut min) = (0, f64::INFINITY);
        let mut visit = |p: [f64; 2], q: [f64; 2]| {
            let d = distance(p, q);
            count += u64::from(d < r_m);
            min = min.min(d);
        };
        // First entry of the next row's window; it only moves forward as (row, x) grows.
        let mut start = 0;
        for (i, &(row, p)) in rows.iter().enumerate() {
            for &(row_j, q) in &rows[i + 1..] {
                if row_j != row || q[0] - p[0] >= reach_m {
                    break;
                }
                visit(p, q);
            }
            let next = row.saturating_add(1);
            if next == row {
                continue;
            }
            while start < rows.len() && {
                let (rj, q) = rows[start];
                rj < next || (rj == next && q[0] - p[0] <= -reach_m)
            } {
                start += 1;
            }
            for &(row_j, q) in &rows[start..] {
                if row_j != next || q[0] - p[0] >= reach_m {
                    break;
                }
                visit(p, q);
            }
        }
        (count, min)
    }
}

/// Minimum pair distance of `p` (sorted by x on entry, by y on return), by divide and conquer;
/// `merge` and `strip` are scratch of the same length. +∞ for fewer than two points.
fn closest(p: &mut [[f64; 2]], merge: &mut [[f64; 2]], strip: &mut [[f64; 2]]) -> f64 {
    let n = p.len();
    if n <= 3 {
        let mut best = f64::INFINITY;
        for i in 0..n {
            for j in i + 1..n {
                best = best.min(distance(p[i], p[j]));
            }
        }
        p.sort_unstable_by(|a, b| a[1].total_cmp(&b[1]));
        return best;
    }
    let mid = n / 2;
    let x_mid = p[mid][0];
    let mut best = {
        let (left, right) = p.split_at_mut(mid);
        let (m_left, m_right) = merge.split_at_mut(mid);
        let d_left = closest(left, m_left, strip);
        let d_right = closest(right, m_right, strip);
        d_left.min(d_right)
    };
    // Merge the two halves (each sorted by y).
    let (mut i, mut j) = (0, mid);
    for slot in merge.iter_mut() {
        let take_left = j >= n || (i < mid && p[i][1] <= p[j][1]);
        if take_left {
            *slot = p[i];
            i += 1;
        } else {
            *slot = p[j];
            j += 1;
        }
    }
    p.copy_from_slice(merge);
    // Pairs across the split line: only points within `best` of it, in y order.
    let mut m = 0;
    for q in p.iter() {
        if (q[0] - x_mid).abs() < best {
            strip[m] = *q;
            m += 1;
        }
    }
    for a in 0..m {
        for b in a + 1..m {
            if strip[b][1] - strip[a][1] >= best {
                break;
            }
            best = best.min(distance(strip[a], strip[b]));
        }
    }
    best
}
