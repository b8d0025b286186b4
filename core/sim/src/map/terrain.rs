//! The elevation map (the original's `get_terrain`, §5.4): a 16-bit grey PNG, or a built-in
//! procedural canyon, turned into heights `h = (pixel − 32768)·dz + z0`.
//!
//! Cell (r, c), 1-based as in the original, sits at `(c·dx + x0, r·dy + y0)`: rows follow +y
//! (the image's first row is the southern edge), columns +x. Here indices are 0-based, so cell
//! (r, c) sits at `((c + 1)·dx + x0, (r + 1)·dy + y0)`, as [`TerrainView`] documents.
//!
//! # The built-in canyon
//! `builtin = "canyon"` generates a `rows × cols` image of 16-bit pixels (then the same height
//! formula applies, so `position_m` and `scale` mean what they mean for a PNG). With 0-based
//! (r, c), u = c / max(cols − 1, 1), v = r / max(rows − 1, 1):
//! * centre line of the canyon: v_c(u) = 0.56 + 0.12·sin(3π·(u − 0.07));
//! * normalised distance from it: s = |v − v_c(u)| / 0.2;
//! * wall profile: w = smoothstep(0.45, 1, s), smoothstep(a, b, x) = t²(3 − 2t) with
//!   t = clamp((x − a)/(b − a), 0, 1) (0 on the floor, 1 on the plateau);
//! * ripple: q = sin(2π·9u)·sin(2π·6v);
//! * pixel = round(24484 + 17000·w + 400·q).
//!
//! With `position_m = [−236, −185, 122.84]` and `scale = [1, 1, 0.01]` (the original's
//! `parameters_terrain.xml`) and 321 × 515 cells (the size of its `canyon_snow_sub.png`), the
//! floor lies at 40 ± 4 m, the plateau at 210 ± 4 m, and the canyon is about 85 m wide at 100 m,
//! meandering from x = −236 to 280 through the original's start area around (−200, −5).

use std::f64::consts::PI;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use coflyers_abi::env::TerrainView;
use thiserror::Error;

use crate::math::V3;

/// Names accepted by `builtin = "…"`.
pub const BUILTIN_NAMES: [&str; 1] = ["canyon"];

/// Most cells of a terrain (4096 × 4096; the original's canyon has 321 × 515). A PNG's declared
/// size is checked against it before any pixel is decoded: a few hundred KB of compressed file
/// can declare 20000 × 20000 pixels (4.8 GB once decoded into heights).
pub const MAX_TERRAIN_CELLS: usize = 4096 * 4096;

/// Pixel value of height z0 (the original's offset).
const PIXEL_ZERO: f64 = 32768.0;

/// A terrain that cannot be loaded or generated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TerrainError {
    /// The PNG cannot be opened or decoded.
    #[error("map.terrain.png {}: {message}", file.display())]
    Read { file: PathBuf, message: String },
    /// The PNG is not a 16-bit greyscale image.
    #[error(
        "map.terrain.png {}: is a {bits}-bit {color} image; the terrain must be 16-bit greyscale",
        file.display()
    )]
    Format {
        file: PathBuf,
        bits: u8,
        color: &'static str,
    },
    /// `builtin = "<name>"` is not a built-in terrain.
    #[error("map.terrain.builtin: no built-in terrain `{0}` (built in: canyon)")]
    Builtin(String),
    /// A size with no cells, or too many.
    #[error(
        "map.terrain: {rows} × {cols} cells; both must be in 1..=65535 and the product at most {MAX_TERRAIN_CELLS}"
    )]
    Size { rows: usize, cols: usize },
    /// A non-finite position, or a non-finite or non-positive cell size.
    #[error("map.terrain.{field}: {value:?} must be finite (and the cell sizes dx, dy, dz > 0)")]
    Geometry { field: &'static str, value: V3 },
}

/// A row-major elevation map, heights in metres (row index follows +y, column +x).
#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    heights_m: Vec<f64>,
    rows: usize,
    cols: usize,
    origin_m: V3,
    cell_m: V3,
}

impl Terrain {
    /// Heights from 16-bit pixels (row-major, `rows × cols`): `(pixel − 32768)·dz + z0`, with
    /// `position_m = (x0, y0, z0)` and `scale = (dx, dy, dz)`.
    pub fn from_pixels(
        rows: usize,
        cols: usize,
        pixels: &[u16],
        position_m: V3,
        scale: V3,
    ) -> Result<Terrain, TerrainError> {
        check_geometry(rows, cols, position_m, scale)?;
        assert_eq!(pixels.len(), rows * cols, "one pixel per cell");
        let heights_m = pixels
            .iter()
            .map(|&p| (f64::from(p) - PIXEL_ZERO) * scale[2] + position_m[2])
            .collect();
        Ok(Terrain {
            heights_m,
            rows,
            cols,
            origin_m: position_m,
            cell_m: scale,
        })
    }

    /// Reads a 16-bit greyscale PNG (the original's `imread` of `png`); any other colour type
    /// or bit depth is an error naming the file and what it is.
    pub fn from_png(path: &Path, position_m: V3, scale: V3) -> Result<Terrain, TerrainError> {
        let read_err = |message: String| TerrainError::Read {
            file: path.to_path_buf(),
            message,
        };
        let file = File::open(path).map_err(|e| read_err(e.to_string()))?;
        let mut decoder = png::Decoder::new(BufReader::new(file));
        decoder.set_transformations(png::Transformations::IDENTITY);
        let mut reader = decoder.read_info().map_err(|e| read_err(e.to_string()))?;
        let info = reader.info();
        let (color, depth) = (info.color_type, info.bit_depth);
        if color != png::ColorType::Grayscale || depth != png::BitDepth::Sixteen {
            return Err(TerrainError::Format {
                file: path.to_path_buf(),
                bits: depth as u8,
                color: color_name(color),
            });
        }
        let (cols, rows) = (info.width as usize, info.height as usize);
        check_geometry(rows, cols, position_m, scale)?;
        let mut buf = vec![0u8; reader.output_buffer_size()];
        let frame = reader
            .next_frame(&mut buf)
            .map_err(|e| read_err(e.to_string()))?;
        let bytes = &buf[..frame.buffer_size()];
        let line = frame.line_size;
        let mut pixels = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            let row = &bytes[r * line..r * line + 2 * cols];
            pixels.extend(
                row.chunks_exact(2)
                    .map(|b| u16::from_be_bytes([b[0], b[1]])),
            );
        }
        Terrain::from_pixels(rows, cols, &pixels, position_m, scale)
    }

    /// The built-in terrain `name` of `rows × cols` cells (see the module documentation).
    pub fn builtin(
        name: &str,
        rows: usize,
        cols: usize,
        position_m: V3,
        scale: V3,
    ) -> Result<Terrain, TerrainError> {
        match name {
            "canyon" => {
                check_geometry(rows, cols, position_m, scale)?;
                let pixels = canyon_pixels(rows, cols);
                Terrain::from_pixels(rows, cols, &pixels, position_m, scale)
            }
            _ => Err(TerrainError::Builtin(name.to_string())),
        }
    }

    /// Number of rows (along +y).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (along +x).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// (x0, y0, z0), m.
    pub fn origin_m(&self) -> V3 {
        self.origin_m
    }

    /// (dx, dy, dz): cell size in x and y, m, and metres per pixel step.
    pub fn cell_m(&self) -> V3 {
        self.cell_m
    }

    /// All heights, row-major, m.
    pub fn heights_m(&self) -> &[f64] {
        &self.heights_m
    }

    /// The height of cell (row, col), 0-based, m.
    ///
    /// # Panics
    /// If the cell is outside the map.
    pub fn height_m(&self, row: usize, col: usize) -> f64 {
        assert!(
            row < self.rows && col < self.cols,
            "cell outside the terrain"
        );
        self.heights_m[row * self.cols + col]
    }

    /// The world position (x, y) of cell (row, col), 0-based, m.
    pub fn cell_position_m(&self, row: usize, col: usize) -> [f64; 2] {
        [
            (col + 1) as f64 * self.cell_m[0] + self.origin_m[0],
            (row + 1) as f64 * self.cell_m[1] + self.origin_m[1],
        ]
    }

    /// The cell the original reads for a point (x, y): 1-based (floor((y − y0)/dy),
    /// floor((x − x0)/dx)), i.e. the nearest cell at or below-left of the point. Returned
    /// 0-based as (row, col), or `None` outside the map.
    pub fn cell_of(&self, x_m: f64, y_m: f64) -> Option<(usize, usize)> {
        let r = ((y_m - self.origin_m[1]) / self.cell_m[1]).floor();
        let c = ((x_m - self.origin_m[0]) / self.cell_m[0]).floor();
        let inside = |v: f64, n: usize| v >= 1.0 && v <= n as f64;
        (inside(r, self.rows) && inside(c, self.cols)).then(|| (r as usize - 1, c as usize - 1))
    }

    /// The height under (x, y) by the original's cell rule ([`Terrain::cell_of`]), m; `None`
    /// outside the map.
    pub fn height_at_m(&self, x_m: f64, y_m: f64) -> Option<f64> {
        self.cell_of(x_m, y_m).map(|(r, c)| self.height_m(r, c))
    }

    /// Whether `p` is at or below the terrain (the elevation lidar's "inside" test,
    /// height ≥ z); a point outside the map is never below.
    pub fn is_below(&self, p: V3) -> bool {
        self.height_at_m(p[0], p[1]).is_some_and(|h| h >= p[2])
    }

    /// The raw view for the plugin, valid while `self` is borrowed.
    pub fn view(&self) -> TerrainView {
        TerrainView {
            heights_m: self.heights_m.as_ptr(),
            rows: self.rows as u32,
            cols: self.cols as u32,
            origin_m: self.origin_m,
            cell_m: self.cell_m,
        }
    }
}

fn check_geometry(rows: usize, cols: usize, position_m: V3, scale: V3) -> Result<(), TerrainError> {
    if !(1..=65535).contains(&rows)
        || !(1..=65535).contains(&cols)
        || rows * cols > MAX_TERRAIN_CELLS
    {
        return Err(TerrainError::Size { rows, cols });
    }
    if !position_m.iter().all(|v| v.is_finite()) {
        return Err(TerrainError::Geometry {
            field: "position_m",
            value: position_m,
        });
    }
    if !scale.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(TerrainError::Geometry {
            field: "scale",
            value: scale,
        });
    }
    Ok(())
}

fn color_name(c: png::ColorType) -> &'static str {
    match c {
        png::ColorType::Grayscale => "greyscale",
        png::ColorType::GrayscaleAlpha => "greyscale+alpha",
        png::ColorType::Rgb => "RGB",
        png::ColorType::Rgba => "RGBA",
        png::ColorType::Indexed => "palette (indexed)",
    }
}

/// The canyon's pixels, row-major (formula in the module documentation).
fn canyon_pixels(rows: usize, cols: usize) -> Vec<u16> {
    let smoothstep = |a: f64, b: f64, x: f64| {
        let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let du = 1.0 / (cols.max(2) - 1) as f64;
    let dv = 1.0 / (rows.max(2) - 1) as f64;
    let mut out = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        let v = r as f64 * dv;
        for c in 0..cols {
            let u = c as f64 * du;
            let centre = 0.56 + 0.12 * (3.0 * PI * (u - 0.07)).sin();
            let s = (v - centre).abs() / 0.2;
            let w = smoothstep(0.45, 1.0, s);
            let q = (2.0 * PI * 9.0 * u).sin() * (2.0 * PI * 6.0 * v).sin();
            let p = (24484.0 + 17000.0 * w + 400.0 * q).round();
            out.push(p.clamp(0.0, 65535.0) as u16);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canyon_floor_and_plateau_heights() {
        let t = Terrain::builtin(
            "canyon",
            321,
            515,
            [-236.0, -185.0, 122.84],
            [1.0, 1.0, 0.01],
        )
        .unwrap();
        let (lo, hi) = t
            .heights_m()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &h| {
                (a.min(h), b.max(h))
            });
        assert!((35.0..=45.0).contains(&lo), "floor {lo}");
        assert!((205.0..=215.0).contains(&hi), "plateau {hi}");
        // The original's start area lies on the canyon floor, below 89 m.
        for x in [-217.5, -200.0, -182.5] {
            for y in [-22.5, -5.0, 12.5] {
                let h = t.height_at_m(x, y).unwrap();
                assert!(h < 89.0, "({x}, {y}): {h}");
            }
        }
    }

    #[test]
    fn cells_follow_the_originals_convention() {
        let px: Vec<u16> = (0..6).map(|k| 32768 + k).collect();
        let t = Terrain::from_pixels(2, 3, &px, [10.0, 20.0, 1.0], [2.0, 4.0, 0.5]).unwrap();
        // 1-based (r, c) = (2, 3) sits at (3·2 + 10, 2·4 + 20).
        assert_eq!(t.cell_position_m(1, 2), [16.0, 28.0]);
        assert_eq!(t.cell_of(16.0, 28.0), Some((1, 2)));
        assert_eq!(t.cell_of(17.9, 31.9), Some((1, 2)));
        assert_eq!(t.cell_of(11.9, 28.0), None);
        assert_eq!(t.height_at_m(16.0, 28.0), Some(1.0 + 5.0 * 0.5));
        assert!(t.is_below([16.0, 28.0, 3.5]) && !t.is_below([16.0, 28.0, 3.6]));
    }
}
