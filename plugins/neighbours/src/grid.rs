//! A uniform 2-D cell grid (counting sort) over points, rebuilt without allocation once sized,
//! for neighbour searches that must not be all-pairs on large swarms.

/// Points bucketed into square cells; queries return candidate indices of a square window.
pub struct Grid2 {
    points: Vec<[f64; 2]>,
    /// Point indices sorted by cell.
    order: Vec<u32>,
    /// `cell_start[c]..cell_start[c + 1]` indexes `order` for cell c.
    cell_start: Vec<u32>,
    cell_of: Vec<u32>,
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    max_cells: usize,
}

impl Grid2 {
    /// A grid for up to `n` points (buffers allocated here, never later).
    pub fn with_capacity(n: usize) -> Self {
        let max_cells = 4 * n + 64;
        Self {
            points: Vec::with_capacity(n),
            order: Vec::with_capacity(n),
            cell_start: Vec::with_capacity(max_cells + 1),
            cell_of: Vec::with_capacity(n),
            origin: [0.0; 2],
            cell: 1.0,
            nx: 1,
            ny: 1,
            max_cells,
        }
    }

    /// Rebuilds from `points` with cells of at least `cell_m` (enlarged to bound the cell count).
    /// Extra points beyond the capacity are ignored (callers check capacity first).
    pub fn rebuild(&mut self, points: impl Iterator<Item = [f64; 2]>, cell_m: f64) {
        self.points.clear();
        let cap = self.points.capacity();
        self.points.extend(points.take(cap));
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &self.points {
            for k in 0..2 {
                if p[k].is_finite() {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        let mut cell = if cell_m.is_finite() && cell_m > 0.0 {
            cell_m
        } else {
            1.0
        };
        let (mut nx, mut ny) = (1usize, 1usize);
        let span = [hi[0] - lo[0], hi[1] - lo[1]];
        if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
            lo = [0.0; 2];
        } else if span[0].is_finite() && span[1].is_finite() {
            // Cell counts in f64: a span of 1e21 cells must not wrap a usize.
            loop {
                let (fx, fy) = (
                    (span[0] / cell).floor() + 1.0,
                    (span[1] / cell).floor() + 1.0,
                );
                if fx * fy <= self.max_cells as f64 {
                    (nx, ny) = (fx as usize, fy as usize);
                    break;
                }
                cell *= 2.0;
            }
        } else {
            // The points span more than f64::MAX (e.g. ±1e308): one cell holds them all.
            cell = f64::INFINITY;
        }
        self.origin = lo;
        self.cell = cell;
        self.nx = nx;
        self.ny = ny;
        let cells = nx * ny;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        self.cell_of.clear();
        for i in 0..self.points.len() {
            let c = self.cell_index(self.points[i]);
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(self.points.len(), 0);
        // Fill each cell from its start; a running cursor per cell reuses `cell_of`'s values.
        for i in 0..self.points.len() {
            let c = self.cell_of[i] as usize;
            let slot = self.cell_start[c] as usize;
            self.order[slot] = i as u32;
            self.cell_start[c] += 1;
        }
        // Shift starts back: after the fill, cell_start[c] is the end of cell c.
        for c in (1..=cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
    }

    fn axis_cell(&self, x: f64, k: usize, n: usize) -> usize {
        let f = (x - self.origin[k]) / self.cell;
        if f.is_nan() || f <= 0.0 {
            0
        } else {
            (f as usize).min(n - 1)
        }
    }

    fn cell_index(&self, p: [f64; 2]) -> usize {
        self.axis_cell(p[1], 1, self.ny) * self.nx + self.axis_cell(p[0], 0, self.nx)
    }

    /// Appends to `out` every point index whose cell overlaps the square of half-side `r_m`
    /// around `c` (a superset of the points within `r_m`), in no particular order.
    pub fn query(&self, c: [f64; 2], r_m: f64, out: &mut Vec<u32>) {
        if self.points.is_empty() {
            return;
        }
        if !(r_m.is_finite() && c[0].is_finite() && c[1].is_finite()) {
            out.extend(0..self.points.len() as u32);
            return;
        }
        let (x0, x1) = (
            self.axis_cell(c[0] - r_m, 0, self.nx),
            self.axis_cell(c[0] + r_m, 0, self.nx),
        );
        let (y0, y1) = (
            self.axis_cell(c[1] - r_m, 1, self.ny),
            self.axis_cell(c[1] + r_m, 1, self.ny),
        );
        for cy in y0..=y1 {
            let row = cy * self.nx;
            let (s, e) = (
                self.cell_start[row + x0] as usize,
                self.cell_start[row + x1 + 1] as usize,
            );
            out.extend_from_slice(&self.order[s..e]);
        }
    }
}

/// The bound `b` with `d2.sqrt() < r_m ⟺ d2 < b` for every `d2 ≥ 0` (and both false for NaN),
/// so range tests need no square root. `sqrt` is correctly rounded, hence monotone: `b` is the
/// least double whose root is not below `r_m` (found next to `r_m²`).
pub fn squared_bound(r_m: f64) -> f64 {
    if r_m.is_nan() {
        return f64::NAN;
    }
    if r_m <= 0.0 {
        return 0.0;
    }
    if r_m == f64::INFINITY {
        return f64::INFINITY;
    }
    let mut b = r_m * r_m;
    // Step down while the value below still has a root ≥ r_m, up while b's root is < r_m.
    while b > 0.0 && b.next_down().sqrt() >= r_m {
        b = b.next_down();
    }
    while b.sqrt() < r_m {
        b = b.next_up();
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_is_a_superset_of_the_disc() {
        let mut g = Grid2::with_capacity(500);
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<[f64; 2]> = (0..500)
            .map(|_| [rnd() * 40.0 - 20.0, rnd() * 10.0])
            .collect();
        g.rebuild(pts.iter().copied(), 1.3);
        let mut out = Vec::with_capacity(500);
        for q in &pts[..50] {
            for r in [0.5, 1.3, 4.0, 100.0] {
                out.clear();
                g.query(*q, r, &mut out);
                let mut seen = vec![false; pts.len()];
                for &i in &out {
                    assert!(!seen[i as usize], "duplicate");
                    seen[i as usize] = true;
                }
                for (i, p) in pts.iter().enumerate() {
                    let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                    if d <= r {
                        assert!(seen[i], "point {i} at {d} missing for r={r}");
                    }
                }
            }
        }
    }

    #[test]
    fn squared_bound_is_exact() {
        let mut s = 99u64;
        for k in 0..20_000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = if k % 2 == 0 {
                (s >> 11) as f64 / (1u64 << 53) as f64 * 20.0
            } else {
                [0.1, 0.3, 1.0, 1.5, 3.0, 7.0, 14.0][k % 7]
            };
            let b = squared_bound(r);
            let mut d2 = r * r;
            for _ in 0..8 {
                d2 = d2.next_down();
            }
            for _ in 0..16 {
                assert_eq!(d2.sqrt() < r, d2 < b, "r {r} d2 {d2}");
                d2 = d2.next_up();
            }
        }
        assert_eq!(squared_bound(0.0), 0.0);
        assert_eq!(squared_bound(-1.0), 0.0);
        assert!(squared_bound(f64::NAN).is_nan());
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let mut g = Grid2::with_capacity(4);
        g.rebuild(
            [
                [f64::NAN, 0.0],
                [1.0, f64::INFINITY],
                [0.0, 0.0],
                [0.0, 0.0],
            ]
            .into_iter(),
            0.0,
        );
        let mut out = Vec::with_capacity(4);
        g.query([0.0, 0.0], 1.0, &mut out);
        assert!(out.contains(&2) && out.contains(&3));
        g.rebuild(std::iter::empty(), 1.0);
        out.clear();
        g.query([0.0, 0.0], 1.0, &mut out);
        assert!(out.is_empty());
    }
}
