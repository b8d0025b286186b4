//! Candidate faces of parallel rays: the triangles projected along one direction and bucketed in
//! a 2-D grid, so that a parity ray visits the faces over its own cell instead of the whole mesh.
//!
//! This made orienting a mesh with many patches (a triangle soup, an unwelded export)
//! near-linear: every patch casts its rays through a grid cell, not through all F faces. The
//! grid only filters: each candidate is still tested exactly, and the projected boxes are grown
//! by a small slack so that rounding never drops a face the exact test would hit.

use crate::math::{V3, cross, dot, normalize};

use super::stl::Triangle;

/// Most cells one face is listed in; a larger face goes to the list every ray checks (a mesh of
/// many huge overlapping faces is as slow as before, but any ray crosses them all anyway).
const MAX_CELLS_PER_FACE: usize = 64;
/// Relative growth of each projected box (of the whole projection's extent).
const SLACK: f64 = 1e-7;

/// The faces of a mesh seen along `dir`.
pub(crate) struct RayGrid {
    u: V3,
    v: V3,
    dir: V3,
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// `cell_start[c]..cell_start[c + 1]` indexes `faces` for cell c.
    cell_start: Vec<u32>,
    faces: Vec<u32>,
    /// Faces too large for the grid: candidates of every ray.
    big: Vec<u32>,
    /// Per face, its largest coordinate along `dir` (a ray starting beyond it cannot hit it).
    far: Vec<f64>,
}

impl RayGrid {
    /// Buckets `tris` for rays along `dir` (a unit vector).
    pub(crate) fn new(tris: &[Triangle], dir: V3) -> Self {
        let helper = if dir[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let u = normalize(cross(dir, helper));
        let v = cross(dir, u);
        let boxes: Vec<[f64; 4]> = tris
            .iter()
            .map(|t| {
                let (pu, pv) = (t.map(|x| dot(x, u)), t.map(|x| dot(x, v)));
                [min3(pu), min3(pv), max3(pu), max3(pv)]
            })
            .collect();
        let far = tris.iter().map(|t| max3(t.map(|x| dot(x, dir)))).collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for b in boxes.iter().filter(|b| b.iter().all(|x| x.is_finite())) {
            lo = [lo[0].min(b[0]), lo[1].min(b[1])];
            hi = [hi[0].max(b[2]), hi[1].max(b[3])];
        }
        let mut grid = RayGrid {
            u,
            v,
            dir,
            origin: [0.0; 2],
            cell: f64::INFINITY,
            nx: 1,
            ny: 1,
            cell_start: Vec::new(),
            faces: Vec::new(),
            big: Vec::new(),
            far,
        };
        grid.size(lo, hi, tris.len());
        grid.fill(&boxes, lo, hi);
        grid
    }

    /// About one cell per face over the projection's bounding box.
    fn size(&mut self, lo: [f64; 2], hi: [f64; 2], faces: usize) {
        let span = [hi[0] - lo[0], hi[1] - lo[1]];
        if !(span[0].is_finite() && span[1].is_finite()) || faces == 0 {
            return;
        }
        let area = (span[0] * span[1]).max(f64::MIN_POSITIVE);
        let mut cell = (area / faces as f64)
            .sqrt()
            .max(span[0].max(span[1]) / 4096.0);
        if cell.is_nan() || cell <= 0.0 {
            cell = 1.0;
        }
        self.origin = lo;
        self.cell = cell;
        self.nx = ((span[0] / cell) as usize + 1).min(4096);
        self.ny = ((span[1] / cell) as usize + 1).min(4096);
    }

    /// Lists each face in the cells its grown box overlaps (counting sort, two passes).
    fn fill(&mut self, boxes: &[[f64; 4]], lo: [f64; 2], hi: [f64; 2]) {
        let grow = SLACK * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.0);
        let ranges: Vec<Option<[usize; 4]>> = boxes
            .iter()
            .map(|b| {
                let (x0, y0) = (self.axis(b[0] - grow, 0), self.axis(b[1] - grow, 1));
                let (x1, y1) = (self.axis(b[2] + grow, 0), self.axis(b[3] + grow, 1));
                let finite = b.iter().all(|x| x.is_finite());
                let cells = (x1 - x0 + 1) * (y1 - y0 + 1);
                (finite && cells <= MAX_CELLS_PER_FACE).then_some([x0, y0, x1, y1])
            })
            .collect();
        let cells = self.nx * self.ny;
        let mut count = vec![0u32; cells + 1];
        for r in ranges.iter().flatten() {
            for_cells(*r, self.nx, |c| count[c + 1] += 1);
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut cursor = count.clone();
        self.faces = vec![0; count[cells] as usize];
        for (k, r) in ranges.iter().enumerate() {
            match r {
                Some(r) => for_cells(*r, self.nx, |c| {
                    self.faces[cursor[c] as usize] = k as u32;
                    cursor[c] += 1;
                }),
                None => self.big.push(k as u32),
            }
        }
        self.cell_start = count;
    }

    fn axis(&self, x: f64, k: usize) -> usize {
        let n = if k == 0 { self.nx } else { self.ny };
        let f = (x - self.origin[k]) / self.cell;
        if f.is_nan() || f <= 0.0 {
            0
        } else {
            (f as usize).min(n - 1)
        }
    }

    /// Calls `visit` with every face a ray from `p` along the grid's direction may cross.
    pub(crate) fn candidates(&self, p: V3, mut visit: impl FnMut(usize)) {
        let along = dot(p, self.dir);
        let mut check = |k: u32| {
            // With a relative slack for rounding; a NaN keeps the face a candidate.
            let far = self.far[k as usize];
            let gap = along - far;
            if gap.is_nan() || gap <= SLACK * (along.abs() + far.abs()) {
                visit(k as usize);
            }
        };
        self.big.iter().for_each(|&k| check(k));
        if self.cell_start.is_empty() {
            return;
        }
        let c = self.axis(dot(p, self.v), 1) * self.nx + self.axis(dot(p, self.u), 0);
        let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
        self.faces[s..e].iter().for_each(|&k| check(k));
    }
}

/// Visits the cells of `[x0, y0, x1, y1]` in a grid `nx` wide.
fn for_cells([x0, y0, x1, y1]: [usize; 4], nx: usize, mut visit: impl FnMut(usize)) {
    for y in y0..=y1 {
        for x in x0..=x1 {
            visit(y * nx + x);
        }
    }
}

fn min3(x: [f64; 3]) -> f64 {
    x[0].min(x[1]).min(x[2])
}

fn max3(x: [f64; 3]) -> f64 {
    x[0].max(x[1]).max(x[2])
}
