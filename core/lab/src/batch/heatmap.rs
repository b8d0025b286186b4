//! `heatmap.png` of a 2-D grid: the mean fitness of each cell over its repeats, first axis
//! along x, second along y (the original's Monte-Carlo figure, spec §7.3).

use std::path::Path;

use plotters::prelude::*;

use super::config::{BatchConfig, Layout};
use crate::LabError;
use crate::plot::PlotSize;
use crate::plot::common::{self, Canvas, DrawResult, FONT};

/// File name inside a batch directory.
pub const HEATMAP_FILE: &str = "heatmap.png";

/// Mean fitness per point over `(point, fitness)` pairs (NaN where a point has none).
pub fn point_means(points: usize, runs: &[(usize, f64)]) -> Vec<f64> {
    let mut sum = vec![0.0; points];
    let mut count = vec![0usize; points];
    for &(p, f) in runs {
        if p < points {
            sum[p] += f;
            count[p] += 1;
        }
    }
    sum.iter()
        .zip(&count)
        .map(|(s, &c)| if c == 0 { f64::NAN } else { s / c as f64 })
        .collect()
}

/// Draws the heat map of a 2-axis grid from `(point, fitness)` pairs; `None` (nothing drawn)
/// for other layouts.
pub fn heatmap(
    path: &Path,
    config: &BatchConfig,
    runs: &[(usize, f64)],
) -> Result<Option<()>, LabError> {
    let Layout::Grid(dims) = &config.layout else {
        return Ok(None);
    };
    if dims.len() != 2 {
        return Ok(None);
    }
    let (nx, ny) = (dims[0], dims[1]);
    let xs: Vec<f64> = (0..nx).map(|i| config.points[i][0]).collect();
    let ys: Vec<f64> = (0..ny).map(|j| config.points[j * nx][1]).collect();
    let means = point_means(config.points.len(), runs);
    let title = format!(
        "{} — mean fitness F ({} repeats)",
        config.name, config.repeats
    );
    common::render_png(path, PlotSize::SQUARE, |root| {
        draw(root, &title, config, &xs, &ys, &means)
    })?;
    Ok(Some(()))
}

/// Cell edges: midpoints between neighbours, half a step beyond the ends.
fn edges(v: &[f64]) -> Vec<f64> {
    if v.len() == 1 {
        return vec![v[0] - 0.5, v[0] + 0.5];
    }
    let mut e = vec![v[0] - 0.5 * (v[1] - v[0])];
    e.extend(v.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    e.push(v[v.len() - 1] + 0.5 * (v[v.len() - 1] - v[v.len() - 2]));
    e
}

/// Viridis, linearly interpolated between 5 stops; `t` in [0, 1].
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = t.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn draw(
    root: &Canvas<'_>,
    title: &str,
    config: &BatchConfig,
    xs: &[f64],
    ys: &[f64],
    means: &[f64],
) -> DrawResult {
    let area = root.titled(title, common::title_style())?;
    let (main, bar) = area.split_horizontally(area.dim_in_pixel().0 - 150);
    let (ex, ey) = (edges(xs), edges(ys));
    let lo_hi = |e: &[f64]| (e[0].min(e[e.len() - 1]), e[0].max(e[e.len() - 1]));
    let ((x0, x1), (y0, y1)) = (lo_hi(&ex), lo_hi(&ey));
    let range = common::padded_range(means.iter().copied(), 0.0);
    let scale = |v: f64| (v - range.start) / (range.end - range.start);
    let mut chart = ChartBuilder::on(&main)
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(config.names[0].as_str())
        .y_desc(config.names[1].as_str())
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .x_label_formatter(&common::tick)
        .y_label_formatter(&common::tick)
        .draw()?;
    let nx = xs.len();
    chart.draw_series(means.iter().enumerate().map(|(k, &m)| {
        let (i, j) = (k % nx, k / nx);
        let color = if m.is_finite() {
            viridis(scale(m))
        } else {
            RGBColor(255, 255, 255)
        };
        Rectangle::new([(ex[i], ey[j]), (ex[i + 1], ey[j + 1])], color.filled())
    }))?;
    let mut legend = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(80)
        .margin_right(20)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, range.clone())?;
    legend
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("mean F")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .y_label_formatter(&common::tick)
        .draw()?;
    let steps = 100;
    let h = (range.end - range.start) / steps as f64;
    legend.draw_series((0..steps).map(|s| {
        let v = range.start + s as f64 * h;
        Rectangle::new(
            [(0.0, v), (1.0, v + h)],
            viridis(scale(v + 0.5 * h)).filled(),
        )
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_edges_and_colours() {
        assert_eq!(edges(&[0.0, 1.0, 2.0]), [-0.5, 0.5, 1.5, 2.5]);
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
    }
}
