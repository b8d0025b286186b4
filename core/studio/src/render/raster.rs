//! An indexed-colour canvas (one palette index a pixel, as a GIF frame holds) with the few
//! primitives the views draw: lines, discs, filled triangles and rectangles, text.

use super::font;

/// The fixed palette: 64 RGB entries (a GIF's global colour table).
pub mod palette {
    pub const BG: u8 = 0;
    pub const GRID: u8 = 1;
    pub const AXIS: u8 = 2;
    pub const TEXT: u8 = 3;
    pub const ARENA: u8 = 4;
    /// 16 obstacle shades, dark to light.
    pub const OBSTACLE: u8 = 5;
    /// 16 terrain shades, low to high.
    pub const TERRAIN: u8 = 21;
    /// 8 drone colours.
    pub const DRONE: u8 = 37;
    /// 8 trail colours (lighter drone colours).
    pub const TRAIL: u8 = 45;
    pub const SHADES: u8 = 16;
    pub const HUES: u8 = 8;

    const HUE_RGB: [[u8; 3]; 8] = [
        [31, 119, 180],
        [214, 39, 40],
        [44, 160, 44],
        [255, 127, 14],
        [148, 103, 189],
        [23, 190, 207],
        [227, 119, 194],
        [140, 86, 75],
    ];

    fn mix(a: [u8; 3], b: [u8; 3], t: f64) -> [u8; 3] {
        [0, 1, 2].map(|k| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * t).round() as u8)
    }

    /// The 64 × RGB table.
    pub fn rgb() -> Vec<u8> {
        let mut p: Vec<[u8; 3]> = vec![
            [250, 251, 253],
            [224, 228, 236],
            [120, 126, 138],
            [28, 30, 40],
            [70, 76, 92],
        ];
        for k in 0..SHADES {
            p.push(mix([62, 72, 94], [206, 214, 228], k as f64 / 15.0));
        }
        for k in 0..SHADES {
            p.push(mix([84, 122, 74], [214, 196, 156], k as f64 / 15.0));
        }
        p.extend(HUE_RGB);
        p.extend(HUE_RGB.map(|c| mix(c, [250, 251, 253], 0.55)));
        p.resize(64, [0, 0, 0]);
        p.into_iter().flatten().collect()
    }
}

/// A `width × height` canvas of palette indices, row-major from the top.
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub px: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with the background.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            px: vec![palette::BG; width * height],
        }
    }

    /// Fills everything with `c`.
    pub fn clear(&mut self, c: u8) {
        self.px.fill(c);
    }

    /// Sets one pixel (outside the canvas: nothing).
    pub fn set(&mut self, x: i32, y: i32, c: u8) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.px[y as usize * self.width + x as usize] = c;
        }
    }

    /// The pixel at (x, y).
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.px[y * self.width + x]
    }

    /// A one-pixel line (DDA); endpoints far outside are clipped to a bounded walk.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], c: u8) {
        if !(a.iter().chain(&b).all(|v| v.is_finite())) {
            return;
        }
        let lim = (self.width + self.height) as f64 * 4.0;
        let (a, b) = (a.map(|v| v.clamp(-lim, lim)), b.map(|v| v.clamp(-lim, lim)));
        let n = (b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil().max(1.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let x = a[0] + (b[0] - a[0]) * t;
            let y = a[1] + (b[1] - a[1]) * t;
            self.set(x.round() as i32, y.round() as i32, c);
        }
    }

    /// A filled disc of radius `r` px.
    pub fn disc(&mut self, centre: [f64; 2], r: f64, c: u8) {
        if !centre.iter().all(|v| v.is_finite()) {
            return;
        }
        let (cx, cy) = (centre[0], centre[1]);
        let ri = r.ceil() as i32;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if (dx * dx + dy * dy) as f64 <= r * r + 0.5 {
                    self.set(cx.round() as i32 + dx, cy.round() as i32 + dy, c);
                }
            }
        }
    }

    /// A filled axis-aligned rectangle, corners included.
    pub fn rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: u8) {
        let (xa, xb) = (x0.min(x1).max(0), x0.max(x1).min(self.width as i32 - 1));
        let (ya, yb) = (y0.min(y1).max(0), y0.max(y1).min(self.height as i32 - 1));
        for y in ya..=yb {
            for x in xa..=xb {
                self.px[y as usize * self.width + x as usize] = c;
            }
        }
    }

    /// A filled triangle (pixel centres inside, either winding).
    pub fn triangle(&mut self, p: [[f64; 2]; 3], c: u8) {
        if !p.iter().flatten().all(|v| v.is_finite()) {
            return;
        }
        let min_x = p
            .iter()
            .map(|q| q[0])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as i32;
        let max_x = p
            .iter()
            .map(|q| q[0])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(self.width as f64 - 1.0) as i32;
        let min_y = p
            .iter()
            .map(|q| q[1])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as i32;
        let max_y = p
            .iter()
            .map(|q| q[1])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(self.height as f64 - 1.0) as i32;
        let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
            (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        };
        let area = edge(p[0], p[1], p[2][0], p[2][1]);
        if area.abs() < 1e-9 {
            self.line(p[0], p[1], c);
            self.line(p[1], p[2], c);
            return;
        }
        for y in min_y..=max_y {
            for x in min_x..=max_x {
                let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
                let w = [
                    edge(p[1], p[2], fx, fy),
                    edge(p[2], p[0], fx, fy),
                    edge(p[0], p[1], fx, fy),
                ];
                let inside = if area > 0.0 {
                    w.iter().all(|&v| v >= 0.0)
                } else {
                    w.iter().all(|&v| v <= 0.0)
                };
                if inside {
                    self.px[y as usize * self.width + x as usize] = c;
                }
            }
        }
    }

    /// Text at (x, y), top left, `scale`× the 5×7 font.
    pub fn text(&mut self, text: &str, x: i32, y: i32, scale: i32, c: u8) {
        font::draw(text, x, y, scale, &mut |px, py| self.set(px, py, c));
    }

    /// Copies `other` into this canvas with its top left at (x0, y0).
    pub fn blit(&mut self, other: &Canvas, x0: usize, y0: usize) {
        for y in 0..other.height.min(self.height.saturating_sub(y0)) {
            let w = other.width.min(self.width.saturating_sub(x0));
            let dst = (y0 + y) * self.width + x0;
            self.px[dst..dst + w].copy_from_slice(&other.px[y * other.width..y * other.width + w]);
        }
    }
}
