//! `coflyers render RUN_DIR`: an animated GIF of a run (the original's AVI export).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use coflyers_studio::render::{self, RenderOptions, View};

/// Arguments of `coflyers render`.
#[derive(Args)]
pub struct RenderArgs {
    /// A run directory (holding trajectory.csv and scenario.toml).
    pub run_dir: PathBuf,
    /// Output file (default: RUN_DIR/animation.gif).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Views: top, 3d or both (side by side).
    #[arg(long, default_value = "both")]
    pub view: View,
    /// Side of one square view, px.
    #[arg(long, default_value_t = 480)]
    pub size: usize,
    /// At most this many frames (recorded frames are thinned evenly; the last is kept).
    #[arg(long, default_value_t = 300)]
    pub max_frames: usize,
    /// Frames per second of the animation.
    #[arg(long, default_value_t = 25.0)]
    pub fps: f64,
}

/// Runs the `render` subcommand.
pub fn run(args: RenderArgs) -> Result<()> {
    anyhow::ensure!(
        args.fps > 0.0 && args.fps <= 100.0,
        "--fps {}: between 0 and 100",
        args.fps
    );
    let out = args
        .out
        .unwrap_or_else(|| args.run_dir.join(render::DEFAULT_FILE));
    let opts = RenderOptions {
        view: args.view,
        panel_px: args.size,
        max_frames: args.max_frames.max(1),
        delay_cs: (100.0 / args.fps).round().max(1.0) as u16,
        ..RenderOptions::default()
    };
    let r = render::render_run(&args.run_dir, &out, &opts)?;
    println!(
        "{}: {} frames, {}×{} px",
        out.display(),
        r.frames,
        r.width_px,
        r.height_px
    );
    Ok(())
}
