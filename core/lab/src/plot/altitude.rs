//! `altitude.png`: every agent's height over time.

use std::path::Path;

use coflyers_sim::record::Trajectory;
use plotters::prelude::*;

use super::common::{self, Canvas, DrawResult, PlotSize};
use crate::{LabError, validate};

/// File name inside a run directory.
pub const ALTITUDE_FILE: &str = "altitude.png";

/// Draws z against time for every agent of `trajectory` to `path`.
pub fn altitude(
    path: &Path,
    scenario: &str,
    trajectory: &Trajectory,
    size: PlotSize,
) -> Result<(), LabError> {
    validate::trajectory(trajectory)?;
    common::render_png(path, size, |root| draw(root, scenario, trajectory))
}

fn draw(root: &Canvas<'_>, scenario: &str, trajectory: &Trajectory) -> DrawResult {
    let area = root.titled(&format!("{scenario} — altitude"), common::title_style())?;
    let t_range = common::padded_range(trajectory.times_s.iter().copied(), 0.0);
    let z_range = common::padded_range(trajectory.states.iter().map(|s| s.position_m[2]), 0.05);
    let mut chart = ChartBuilder::on(&area)
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(t_range, z_range)?;
    common::draw_mesh(&mut chart, "t (s)", "z (m)")?;

    let n = trajectory.n_agents;
    let stroke = if n <= 64 { 2 } else { 1 };
    for i in 0..n {
        let style = common::agent_color(i).stroke_width(stroke);
        let points = (0..trajectory.len()).map(|m| {
            let (t, z) = (
                trajectory.times_s[m],
                trajectory.states[m * n + i].position_m[2],
            );
            ((t, z), t.is_finite() && z.is_finite())
        });
        let runs = common::finite_runs(points, |_, _| false);
        chart.draw_series(runs.iter().flat_map(|run| common::polyline(run, style)))?;
    }
    Ok(())
}
