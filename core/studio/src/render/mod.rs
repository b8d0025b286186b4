//! `coflyers render RUN_DIR`: an animated GIF of a run from its trajectory, the top view and/or
//! the 3-D view with obstacles and terrain, trails and time (the original's AVI export).
//!
//! Frames are drawn into a fixed 64-colour palette (one index per pixel), so no quantisation is
//! needed and the GIF is written with the `gif` crate directly.

mod font;
pub mod raster;
pub mod run_data;
mod views;

use std::path::{Path, PathBuf};
use std::str::FromStr;

use raster::{Canvas, palette};
use views::{Bounds, Panel};

/// The file a run directory's animation is written to by default.
pub const DEFAULT_FILE: &str = "animation.gif";
/// Largest panel side, px.
pub const MAX_PANEL_PX: usize = 1200;

/// Which views a frame holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    Top,
    ThreeD,
    /// Top view left, 3-D view right.
    Both,
}

impl FromStr for View {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "top" => Ok(Self::Top),
            "3d" => Ok(Self::ThreeD),
            "both" => Ok(Self::Both),
            other => Err(format!("view `{other}`: one of top, 3d, both")),
        }
    }
}

/// How to render.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub view: View,
    /// Side of one square panel, px.
    pub panel_px: usize,
    /// At most this many frames: every k-th recorded frame, k = ⌈recorded / max⌉, and the last.
    pub max_frames: usize,
    /// Delay between frames, 1/100 s.
    pub delay_cs: u16,
    /// Trail length, in recorded frames.
    pub trail_frames: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            view: View::Both,
            panel_px: 480,
            max_frames: 300,
            delay_cs: 4,
            trail_frames: 40,
        }
    }
}

/// What was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    pub frames: usize,
    pub width_px: usize,
    pub height_px: usize,
}

/// Why a render failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{path}: {message}")]
    Read { path: PathBuf, message: String },
    #[error("{0}: no trajectory frame to draw")]
    Empty(PathBuf),
    #[error("{path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("{0}")]
    Options(String),
}

/// The recorded frames drawn for `recorded` frames and at most `max` (≥ 1): every k-th with
/// k = ⌈recorded / max⌉, plus the last one.
pub fn frame_indices(recorded: usize, max: usize) -> Vec<usize> {
    if recorded == 0 {
        return Vec::new();
    }
    let k = recorded.div_ceil(max.max(1)).max(1);
    let mut out: Vec<usize> = (0..recorded).step_by(k).collect();
    if out.last() != Some(&(recorded - 1)) {
        out.push(recorded - 1);
    }
    out
}

/// Renders the run in `run_dir` into the GIF `out`.
pub fn render_run(
    run_dir: &Path,
    out: &Path,
    opts: &RenderOptions,
) -> Result<Rendered, RenderError> {
    if opts.panel_px < 120 || opts.panel_px > MAX_PANEL_PX {
        return Err(RenderError::Options(format!(
            "panel size {} px: between 120 and {MAX_PANEL_PX}",
            opts.panel_px
        )));
    }
    let run = run_data::read(run_dir)?;
    let bounds = Bounds::of(&run);
    let panels: Vec<Panel> = match opts.view {
        View::Top => vec![Panel::top(&run, &bounds, opts.panel_px)],
        View::ThreeD => vec![Panel::three_d(&run, &bounds, opts.panel_px)],
        View::Both => vec![
            Panel::top(&run, &bounds, opts.panel_px),
            Panel::three_d(&run, &bounds, opts.panel_px),
        ],
    };
    let (w, h) = (opts.panel_px * panels.len(), opts.panel_px);
    let indices = frame_indices(run.len(), opts.max_frames);
    let write_err = |message: String| RenderError::Write {
        path: out.to_path_buf(),
        message,
    };
    let tmp = out.with_extension("gif.partial");
    let file = std::fs::File::create(&tmp).map_err(|e| write_err(e.to_string()))?;
    let mut enc = gif::Encoder::new(
        std::io::BufWriter::new(file),
        w as u16,
        h as u16,
        &palette::rgb(),
    )
    .map_err(|e| write_err(e.to_string()))?;
    enc.set_repeat(gif::Repeat::Infinite)
        .map_err(|e| write_err(e.to_string()))?;
    let mut canvas = Canvas::new(w, h);
    for &m in &indices {
        draw_frame(&mut canvas, &panels, &run, m, opts);
        let mut frame = gif::Frame {
            width: w as u16,
            height: h as u16,
            delay: opts.delay_cs,
            buffer: std::borrow::Cow::Borrowed(&canvas.px),
            ..gif::Frame::default()
        };
        frame.dispose = gif::DisposalMethod::Keep;
        enc.write_frame(&frame)
            .map_err(|e| write_err(e.to_string()))?;
    }
    drop(enc);
    std::fs::rename(&tmp, out).map_err(|e| write_err(e.to_string()))?;
    Ok(Rendered {
        frames: indices.len(),
        width_px: w,
        height_px: h,
    })
}

/// Draws recorded frame `m`: each panel's background, trails, drones and the time.
fn draw_frame(
    canvas: &mut Canvas,
    panels: &[Panel],
    run: &RunData,
    m: usize,
    opts: &RenderOptions,
) {
    let first = m.saturating_sub(opts.trail_frames);
    for (k, panel) in panels.iter().enumerate() {
        let mut c = Canvas {
            width: panel.background.width,
            height: panel.background.height,
            px: panel.background.px.clone(),
        };
        for agent in 0..run.n_agents {
            let hue = (agent % palette::HUES as usize) as u8;
            let mut prev: Option<[f64; 2]> = None;
            for f in first..=m {
                let p = panel.px(run.frame(f)[agent]);
                if let Some(q) = prev {
                    c.line(q, p, palette::TRAIL + hue);
                }
                prev = Some(p);
            }
        }
        for (agent, p) in run.frame(m).iter().enumerate() {
            let hue = (agent % palette::HUES as usize) as u8;
            c.disc(panel.px(*p), 3.2, palette::DRONE + hue);
        }
        let label = format!("t = {:.1} s", run.times_s[m]);
        c.text(&label, 10, 8, 2, palette::TEXT);
        canvas.blit(&c, k * opts.panel_px, 0);
    }
}

pub use run_data::RunData;
