//! `convergence.png`: every candidate's statistic (grey dots) and the best so far (a line)
//! against the number of simulations run.

use std::path::Path;

use plotters::prelude::*;

use super::history::History;
use crate::LabError;
use crate::plot::PlotSize;
use crate::plot::common::{self, Canvas, DrawResult};

/// File name inside a tuning directory.
pub const CONVERGENCE_FILE: &str = "convergence.png";

/// Draws the convergence of `history` to `path`; `label` names the statistic (e.g. `mean F`).
pub fn convergence(
    path: &Path,
    title: &str,
    label: &str,
    history: &History,
    size: PlotSize,
) -> Result<(), LabError> {
    let (mut points, mut best_line) = (Vec::new(), Vec::new());
    let (mut evaluations, mut best) = (0usize, f64::INFINITY);
    for c in history.candidates() {
        evaluations += c.fitness.len();
        let x = evaluations as f64;
        if c.statistic.is_finite() {
            points.push((x, c.statistic));
            if c.statistic < best && best.is_finite() {
                best_line.push((x, best)); // a step, not a slope
            }
            best = best.min(c.statistic);
        }
        if best.is_finite() {
            best_line.push((x, best));
        }
    }
    common::render_png(path, size, |root| {
        draw(root, title, label, &points, &best_line)
    })
}

fn draw(
    root: &Canvas<'_>,
    title: &str,
    label: &str,
    points: &[(f64, f64)],
    best: &[(f64, f64)],
) -> DrawResult {
    let area = root.titled(title, common::title_style())?;
    let x_range = common::padded_range(points.iter().map(|p| p.0).chain([0.0]), 0.02);
    let y_range = common::padded_range(points.iter().map(|p| p.1), 0.05);
    let mut chart = ChartBuilder::on(&area)
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x_range, y_range)?;
    common::draw_mesh(&mut chart, "simulations", label)?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(points.iter().map(|&p| Circle::new(p, 3, grey.filled())))?
        .label("candidates")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, grey.filled()));
    let style = common::series_color(0).stroke_width(3);
    chart
        .draw_series(common::polyline(best, style))?
        .label("best so far")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    common::draw_legend(&mut chart)?;
    Ok(())
}
