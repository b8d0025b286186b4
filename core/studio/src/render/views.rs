//! The two panels of a frame: the top view (x right, y up) and an orthographic 3-D view from
//! MATLAB's default direction (azimuth −37.5°, elevation 30°), as the original's figures.

use super::raster::{Canvas, palette};
use super::run_data::RunData;

/// Margin around the plotted area, px.
const MARGIN_PX: f64 = 34.0;
/// Azimuth and elevation of the 3-D view, degrees (MATLAB's `view(3)`).
const AZIMUTH_DEG: f64 = -37.5;
const ELEVATION_DEG: f64 = 30.0;

/// The bounding box drawn: the arena where finite, else the data's extent (with a margin).
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

impl Bounds {
    /// Bounds of the run: arena axes with a range, data extent on the others.
    pub fn of(run: &RunData) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &run.positions_m {
            for k in 0..3 {
                if p[k].is_finite() {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        for f in &run.faces {
            for v in [f.a_m, f.b_m, f.c_m] {
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
        }
        for k in 0..3 {
            let (a, b) = (run.arena.min_m[k], run.arena.max_m[k]);
            if a.is_finite() && b.is_finite() && b > a {
                lo[k] = a;
                hi[k] = b;
            } else if !(lo[k].is_finite() && hi[k].is_finite()) {
                lo[k] = 0.0;
                hi[k] = 1.0;
            } else {
                let pad = ((hi[k] - lo[k]) * 0.05).max(0.5);
                lo[k] -= pad;
                hi[k] += pad;
            }
        }
        lo[2] = lo[2].min(0.0);
        Self {
            min_m: lo,
            max_m: hi,
        }
    }
}

/// An affine map from a 2-D plane (metres) to pixels with equal scale on both axes.
#[derive(Clone, Copy, Debug)]
struct Fit {
    scale: f64,
    offset: [f64; 2],
}

impl Fit {
    fn new(lo: [f64; 2], hi: [f64; 2], size: [f64; 2]) -> Self {
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let avail = [size[0] - 2.0 * MARGIN_PX, size[1] - 2.0 * MARGIN_PX];
        let scale = (avail[0] / span[0]).min(avail[1] / span[1]);
        let used = [span[0] * scale, span[1] * scale];
        // Screen y grows downwards: flip the plane's vertical axis.
        let offset = [
            MARGIN_PX + (avail[0] - used[0]) / 2.0 - lo[0] * scale,
            MARGIN_PX + (avail[1] - used[1]) / 2.0 + hi[1] * scale,
        ];
        Self { scale, offset }
    }

    fn px(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.offset[0] + p[0] * self.scale,
            self.offset[1] - p[1] * self.scale,
        ]
    }
}

/// A "nice" grid step (1, 2 or 5 × 10^k) giving about 5 lines over `span`.
fn nice_step(span: f64) -> f64 {
    let raw = (span / 5.0).max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

fn label(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The shade index of a face lit from above-front (Lambert, with an ambient part).
fn shade(normal: [f64; 3]) -> u8 {
    let l = [0.32, -0.48, 0.82];
    let d = (normal[0] * l[0] + normal[1] * l[1] + normal[2] * l[2]).abs();
    let i = (0.3 + 0.7 * d).clamp(0.0, 1.0);
    palette::OBSTACLE + ((i * (palette::SHADES - 1) as f64).round() as u8).min(palette::SHADES - 1)
}

fn terrain_shade(h: f64, lo: f64, hi: f64) -> u8 {
    let t = if hi > lo { (h - lo) / (hi - lo) } else { 0.5 };
    palette::TERRAIN + ((t.clamp(0.0, 1.0) * (palette::SHADES - 1) as f64).round() as u8)
}

/// The static parts of a panel, drawn once and copied under every frame.
pub struct Panel {
    pub background: Canvas,
    project: Box<dyn Fn([f64; 3]) -> [f64; 2] + Send + Sync>,
}

impl Panel {
    /// The top view of `run` in a `size × size` panel.
    pub fn top(run: &RunData, b: &Bounds, size: usize) -> Self {
        let fit = Fit::new(
            [b.min_m[0], b.min_m[1]],
            [b.max_m[0], b.max_m[1]],
            [size as f64; 2],
        );
        let mut c = Canvas::new(size, size);
        let proj = move |p: [f64; 3]| fit.px([p[0], p[1]]);
        if let Some(t) = &run.terrain {
            let (lo, hi) = t.height_range_m().unwrap_or((0.0, 1.0));
            for r in 0..t.rows {
                for col in 0..t.cols {
                    let [x, y] = t.cell_position_m(r, col);
                    let (hx, hy) = (t.cell_m[0] / 2.0, t.cell_m[1] / 2.0);
                    let a = fit.px([x - hx, y - hy]);
                    let z = fit.px([x + hx, y + hy]);
                    c.rect(
                        a[0].round() as i32,
                        a[1].round() as i32,
                        z[0].round() as i32,
                        z[1].round() as i32,
                        terrain_shade(t.height_m(r, col), lo, hi),
                    );
                }
            }
        }
        grid_2d(
            &mut c,
            &fit,
            [b.min_m[0], b.min_m[1]],
            [b.max_m[0], b.max_m[1]],
            ["x/m", "y/m"],
        );
        let mut faces: Vec<_> = run.faces.iter().collect();
        faces.sort_by(|f, g| max_z(f).total_cmp(&max_z(g)));
        for f in faces {
            c.triangle([proj(f.a_m), proj(f.b_m), proj(f.c_m)], shade(f.normal));
        }
        Self {
            background: c,
            project: Box::new(proj),
        }
    }

    /// The 3-D view of `run` in a `size × size` panel.
    pub fn three_d(run: &RunData, b: &Bounds, size: usize) -> Self {
        let (az, el) = (AZIMUTH_DEG.to_radians(), ELEVATION_DEG.to_radians());
        let plane = move |p: [f64; 3]| {
            let h = p[0] * az.cos() + p[1] * az.sin();
            let back = -p[0] * az.sin() + p[1] * az.cos();
            [h, p[2] * el.cos() + back * el.sin()]
        };
        let depth = move |p: [f64; 3]| {
            let back = -p[0] * az.sin() + p[1] * az.cos();
            -back * el.cos() + p[2] * el.sin()
        };
        let corners: Vec<[f64; 3]> = (0..8)
            .map(|k| {
                [0, 1, 2].map(|a| {
                    if k >> a & 1 == 1 {
                        b.max_m[a]
                    } else {
                        b.min_m[a]
                    }
                })
            })
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for q in corners.iter().map(|&p| plane(p)) {
            lo = [lo[0].min(q[0]), lo[1].min(q[1])];
            hi = [hi[0].max(q[0]), hi[1].max(q[1])];
        }
        let fit = Fit::new(lo, hi, [size as f64; 2]);
        let proj = move |p: [f64; 3]| fit.px(plane(p));
        let mut c = Canvas::new(size, size);
        floor_grid(&mut c, &proj, b);
        // Terrain cells and obstacle faces, far to near (painter's algorithm).
        let mut tris: Vec<([[f64; 3]; 3], u8)> = Vec::new();
        if let Some(t) = &run.terrain {
            let (zlo, zhi) = t.height_range_m().unwrap_or((0.0, 1.0));
            for r in 0..t.rows.saturating_sub(1) {
                for col in 0..t.cols.saturating_sub(1) {
                    let v = |rr: usize, cc: usize| {
                        let [x, y] = t.cell_position_m(rr, cc);
                        [x, y, t.height_m(rr, cc)]
                    };
                    let (p00, p01, p10, p11) =
                        (v(r, col), v(r, col + 1), v(r + 1, col), v(r + 1, col + 1));
                    let s = terrain_shade((p00[2] + p11[2]) / 2.0, zlo, zhi);
                    tris.push(([p00, p01, p11], s));
                    tris.push(([p00, p11, p10], s));
                }
            }
        }
        tris.extend(
            run.faces
                .iter()
                .map(|f| ([f.a_m, f.b_m, f.c_m], shade(f.normal))),
        );
        let centre_depth = |t: &[[f64; 3]; 3]| (depth(t[0]) + depth(t[1]) + depth(t[2])) / 3.0;
        tris.sort_by(|a, b| centre_depth(&a.0).total_cmp(&centre_depth(&b.0)));
        for (t, s) in &tris {
            c.triangle([proj(t[0]), proj(t[1]), proj(t[2])], *s);
        }
        Self {
            background: c,
            project: Box::new(proj),
        }
    }

    /// The pixel of a point.
    pub fn px(&self, p: [f64; 3]) -> [f64; 2] {
        (self.project)(p)
    }
}

fn max_z(f: &coflyers_abi::Face) -> f64 {
    f.a_m[2].max(f.b_m[2]).max(f.c_m[2])
}

fn grid_2d(c: &mut Canvas, fit: &Fit, lo: [f64; 2], hi: [f64; 2], names: [&str; 2]) {
    for axis in 0..2 {
        let step = nice_step(hi[axis] - lo[axis]);
        let mut v = (lo[axis] / step).ceil() * step;
        while v <= hi[axis] + 1e-9 {
            let (a, b) = if axis == 0 {
                ([v, lo[1]], [v, hi[1]])
            } else {
                ([lo[0], v], [hi[0], v])
            };
            let (pa, pb) = (fit.px(a), fit.px(b));
            c.line(pa, pb, palette::GRID);
            let text = label(v);
            if axis == 0 {
                c.text(
                    &text,
                    (pa[0] - super::font::width(&text, 1) as f64 / 2.0) as i32,
                    pa[1] as i32 + 5,
                    1,
                    palette::AXIS,
                );
            } else {
                c.text(
                    &text,
                    pa[0] as i32 - super::font::width(&text, 1) - 4,
                    pa[1] as i32 - 3,
                    1,
                    palette::AXIS,
                );
            }
            v += step;
        }
    }
    let corners = [
        fit.px(lo),
        fit.px([hi[0], lo[1]]),
        fit.px(hi),
        fit.px([lo[0], hi[1]]),
    ];
    for k in 0..4 {
        c.line(corners[k], corners[(k + 1) % 4], palette::ARENA);
    }
    let br = corners[1];
    c.text(
        names[0],
        br[0] as i32 - 18,
        br[1] as i32 + 16,
        1,
        palette::AXIS,
    );
    let tl = corners[3];
    c.text(
        names[1],
        tl[0] as i32 - 30,
        tl[1] as i32 - 12,
        1,
        palette::AXIS,
    );
}

fn floor_grid(c: &mut Canvas, proj: &dyn Fn([f64; 3]) -> [f64; 2], b: &Bounds) {
    let z = b.min_m[2];
    for axis in 0..2 {
        let step = nice_step(b.max_m[axis] - b.min_m[axis]);
        let mut v = (b.min_m[axis] / step).ceil() * step;
        while v <= b.max_m[axis] + 1e-9 {
            let (p, q) = if axis == 0 {
                ([v, b.min_m[1], z], [v, b.max_m[1], z])
            } else {
                ([b.min_m[0], v, z], [b.max_m[0], v, z])
            };
            c.line(proj(p), proj(q), palette::GRID);
            v += step;
        }
    }
    // The box's edges.
    for k in 0..8usize {
        for a in 0..3 {
            if k >> a & 1 == 0 {
                let j = k | 1 << a;
                let corner = |m: usize| {
                    [0, 1, 2].map(|d| {
                        if m >> d & 1 == 1 {
                            b.max_m[d]
                        } else {
                            b.min_m[d]
                        }
                    })
                };
                c.line(proj(corner(k)), proj(corner(j)), palette::ARENA);
            }
        }
    }
}
