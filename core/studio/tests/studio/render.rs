//! `render`: a short run's GIF decodes, holds the expected frames, and its drones move.

use std::path::Path;

use coflyers_sim::scenario::{Override, load_file};
use coflyers_studio::Backend;
use coflyers_studio::render::raster::palette;
use coflyers_studio::render::{RenderOptions, View, frame_indices, render_run};

use super::common::{TestBackend, configs_dir, write_run};

/// A run directory of `scenario` with overrides, written under `out`.
fn run_dir(out: &Path, scenario: &str, set: &[&str]) -> std::path::PathBuf {
    let ov: Vec<Override> = set.iter().map(|s| Override::parse(s).unwrap()).collect();
    let s = load_file(&configs_dir().join(scenario), &ov).unwrap();
    let mut w = TestBackend.build_world(&s).unwrap();
    w.run(&mut |_, _| {}).unwrap();
    write_run(out, &s, &w, 0.0).unwrap()
}

/// Decoded frames as palette indices.
fn decode(path: &Path) -> (usize, usize, Vec<Vec<u8>>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width() as usize, d.height() as usize);
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!((f.width as usize, f.height as usize), (w, h), "full frames");
        frames.push(f.buffer.to_vec());
    }
    (w, h, frames)
}

/// Mean pixel position of the drone colours in the left panel (`panel` px wide).
fn drone_centroid(frame: &[u8], w: usize, panel: usize) -> [f64; 2] {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (k, &c) in frame.iter().enumerate() {
        let (x, y) = (k % w, k / w);
        if x < panel && (palette::DRONE..palette::DRONE + palette::HUES).contains(&c) {
            sx += x as f64;
            sy += y as f64;
            n += 1.0;
        }
    }
    assert!(n > 0.0, "no drone drawn");
    [sx / n, sy / n]
}

#[test]
fn the_gif_decodes_with_one_frame_per_drawn_record_and_the_drones_move() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = run_dir(tmp.path(), "vasarhelyi.toml", &["number=8", "time_max=12"]);
    let recorded = csv::Reader::from_path(dir.join("trajectory.csv"))
        .unwrap()
        .records()
        .count()
        / 8;
    let out = dir.join("animation.gif");
    let opts = RenderOptions {
        view: View::Both,
        panel_px: 200,
        max_frames: 50,
        ..RenderOptions::default()
    };
    let r = render_run(&dir, &out, &opts).unwrap();
    let expected = frame_indices(recorded, 50).len();
    assert!(
        expected <= 51 && expected > 10,
        "{recorded} recorded → {expected}"
    );
    assert_eq!(r.frames, expected);
    let (w, h, frames) = decode(&out);
    assert_eq!((w, h), (400, 200));
    assert_eq!(frames.len(), expected);
    let (a, b) = (
        drone_centroid(&frames[0], w, 200),
        drone_centroid(frames.last().unwrap(), w, 200),
    );
    let moved_px = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    // The swarm flocks at about 0.9 m/s: over 12 s its centre crosses several pixels.
    assert!(
        moved_px > 3.0,
        "drone centroid moved {moved_px} px: {a:?} → {b:?}"
    );
    // Consecutive frames differ (time label, drones), and nothing but palette indices is used.
    assert_ne!(frames[0], frames[1]);
    assert!(frames.iter().flatten().all(|&c| c < 64));
}

#[test]
fn obstacles_and_terrain_are_drawn_in_both_views() {
    let tmp = tempfile::tempdir().unwrap();
    for (scenario, shade0, shades) in [
        ("obstacles.toml", palette::OBSTACLE, palette::SHADES),
        ("terrain.toml", palette::TERRAIN, palette::SHADES),
    ] {
        let dir = run_dir(
            tmp.path(),
            scenario,
            &["time_max=1", "swarm_algorithm_type=vasarhelyi"],
        );
        let out = dir.join("a.gif");
        for view in [View::Top, View::ThreeD] {
            let opts = RenderOptions {
                view,
                panel_px: 160,
                max_frames: 5,
                ..RenderOptions::default()
            };
            render_run(&dir, &out, &opts).unwrap();
            let (_, _, frames) = decode(&out);
            let drawn = frames[0]
                .iter()
                .filter(|&&c| (shade0..shade0 + shades).contains(&c))
                .count();
            assert!(
                drawn > 200,
                "{scenario} {view:?}: only {drawn} pixels of its map"
            );
        }
    }
}

#[test]
fn bad_run_directories_are_errors_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x.gif");
    let e = render_run(tmp.path(), &out, &RenderOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("trajectory.csv"), "{e}");
    std::fs::write(
        tmp.path().join("trajectory.csv"),
        "frame,t_s,id,x_m,y_m,z_m\n0,0,0,1,2,3\n0,0,1,1,2,3\n1,0.1,0,1,2,x\n",
    )
    .unwrap();
    let e = render_run(tmp.path(), &out, &RenderOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 4") && e.contains("z_m"), "{e}");
    std::fs::write(
        tmp.path().join("trajectory.csv"),
        "frame,t_s,id,x_m,y_m,z_m\n0,0,0,1,2,3\n0,0,1,1,2,3\n1,0.1,0,1,2,3\n",
    )
    .unwrap();
    let e = render_run(tmp.path(), &out, &RenderOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("has 1 rows, the first had 2"), "{e}");
    std::fs::write(
        tmp.path().join("trajectory.csv"),
        "frame,t_s,id,x_m,y_m,z_m\n",
    )
    .unwrap();
    assert!(
        render_run(tmp.path(), &out, &RenderOptions::default())
            .unwrap_err()
            .to_string()
            .contains("no trajectory frame")
    );
    let opts = RenderOptions {
        panel_px: 5000,
        ..RenderOptions::default()
    };
    assert!(
        render_run(tmp.path(), &out, &opts)
            .unwrap_err()
            .to_string()
            .contains("panel size")
    );
    assert!(!out.exists(), "no partial GIF is left");
}

#[test]
fn frame_indices_thin_evenly_and_keep_the_last() {
    assert_eq!(frame_indices(0, 10), Vec::<usize>::new());
    assert_eq!(frame_indices(5, 10), vec![0, 1, 2, 3, 4]);
    assert_eq!(frame_indices(10, 4), vec![0, 3, 6, 9]);
    assert_eq!(frame_indices(11, 4), vec![0, 3, 6, 9, 10]);
}
