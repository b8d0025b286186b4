//! Shared plot plumbing: image size, the embedded font, rendering to PNG, colours, ranges.

use std::error::Error;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::{LabError, atomic};

/// Size of a plot image, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlotSize {
    pub width: u32,
    pub height: u32,
}

impl PlotSize {
    /// Default size of the square top view.
    pub const SQUARE: Self = Self {
        width: 1000,
        height: 1000,
    };
    /// Default size of the time plots.
    pub const WIDE: Self = Self {
        width: 1200,
        height: 700,
    };
}

/// The drawing surface handed to a plot's draw function.
pub(crate) type Canvas<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// A chart with linear f64 axes on a bitmap, as every line plot uses.
pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
/// What a plot's draw function returns.
pub(crate) type DrawResult = Result<(), Box<dyn Error>>;

/// Font family of all plot text.
pub(crate) const FONT: &str = "sans-serif";

/// DejaVu Sans 2.37, embedded so that plots need no system font library or font file
/// (licence in `fonts/LICENSE`); plotters draws it through `ab_glyph`.
static DEJAVU_SANS: &[u8] = include_bytes!("../../fonts/DejaVuSans.ttf");

/// Registers the embedded font as [`FONT`] (once per process).
fn register_font() -> Result<(), LabError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(LabError::Font("DejaVuSans.ttf does not parse".to_owned()))
    }
}

/// Checks that plot text can be rendered (the embedded font registers, and text has a width).
pub fn check_fonts() -> Result<(), LabError> {
    register_font()?;
    let probe = catch_unwind(|| {
        FontDesc::new(FontFamily::SansSerif, 16.0, FontStyle::Normal).box_size("x (m)")
    });
    match probe {
        Ok(Ok((w, _))) if w > 0 => Ok(()),
        Ok(Ok(_)) => Err(LabError::Font("text renders with zero width".to_owned())),
        Ok(Err(e)) => Err(LabError::Font(e.to_string())),
        Err(_) => Err(LabError::Font("font loading panicked".to_owned())),
    }
}

/// Draws a `size` image on white with `draw` and writes it to `path` as an RGB PNG (atomically).
///
/// Fails with [`LabError::Font`] if no font is usable, and with [`LabError::Plot`] if drawing
/// fails or panics.
pub(crate) fn render_png(
    path: &Path,
    size: PlotSize,
    draw: impl FnOnce(&Canvas<'_>) -> DrawResult,
) -> Result<(), LabError> {
    let plot_err = |message: String| LabError::Plot {
        path: path.to_owned(),
        message,
    };
    if size.width == 0 || size.height == 0 {
        return Err(plot_err(format!(
            "empty image size {}×{}",
            size.width, size.height
        )));
    }
    check_fonts()?;
    let len = size.width as usize * size.height as usize * 3;
    let mut pixels = vec![255u8; len];
    let drawn = catch_unwind(AssertUnwindSafe(|| -> DrawResult {
        let root =
            BitMapBackend::with_buffer(&mut pixels, (size.width, size.height)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    }));
    match drawn {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(plot_err(e.to_string())),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            return Err(plot_err(format!("drawing panicked: {what}")));
        }
    }
    atomic::write_atomic(path, |out| {
        let mut encoder = png::Encoder::new(out, size.width, size.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| plot_err(e.to_string()))?;
        writer
            .write_image_data(&pixels)
            .map_err(|e| plot_err(e.to_string()))?;
        writer.finish().map_err(|e| plot_err(e.to_string()))
    })
}

/// Title text style.
pub(crate) fn title_style() -> TextStyle<'static> {
    (FONT, 26).into_font().into()
}

/// Colour of agent `i`: hues spread by the golden ratio, so neighbours in id differ.
pub(crate) fn agent_color(i: usize) -> HSLColor {
    HSLColor((i as f64 * 0.618_033_988_75).fract(), 0.75, 0.45)
}

/// Colour of series `j` (Tableau 10).
pub(crate) fn series_color(j: usize) -> RGBColor {
    const TAB10: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = TAB10[j % TAB10.len()];
    RGBColor(r, g, b)
}

/// Range of the finite values of `values`, widened by `pad` of its length each side; a
/// single value gets ±0.5 and no value gives 0..1.
pub(crate) fn padded_range(values: impl Iterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    widen(lo, hi, pad)
}

/// `lo..hi` widened by `pad` of its length each side (see [`padded_range`]).
fn widen(lo: f64, hi: f64, pad: f64) -> Range<f64> {
    if lo > hi {
        0.0..1.0
    } else if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        lo - 0.5..hi + 0.5
    } else {
        let d = (hi - lo) * pad;
        lo - d..hi + d
    }
}

/// Splits `points` into runs of finite points, also breaking where `is_jump(prev, next)`.
pub(crate) fn finite_runs<P: Copy>(
    points: impl Iterator<Item = (P, bool)>,
    mut is_jump: impl FnMut(P, P) -> bool,
) -> Vec<Vec<P>> {
    let mut runs: Vec<Vec<P>> = Vec::new();
    let mut current: Vec<P> = Vec::new();
    for (p, finite) in points {
        let jump = current.last().is_some_and(|&q| is_jump(q, p));
        if (!finite || jump) && !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
        if finite {
            current.push(p);
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Path elements drawing `run` with `style`. Wider than one pixel, each segment is its own
/// element: plotters fills a whole wide path as one polygon, which leaves holes wherever the
/// path crosses itself.
pub(crate) fn polyline(run: &[(f64, f64)], style: ShapeStyle) -> Vec<PathElement<(f64, f64)>> {
    if style.stroke_width <= 1 || run.len() < 3 {
        vec![PathElement::new(run.to_vec(), style)]
    } else {
        run.windows(2)
            .map(|w| PathElement::new(vec![w[0], w[1]], style))
            .collect()
    }
}

/// Tick label: the value rounded to 1e-9 (hiding float noise such as `0.30000000000000004`
/// and `-0`), shortest form.
pub(crate) fn tick(v: &f64) -> String {
    let r = (v * 1e9).round() / 1e9 + 0.0;
    if r.is_finite() {
        format!("{r}")
    } else {
        format!("{v}")
    }
}

/// Draws the light grid, ticks and axis descriptions every line plot shares.
pub(crate) fn draw_mesh<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    x_desc: &str,
    y_desc: &str,
) -> DrawResult {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()?;
    Ok(())
}

/// Draws the legend box of the labelled series in the upper right corner.
pub(crate) fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> DrawResult {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// The terrain colour ramp, like MATLAB's `sky` (the original's terrain colormap): `t = 0`
/// (lowest) is the pale blue-white (230, 241, 248) = `sky`'s first entry [0.9, 0.9447, 0.9741],
/// through (107, 174, 214) at `t = 0.5` to dark blue (8, 48, 107) at `t = 1` (highest),
/// linear in RGB between the stops; `t` is clamped to [0, 1].
pub(crate) fn sky(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 3] = [
        (0.0, [230.0, 241.0, 248.0]),
        (0.5, [107.0, 174.0, 214.0]),
        (1.0, [8.0, 48.0, 107.0]),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = usize::from(t > STOPS[1].0);
    let ((t0, c0), (t1, c1)) = (STOPS[k], STOPS[k + 1]);
    let u = (t - t0) / (t1 - t0);
    let mix = |i: usize| (c0[i] + (c1[i] - c0[i]) * u).round() as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// Index `(h − lo)/(hi − lo)` of height `h_m` in the terrain ramp (0 for a flat terrain).
pub(crate) fn height_fraction(h_m: f64, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo { (h_m - lo) / (hi - lo) } else { 0.0 }
}
