//! The elevation map from a 16-bit grey PNG (spec §5.4 `get_terrain`): heights
//! (pixel − 32768)·dz + z0, 1-based cell (r, c) at (c·dx + x0, r·dy + y0), rows along +y; other
//! PNG formats are rejected naming the file; no terrain without a map; the built-in canyon.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use coflyers_abi::Env;
use coflyers_sim::map::Map;
use coflyers_sim::scenario::{ConfigError, Override, load_file, load_str};

/// Writes a PNG of `cols × rows` pixels with raw big-endian sample bytes `data`.
fn write_png(
    path: &Path,
    cols: u32,
    rows: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) {
    let w = BufWriter::new(File::create(path).unwrap());
    let mut enc = png::Encoder::new(w, cols, rows);
    enc.set_color(color);
    enc.set_depth(depth);
    let mut writer = enc.write_header().unwrap();
    writer.write_image_data(data).unwrap();
}

/// A minimal scenario around a `[map.terrain]` table.
fn scenario_text(terrain: &str, activate: bool) -> String {
    format!(
        r#"
name = "t"
number = 1
time_max = 1
sample_time_motion = 0.1
sample_time_control_upper = 0.1
sample_time_control_bottom = 0.1
motion_model_type = "point_mass"
swarm_algorithm_type = "vasarhelyi"
evaluation_metric_type = "evaluation_0"
[initial]
kind = "explicit"
positions_m = [[0, 0, 1]]
[map]
activate = {activate}
x_range = [-20, 20]
y_range = [-20, 20]
z_range = [0, 10]
[map.terrain]
{terrain}
"#
    )
}

fn pixel(r: usize, c: usize) -> u16 {
    // Values on both sides of the 32768 offset, distinct per cell.
    (32768 - 150 + 100 * r + 7 * c) as u16
}

#[test]
fn png_round_trip_heights_follow_the_formula_and_the_cell_convention() {
    let dir = tempfile::tempdir().unwrap();
    let (rows, cols) = (3usize, 4usize);
    let mut bytes = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            bytes.extend_from_slice(&pixel(r, c).to_be_bytes());
        }
    }
    write_png(
        &dir.path().join("hills.png"),
        cols as u32,
        rows as u32,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &bytes,
    );
    // A relative path is taken from the scenario file's directory.
    let scenario_path = dir.path().join("s.toml");
    let text = scenario_text(
        "png = \"hills.png\"\nposition_m = [-10, 5, 2]\nscale = [0.5, 2, 0.01]",
        true,
    );
    std::fs::write(&scenario_path, text).unwrap();
    let s = load_file(&scenario_path, &[]).unwrap();
    let map = Map::from_params(&s.map).unwrap();
    let t = map.terrain().expect("the terrain is loaded");
    assert_eq!((t.rows(), t.cols()), (rows, cols));
    for r in 0..rows {
        for c in 0..cols {
            let h = (f64::from(pixel(r, c)) - 32768.0) * 0.01 + 2.0;
            assert_eq!(t.height_m(r, c), h, "cell ({r}, {c})");
            // 1-based (r + 1, c + 1) sits at ((c + 1)·dx + x0, (r + 1)·dy + y0): the image's first
            // row is the southern edge (lowest y).
            let at = [(c + 1) as f64 * 0.5 - 10.0, (r + 1) as f64 * 2.0 + 5.0];
            assert_eq!(t.cell_position_m(r, c), at);
            assert_eq!(t.height_at_m(at[0], at[1]), Some(h));
            assert_eq!(t.height_at_m(at[0] + 0.49, at[1] + 1.99), Some(h));
            assert!(t.is_below([at[0], at[1], h]) && !t.is_below([at[0], at[1], h + 1e-9]));
        }
    }
    assert_eq!(t.height_m(0, 0), -1.5 + 2.0);
    // Left of the first column or below the first row: outside the map.
    assert_eq!(t.height_at_m(-9.6, 7.5), None);
    assert_eq!(t.height_at_m(-9.0, 6.9), None);
    assert_eq!(t.height_at_m(-7.9, 11.0), Some(t.height_m(2, 3)));
    assert_eq!(t.height_at_m(-7.9, 13.0), None);

    // The plugin sees the same heights through the environment view.
    let shills = [];
    let view = map.env_view(&shills);
    assert_eq!(view.has_terrain, 1);
    // SAFETY: `map` outlives `env`.
    let env = unsafe { Env::from_raw(&view) };
    let pt = env.terrain.expect("has_terrain");
    assert_eq!((pt.rows, pt.cols), (rows, cols));
    assert_eq!(pt.origin_m, [-10.0, 5.0, 2.0]);
    assert_eq!(pt.cell_m, [0.5, 2.0, 0.01]);
    for r in 0..rows {
        for c in 0..cols {
            assert_eq!(pt.height_m(r, c), t.height_m(r, c));
        }
    }
}

#[test]
fn eight_bit_and_colour_pngs_are_rejected_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "grey8.png",
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            1,
            "8-bit greyscale",
        ),
        (
            "rgb8.png",
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            3,
            "8-bit RGB",
        ),
        (
            "rgb16.png",
            png::ColorType::Rgb,
            png::BitDepth::Sixteen,
            6,
            "16-bit RGB",
        ),
        (
            "ga16.png",
            png::ColorType::GrayscaleAlpha,
            png::BitDepth::Sixteen,
            4,
            "16-bit greyscale+alpha",
        ),
    ];
    for (name, color, depth, bytes_per_pixel, what) in cases {
        let path = dir.path().join(name);
        write_png(&path, 2, 2, color, depth, &vec![7u8; 4 * bytes_per_pixel]);
        let text = scenario_text(
            &format!(
                "png = {:?}\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
                path
            ),
            true,
        );
        let s = load_str(&text, None, &[]).unwrap();
        let e = Map::from_params(&s.map).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        assert!(e.contains(what), "{name}: {e}");
        assert!(e.contains("must be 16-bit greyscale"), "{e}");
    }
    // Not a PNG at all, and a missing file.
    let junk = dir.path().join("junk.png");
    std::fs::write(&junk, b"not a png").unwrap();
    for path in [junk, dir.path().join("missing.png")] {
        let text = scenario_text(
            &format!(
                "png = {:?}\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
                path
            ),
            true,
        );
        let s = load_str(&text, None, &[]).unwrap();
        let e = Map::from_params(&s.map).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()), "{e}");
    }
}

#[test]
fn no_map_means_no_terrain_as_in_the_original() {
    // map.activate = false: the PNG is not even read (it does not exist).
    let text = scenario_text(
        "png = \"/nonexistent/terrain.png\"\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
        false,
    );
    let s = load_str(&text, None, &[]).unwrap();
    let map = Map::from_params(&s.map).unwrap();
    assert!(map.terrain().is_none());
    assert_eq!(map.env_view(&[]).has_terrain, 0);
    // Without a [map.terrain] table there is none either.
    let map = Map::from_params(&coflyers_sim::scenario::MapParams::default()).unwrap();
    assert!(map.terrain().is_none());
    assert!(map.env_view(&[]).terrain.heights_m.is_null());
}

#[test]
fn bad_terrain_tables_name_the_file_line_and_key() {
    let expect = |terrain: &str, key: &str, words: &str| {
        let text = scenario_text(terrain, true);
        let e = load_str(&text, Some(Path::new("scen.toml")), &[]).unwrap_err();
        let place = e.place().unwrap_or_else(|| panic!("{e}"));
        assert_eq!(place.key, key, "{e}");
        assert_eq!(place.source, "scen.toml");
        assert!(place.line.is_some(), "{e}");
        assert!(e.to_string().contains(words), "{e}");
    };
    expect(
        "png = \"a.png\"\nbuiltin = \"canyon\"\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
        "map.terrain",
        "not both",
    );
    expect(
        "position_m = [0, 0, 0]\nscale = [1, 1, 1]",
        "map.terrain",
        "builtin",
    );
    expect(
        "builtin = \"alps\"\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
        "map.terrain.builtin",
        "canyon",
    );
    expect(
        "builtin = \"canyon\"\nrows = 0\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
        "map.terrain.rows",
        "1..=65535",
    );
    expect(
        "png = \"a.png\"\ncols = 3\nposition_m = [0, 0, 0]\nscale = [1, 1, 1]",
        "map.terrain.cols",
        "built-in",
    );
    expect(
        "builtin = \"canyon\"\nposition_m = [0, 0, 0]\nscale = [1, 0, 1]",
        "map.terrain.scale[1]",
        "greater than 0",
    );
    let e = load_str(
        &scenario_text("builtin = \"canyon\"\nposition_m = [0, 0, 0]", true),
        None,
        &[],
    )
    .unwrap_err();
    assert!(matches!(e, ConfigError::Missing { .. }), "{e}");
}

#[test]
fn the_shipped_canyon_is_built_in_and_reaches_the_plugin() {
    let path = format!("{}/../../configs/terrain.toml", env!("CARGO_MANIFEST_DIR"));
    let s = load_file(path.as_ref(), &[]).unwrap();
    let map = Map::from_params(&s.map).unwrap();
    let t = map.terrain().expect("terrain");
    assert_eq!((t.rows(), t.cols()), (321, 515));
    assert_eq!(t.origin_m(), [-236.0, -185.0, 122.84]);
    assert_eq!(t.cell_m(), [1.0, 1.0, 0.01]);
    // The canyon spans the arena: floor below the start altitude, rims above the flight height.
    let min = t.heights_m().iter().cloned().fold(f64::INFINITY, f64::min);
    let max = t
        .heights_m()
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(min < 89.0 && max > 200.0, "{min} .. {max}");
    assert_eq!(map.env_view(&[]).has_terrain, 1);
    // The size and the scale can be overridden like any other key.
    let ov = [
        Override::parse("map.terrain.rows=50").unwrap(),
        Override::parse("map.terrain.scale[2]=0.02").unwrap(),
    ];
    let s = load_file(path.as_ref(), &ov).unwrap();
    let t2 = Map::from_params(&s.map).unwrap().terrain().unwrap().clone();
    assert_eq!((t2.rows(), t2.cols()), (50, 515));
    assert_eq!(t2.cell_m()[2], 0.02);
}

/// A PNG chunk: length, type, data, CRC-32 (ISO-HDLC, bitwise: a test needs no table).
fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut crc = 0xffff_ffffu32;
    for &b in kind.iter().chain(data) {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    let mut out = (data.len() as u32).to_be_bytes().to_vec();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    out.extend_from_slice(&(!crc).to_be_bytes());
    out
}

#[test]
fn a_png_declaring_a_huge_size_is_refused_before_decoding() {
    // The probe's file: 778 KB declaring 20000 × 20000 16-bit pixels took 4.7 GB. Here only the
    // header and a stub of compressed data: the declared size must be refused from the header.
    use coflyers_sim::map::terrain::{MAX_TERRAIN_CELLS, Terrain, TerrainError};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.png");
    let mut ihdr = 20_000u32.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&20_000u32.to_be_bytes());
    ihdr.extend_from_slice(&[16, 0, 0, 0, 0]); // 16-bit greyscale
    let mut file = b"\x89PNG\r\n\x1a\n".to_vec();
    file.extend(chunk(b"IHDR", &ihdr));
    file.extend(chunk(b"IDAT", &[0x78, 0x9c, 0x03, 0x00]));
    file.extend(chunk(b"IEND", &[]));
    std::fs::write(&path, file).unwrap();
    let e = Terrain::from_png(&path, [0.0; 3], [1.0, 1.0, 0.01]).unwrap_err();
    assert_eq!(
        e,
        TerrainError::Size {
            rows: 20_000,
            cols: 20_000
        }
    );
    assert!(
        e.to_string()
            .ends_with(&format!("the product at most {MAX_TERRAIN_CELLS}")),
        "{e}"
    );
    // The built-in terrain is held to the same limit, at the scenario's key.
    let text = scenario_text(
        "builtin = \"canyon\"\nrows = 20000\ncols = 20000\nposition_m = [0, 0, 0]\nscale = [1, 1, 0.01]",
        true,
    );
    let e = load_str(&text, Some(Path::new("t.toml")), &[]).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "t.toml:19: map.terrain: 20000 × 20000 cells, above the limit of {MAX_TERRAIN_CELLS}"
        )
    );
}
