//! `metrics.png`: every metric over time, one coloured curve each, with a legend.

use std::path::Path;

use coflyers_sim::record::MetricSeries;
use plotters::prelude::*;

use super::common::{self, Canvas, DrawResult, PlotSize};
use crate::{LabError, validate};

/// File name inside a run directory.
pub const METRICS_FILE: &str = "metrics.png";

/// Draws every metric of `metrics` against time to `path`; non-finite values leave gaps.
pub fn metrics(
    path: &Path,
    scenario: &str,
    metrics: &MetricSeries,
    size: PlotSize,
) -> Result<(), LabError> {
    validate::metrics(metrics)?;
    common::render_png(path, size, |root| draw(root, scenario, metrics))
}

fn draw(root: &Canvas<'_>, scenario: &str, metrics: &MetricSeries) -> DrawResult {
    let area = root.titled(&format!("{scenario} — metrics"), common::title_style())?;
    let t_range = common::padded_range(metrics.times_s.iter().copied(), 0.0);
    let v_range = common::padded_range(metrics.values.iter().copied(), 0.05);
    let mut chart = ChartBuilder::on(&area)
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(t_range, v_range)?;
    common::draw_mesh(&mut chart, "t (s)", "value")?;

    let m = metrics.names.len();
    for (j, name) in metrics.names.iter().enumerate() {
        let color = common::series_color(j);
        let points = (0..metrics.len()).map(|k| {
            let (t, v) = (metrics.times_s[k], metrics.values[k * m + j]);
            ((t, v), t.is_finite() && v.is_finite())
        });
        let runs = common::finite_runs(points, |_, _| false);
        let style = color.stroke_width(2);
        chart
            .draw_series(runs.iter().flat_map(|run| common::polyline(run, style)))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    if m > 0 {
        common::draw_legend(&mut chart)?;
    }
    Ok(())
}
