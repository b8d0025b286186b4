//! `metrics.png`: every metric over time, one coloured curve each, with a legend.

use std::path::Path;

use coflyers_sim::record::MetricSeries;
use plotters::prelude::*;

use super::common::{self, Canvas, DrawResult, FONT, PlotSize};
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
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("value")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .x_label_formatter(&common::tick)
        .y_label_formatter(&common::tick)
        .max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()?;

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
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}
