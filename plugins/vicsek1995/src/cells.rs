//! The agents sorted into row-major cells every step (a counting sort, O(N + cells), no
//! allocation), with their positions and velocities permuted into cell order: the agents of a
//! row of cells are contiguous, so a group of up to [`LANES`] consecutive agents of one row
//! finds every agent that may lie within `r_com` of any of them in a few contiguous runs (one
//! per row of its window).

use coflyers_abi::AgentObservation;

use coflyers_fastmath::{Level, Simd};

/// Lanes of the neighbour kernels: the agents of one group.
pub(crate) const LANES: usize = 8;

/// Columns per window reach: a window's x extent is the group's x range plus the reach on
/// either side, rounded out to cells of `reach / X_SPLIT`, so thin cells keep the rounding
/// small (at the price of more cells to count).
const X_SPLIT: f64 = 4.0;

/// Most cells per agent of capacity (the grid is coarsened beyond this).
const CELLS_PER_AGENT: usize = 8;

/// The window of a group: columns `c0..=c1` of rows `r0..=r1`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Window {
    c0: usize,
    c1: usize,
    /// First and last row.
    pub(crate) r0: usize,
    pub(crate) r1: usize,
}

/// Agents in cell order (row-major cells of `reach / X_SPLIT` × `reach`), rebuilt each step.
pub(crate) struct Cells {
    /// Horizontal positions (m) and velocities (m/s) in cell order, then [`LANES`] spare slots
    /// (vector loads of a short group stay in bounds).
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    /// `order[k]`: the agent index in sorted slot `k` (ascending within a cell).
    pub(crate) order: Vec<u32>,
    /// By agent index (scratch of the sort): positions (m) and cells.
    raw_x: Vec<f64>,
    raw_y: Vec<f64>,
    cell_of: Vec<u32>,
    /// `start[c]..start[c + 1]`: the slots of cell `c`; the extra last cell holds the agents
    /// whose position is not finite (part of no window: they see and are seen by no one).
    start: Vec<u32>,
    max_cells: usize,
    grid: Grid,
    /// Half-side of the window, m: `r_com` padded for rounding (see [`Cells::rebuild`]).
    reach_m: f64,
    /// Agents sorted by the last rebuild, and how many of them have a finite position.
    n: usize,
    finite: usize,
}

impl Cells {
    /// Buffers for up to `max_agents` agents (allocated here, never later).
    pub(crate) fn with_capacity(max_agents: usize) -> Self {
        let max_cells = (CELLS_PER_AGENT * max_agents + 64).min(1 << 30);
        let slots = max_agents + LANES;
        Self {
            x: vec![0.0; slots],
            y: vec![0.0; slots],
            vx: vec![0.0; slots],
            vy: vec![0.0; slots],
            order: vec![0; max_agents],
            raw_x: vec![0.0; max_agents],
            raw_y: vec![0.0; max_agents],
            cell_of: vec![0; max_agents],
            start: vec![0; max_cells + 2],
            max_cells,
            grid: Grid {
                lo_m: [0.0; 2],
                inv_cell_per_m: [1.0; 2],
                dims: [1; 2],
                last: [0.0; 2],
            },
            reach_m: 0.0,
            n: 0,
            finite: 0,
        }
    }

    /// Sorted slots `0..finite()` hold the agents with a finite position (the targets worth a
    /// search); the rest follow.
    pub(crate) fn finite(&self) -> usize {
        self.finite
    }

    /// Sorts `agents` (at most the capacity) into cells for windows of radius `r_m` ≥ 0.
    ///
    /// Exactness: the window of an agent at `x` spans the cells of `x − reach` to `x + reach`
    /// (same for y). The cell of a coordinate, `floor((v − lo)·inv)` clamped, is monotone in
    /// `v`, so an agent `j` outside the window has `x_j > fl(x + reach)` (or the mirror case),
    /// hence `x_j − x > reach − ε·(|x| + reach)`. With `reach = r·(1 + 1e-9) + 8ε·(M + r)`,
    /// `M` the largest coordinate magnitude, the rounded offset exceeds `r·(1 + 1e-10)`, its
    /// rounded square exceeds `squared_bound(r)`, and the exact range test would reject `j`:
    /// the windows hold every agent the test accepts.
    pub(crate) fn rebuild(&mut self, agents: &[AgentObservation], r_m: f64, simd: Simd) {
        match simd.level() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a `Simd` is only made for a level the CPU supports.
            Level::Avx512 => unsafe { self.rebuild_avx512(agents, r_m) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Level::Avx2 => unsafe { self.rebuild_avx2(agents, r_m) },
            Level::Scalar => self.rebuild_any(agents, r_m),
        }
    }

    /// [`Cells::rebuild`] compiled for AVX-512 (the element-wise passes vectorise).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn rebuild_avx512(&mut self, agents: &[AgentObservation], r_m: f64) {
        self.rebuild_any(agents, r_m);
    }

    /// [`Cells::rebuild`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn rebuild_avx2(&mut self, agents: &[AgentObservation], r_m: f64) {
        self.rebuild_any(agents, r_m);
    }

    /// The body of [`Cells::rebuild`] (integer and exact floating-point operations only, so
    /// every compilation gives the same result).
    #[inline(always)]
    fn rebuild_any(&mut self, agents: &[AgentObservation], r_m: f64) {
        let n = agents.len().min(self.order.len());
        self.n = n;
        for (i, a) in agents[..n].iter().enumerate() {
            self.raw_x[i] = a.position_m[0];
            self.raw_y[i] = a.position_m[1];
        }
        let (mut lo, mut hi) = bounds(&self.raw_x[..n], &self.raw_y[..n]);
        // No finite point (NaN corners): any grid will do.
        if lo[0].is_nan() {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let r = if r_m.is_finite() && r_m > 0.0 {
            r_m
        } else {
            0.0
        };
        let big = lo[0]
            .abs()
            .max(hi[0].abs())
            .max(lo[1].abs())
            .max(hi[1].abs());
        self.reach_m = r * (1.0 + 1e-9) + 8.0 * f64::EPSILON * (big + r);
        self.size_grid(lo, hi);
        self.sort(&agents[..n]);
    }

    /// Chooses cells of `reach / X_SPLIT` × `reach` over `lo..=hi`, doubled until they number
    /// at most `max_cells`.
    #[inline(always)]
    fn size_grid(&mut self, lo: [f64; 2], hi: [f64; 2]) {
        let reach = if self.reach_m > 0.0 {
            self.reach_m
        } else {
            1.0
        };
        let mut cell_m = [reach / X_SPLIT, reach];
        loop {
            let inv = [1.0 / cell_m[0], 1.0 / cell_m[1]];
            // `as` saturates (inf → usize::MAX, NaN → 0), so the product test stays sound; it
            // passes at the latest when the cells are infinite (inv = 0: one cell).
            let dims = [
                (((hi[0] - lo[0]) * inv[0]) as usize).saturating_add(1),
                (((hi[1] - lo[1]) * inv[1]) as usize).saturating_add(1),
            ];
            if dims[0].saturating_mul(dims[1]) <= self.max_cells {
                self.grid = Grid {
                    lo_m: lo,
                    inv_cell_per_m: inv,
                    dims,
                    last: [(dims[0] - 1) as f64, (dims[1] - 1) as f64],
                };
                return;
            }
            cell_m = [cell_m[0] * 2.0, cell_m[1] * 2.0];
        }
    }

    /// The counting sort: cell per agent, counts, running ends, then a reverse scatter that
    /// leaves `start[c]` at the beginning of cell `c` and keeps index order within each cell.
    #[inline(always)]
    fn sort(&mut self, agents: &[AgentObservation]) {
        let (n, g) = (agents.len(), self.grid);
        let cells = g.dims[0] * g.dims[1];
        let (xs, ys) = (&self.raw_x[..n], &self.raw_y[..n]);
        for ((c, &x), &y) in self.cell_of[..n].iter_mut().zip(xs).zip(ys) {
            let finite = x.is_finite() && y.is_finite();
            let cell = g.axis_cell(y, 1) * g.dims[0] + g.axis_cell(x, 0);
            *c = if finite { cell } else { cells } as u32;
        }
        let start = &mut self.start[..cells + 2];
        start.fill(0);
        for &c in &self.cell_of[..n] {
            // SAFETY: c ≤ cells < start.len() (a clamped cell of the grid, or `cells`).
            unsafe { *start.get_unchecked_mut(c as usize) += 1 };
        }
        // Running ends, the total kept in a register (not reloaded from the previous slot).
        let mut end = 0;
        for c in start[..=cells].iter_mut() {
            end += *c;
            *c = end;
        }
        self.finite = start[cells - 1] as usize;
        start[cells + 1] = n as u32;
        start[cells] = n as u32;
        let (x, y, vx, vy) = (&mut self.x, &mut self.y, &mut self.vx, &mut self.vy);
        let order = &mut self.order;
        assert!(x.len() >= n && y.len() >= n && vx.len() >= n && vy.len() >= n);
        assert!(order.len() >= n && self.raw_x.len() >= n && self.raw_y.len() >= n);
        for (i, (&c, a)) in self.cell_of[..n].iter().zip(agents).enumerate().rev() {
            // SAFETY: c ≤ cells < start.len(), as above.
            let slot = unsafe { start.get_unchecked_mut(c as usize) };
            *slot -= 1;
            let k = *slot as usize;
            // SAFETY: k < n (asserted lengths ≥ n): after the running ends, start[c] is the end
            // of cell c (≤ n), and each of the cell's count[c] agents takes one slot below it,
            // so every k lies in the cell's own range begin(c)..end(c) ⊆ 0..n; i < n too.
            unsafe {
                *x.get_unchecked_mut(k) = *self.raw_x.get_unchecked(i);
                *y.get_unchecked_mut(k) = *self.raw_y.get_unchecked(i);
                *vx.get_unchecked_mut(k) = a.velocity_mps[0];
                *vy.get_unchecked_mut(k) = a.velocity_mps[1];
                *order.get_unchecked_mut(k) = i as u32;
            }
        }
    }

    /// Rows of the grid.
    #[inline(always)]
    pub(crate) fn rows(&self) -> usize {
        self.grid.dims[1]
    }

    /// The sorted slots of row `row` (`row < rows()`): agents with a finite position only.
    #[inline(always)]
    pub(crate) fn row_slots(&self, row: usize) -> (usize, usize) {
        let nx = self.grid.dims[0];
        (
            self.start[row * nx] as usize,
            self.start[(row + 1) * nx] as usize,
        )
    }

    /// The window of the agents in slots `g0..g1` (non-empty, finite positions): the cells
    /// that overlap `[min x − reach, max x + reach] × [min y − reach, max y + reach]`, which
    /// hold every agent within `r_com` of any of them (see [`Cells::rebuild`]).
    #[inline(always)]
    pub(crate) fn window(&self, g0: usize, g1: usize) -> Window {
        let (mut x0, mut x1) = (self.x[g0], self.x[g0]);
        let (mut y0, mut y1) = (self.y[g0], self.y[g0]);
        for k in g0 + 1..g1 {
            x0 = x0.min(self.x[k]);
            x1 = x1.max(self.x[k]);
            y0 = y0.min(self.y[k]);
            y1 = y1.max(self.y[k]);
        }
        self.window_of([x0, y0], [x1, y1])
    }

    /// [`Cells::window`] from the group's lower and upper corners (m), however found (minima
    /// and maxima are exact).
    #[inline(always)]
    pub(crate) fn window_of(&self, lo_m: [f64; 2], hi_m: [f64; 2]) -> Window {
        let (r, g) = (self.reach_m, &self.grid);
        Window {
            c0: g.axis_cell(lo_m[0] - r, 0),
            c1: g.axis_cell(hi_m[0] + r, 0),
            r0: g.axis_cell(lo_m[1] - r, 1),
            r1: g.axis_cell(hi_m[1] + r, 1),
        }
    }

    /// The run of sorted slots of the window `w` in row `row` (`w.r0 ≤ row ≤ w.r1`).
    #[inline(always)]
    pub(crate) fn run(&self, w: &Window, row: usize) -> (usize, usize) {
        let base = row * self.grid.dims[0];
        (
            self.start[base + w.c0] as usize,
            self.start[base + w.c1 + 1] as usize,
        )
    }

    /// Agents sorted by the last rebuild.
    pub(crate) fn len(&self) -> usize {
        self.n
    }
}

/// The lower and upper corners of the points (`xs[i]`, `ys[i]`) whose coordinates are both
/// finite (NaN corners if there are none). Minima and maxima are taken on order-preserving
/// integer keys of the doubles ([`order_key`]): exact, and integer reductions vectorise.
#[inline(always)]
fn bounds(xs: &[f64], ys: &[f64]) -> ([f64; 2], [f64; 2]) {
    const ABS: u64 = !(1 << 63);
    const INF: u64 = 0x7ff0_0000_0000_0000;
    let (mut lo, mut hi) = ([u64::MAX; 2], [0u64; 2]);
    for (&x, &y) in xs.iter().zip(ys) {
        let (bx, by) = (x.to_bits(), y.to_bits());
        let finite = (bx & ABS) < INF && (by & ABS) < INF;
        let (kx, ky) = (order_key(bx), order_key(by));
        lo[0] = lo[0].min(if finite { kx } else { u64::MAX });
        lo[1] = lo[1].min(if finite { ky } else { u64::MAX });
        hi[0] = hi[0].max(if finite { kx } else { 0 });
        hi[1] = hi[1].max(if finite { ky } else { 0 });
    }
    if lo[0] > hi[0] {
        return ([f64::NAN; 2], [f64::NAN; 2]);
    }
    (lo.map(from_order_key), hi.map(from_order_key))
}

/// The bits of a double mapped so that unsigned integer order is the numeric order (−0 just
/// below +0): the sign bit set for positive values, every bit flipped for negative ones.
#[inline(always)]
fn order_key(bits: u64) -> u64 {
    bits ^ (((bits as i64 >> 63) as u64) | (1 << 63))
}

/// The inverse of [`order_key`].
#[inline(always)]
fn from_order_key(key: u64) -> f64 {
    let bits = if key >> 63 == 1 {
        key & !(1 << 63)
    } else {
        !key
    };
    f64::from_bits(bits)
}

/// The cell grid of one rebuild.
#[derive(Clone, Copy)]
struct Grid {
    /// Lower corner, m.
    lo_m: [f64; 2],
    /// Inverse cell sizes, 1/m.
    inv_cell_per_m: [f64; 2],
    /// Columns and rows.
    dims: [usize; 2],
    /// The last column and row, as doubles.
    last: [f64; 2],
}

impl Grid {
    /// Column (`k = 0`) or row (`k = 1`) of coordinate `v`: monotone in `v`, clamped to the grid.
    #[inline(always)]
    fn axis_cell(&self, v: f64, k: usize) -> usize {
        // Clamped first (`max` maps NaN to 0), so the truncation below is in range; clamping
        // and truncating are both monotone.
        let f = ((v - self.lo_m[k]) * self.inv_cell_per_m[k])
            .max(0.0)
            .min(self.last[k]);
        // SAFETY: 0 ≤ f ≤ dims − 1 < 2^31 (dims ≤ max_cells), not NaN.
        (unsafe { f.to_int_unchecked::<i32>() }) as usize
    }
}
