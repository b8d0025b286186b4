//! Map models from STL files (§5.4): reading, placement, outward normals, the face index,
//! shills around a model, dynamic obstacles (§5.6) and `[[map.model]]` in a scenario.

use std::path::{Path, PathBuf};

use coflyers_abi::env::Face;
use coflyers_sim::map::geometry::point_triangle_distance;
use coflyers_sim::map::stl::{StlError, Triangle, parse_stl, read_stl};
use coflyers_sim::map::{Map, MapError, UNIT_CUBE, WALL_ID, generate_shills, vertex_mean};
use coflyers_sim::math::{V3, cross, dot, map_rotation, mat_vec, norm, sub};
use coflyers_sim::scenario::{
    MapParams, ModelParams, ModelParamsError, PerInstance, ShillParams, load_file, load_str,
};
use coflyers_testkit::{CountingAllocator, SplitMix64, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn stl_dir() -> PathBuf {
    coflyers_tests::data("coflyers/stl")
}

fn stl(name: &str) -> PathBuf {
    stl_dir().join(name)
}

const SHIPPED: [&str; 8] = [
    "cube.stl",
    "cylinder.stl",
    "cylinder_rough.stl",
    "ring.stl",
    "ring_rough.stl",
    "sphere.stl",
    "sphere_rough.stl",
    "CoFlyers.STL",
];

fn bounds<'a>(vertices: impl Iterator<Item = &'a V3>) -> (V3, V3) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

fn face_bounds(faces: &[Face]) -> (V3, V3) {
    bounds(faces.iter().flat_map(|f| [&f.a_m, &f.b_m, &f.c_m]))
}

fn close(a: V3, b: V3, tol: f64) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
}

/// A map with only `models` (default arena, walls after them).
fn map_with(models: Vec<ModelParams>) -> Result<Map, MapError> {
    Map::from_params(&MapParams {
        model: models,
        ..MapParams::default()
    })
}

fn model(name: &str, position_m: V3, rotation_deg: V3, scale: V3) -> ModelParams {
    ModelParams {
        rotation_deg: PerInstance::One(rotation_deg),
        scale: PerInstance::One(scale),
        ..ModelParams::new(stl(name), position_m)
    }
}

/// The faces of the first model (obstacle 0).
fn model_faces(map: &Map, obstacle: usize) -> &[Face] {
    let ob = &map.obstacles[obstacle];
    &map.faces[ob.first_face as usize..(ob.first_face + ob.face_count) as usize]
}

#[test]
fn shipped_meshes_match_the_spec_table() {
    // (file, triangles, bounding box lo, hi, tolerance, vertex mean or None)
    type Row = (&'static str, usize, V3, V3, f64, Option<V3>);
    let rows: [Row; 8] = [
        ("cube.stl", 12, [-0.5; 3], [0.5; 3], 0.0, Some([0.0; 3])),
        (
            "cylinder.stl",
            220,
            [-0.5; 3],
            [0.5; 3],
            1e-3,
            Some([0.0; 3]),
        ),
        (
            "cylinder_rough.stl",
            44,
            [-0.5; 3],
            [0.5; 3],
            1e-2,
            Some([0.042654, 0.007417, -0.030303]),
        ),
        (
            "ring.stl",
            1320,
            [-0.05, -1.05, -1.05],
            [0.05, 1.05, 1.05],
            2e-3,
            Some([0.0; 3]),
        ),
        (
            "ring_rough.stl",
            132,
            [-0.05, -1.05, -1.05],
            [0.05, 1.05, 1.05],
            1.2e-2,
            Some([-0.001955, 0.064479, 0.018189]),
        ),
        (
            "sphere.stl",
            2352,
            [-1.0; 3],
            [1.0; 3],
            5e-3,
            Some([0.0; 3]),
        ),
        (
            "sphere_rough.stl",
            116,
            [-0.98; 3],
            [0.98; 3],
            2e-2,
            Some([-0.001878, -0.037410, 0.013729]),
        ),
        (
            "CoFlyers.STL",
            1504,
            [0.22, 0.0, 0.0],
            [19.79, 1.0, 4.53],
            5e-3,
            None,
        ),
    ];
    for (name, count, lo, hi, tol, mean) in rows {
        let tris = read_stl(&stl(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(tris.len(), count, "{name}");
        let (blo, bhi) = bounds(tris.iter().flatten());
        assert!(
            close(blo, lo, tol) && close(bhi, hi, tol),
            "{name}: {blo:?} {bhi:?}"
        );
        if let Some(c) = mean {
            assert!(
                close(vertex_mean(&tris), c, 1e-6),
                "{name}: {:?}",
                vertex_mean(&tris)
            );
        }
    }
    // CoFlyers.STL is binary although its header starts with "solid".
    let bytes = std::fs::read(stl("CoFlyers.STL")).unwrap();
    assert!(bytes.starts_with(b"solid"));
    assert_eq!(bytes.len(), 84 + 50 * 1504);
}

#[test]
fn the_cube_is_the_unit_cube_in_file_order() {
    let tris = read_stl(&stl("cube.stl")).unwrap();
    assert_eq!(tris, UNIT_CUBE.to_vec());
}

fn ascii_stl(tris: &[Triangle]) -> String {
    let mut s = String::from("solid test_cube\n");
    for t in tris {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for v in t {
            s += &format!("      vertex {:e} {:e} {:e}\n", v[0], v[1], v[2]);
        }
        s += "    endloop\n  endfacet\n";
    }
    s + "endsolid test_cube\n"
}

fn binary_stl(header: &[u8], tris: &[Triangle]) -> Vec<u8> {
    let mut b = vec![b' '; 80];
    b[..header.len()].copy_from_slice(header);
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for v in t {
            for x in v {
                b.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

#[test]
fn ascii_and_binary_written_here_load_identically() {
    let shipped = read_stl(&stl("cube.stl")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ascii = dir.path().join("cube_ascii.stl");
    std::fs::write(&ascii, ascii_stl(&shipped)).unwrap();
    assert_eq!(read_stl(&ascii).unwrap(), shipped);
    // Upper-case keywords and CRLF line ends are accepted as well.
    let upper = ascii_stl(&shipped).to_uppercase().replace('\n', "\r\n");
    assert_eq!(
        parse_stl(upper.as_bytes(), Path::new("u.stl")).unwrap(),
        shipped
    );
    // A binary file whose header starts with "solid" is read as binary by its size.
    let binary = dir.path().join("cube_binary.stl");
    std::fs::write(&binary, binary_stl(b"solid cube", &shipped)).unwrap();
    assert_eq!(read_stl(&binary).unwrap(), shipped);
}

fn ascii_err(text: &str) -> StlError {
    parse_stl(text.as_bytes(), Path::new("dir/bad.stl")).unwrap_err()
}

#[test]
fn malformed_stl_names_the_file_and_line() {
    let good = ascii_stl(&UNIT_CUBE[..1]);
    // Line 5 is the second vertex of the first facet.
    let lines: Vec<&str> = good.lines().collect();
    assert!(lines[4].trim_start().starts_with("vertex"));
    let with_line5 = |s: &str| {
        let mut l = lines.clone();
        l[4] = s;
        l.join("\n")
    };
    let cases = [
        (with_line5("vertex 0.5 abc 0.5"), 5, "found `abc`"),
        (with_line5("vertex 0.5 inf 0.5"), 5, "not finite"),
        (with_line5("vertex 0.5 NaN 0.5"), 5, "not finite"),
        (
            with_line5("vertex 0.5 0.5"),
            6,
            "expected a vertex coordinate, found `vertex`",
        ),
        (
            with_line5("endloop"),
            5,
            "expected `vertex`, found `endloop`",
        ),
        (
            good.replace("outer loop", "outer"),
            4,
            "expected `loop`, found `vertex`",
        ),
        (
            good.replace("endsolid test_cube\n", ""),
            8,
            "unexpected end of file",
        ),
        (
            good.replace("facet normal 0 0 0", "facet 0 0 0"),
            2,
            "expected `normal`",
        ),
        (
            format!("{good}garbage\n"),
            10,
            "expected `solid`, found `garbage`",
        ),
    ];
    for (text, line, what) in cases {
        let e = ascii_err(&text);
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("dir/bad.stl:{line}: ")) && msg.contains(what),
            "{msg}\n---\n{text}"
        );
        assert!(
            matches!(e, StlError::Ascii { line: l, .. } if l == line),
            "{msg}"
        );
    }
    // No triangles, ASCII and binary.
    let empty = ascii_err("solid nothing\nendsolid nothing\n");
    assert_eq!(
        empty,
        StlError::Empty {
            file: "dir/bad.stl".into()
        }
    );
    assert!(empty.to_string().contains("dir/bad.stl"));
    let e = parse_stl(&binary_stl(b"bin", &[]), Path::new("b.stl")).unwrap_err();
    assert_eq!(
        e,
        StlError::Empty {
            file: "b.stl".into()
        }
    );
    // Truncated binary: the count says 12 triangles, one byte is missing.
    let mut bytes = binary_stl(b"bin", &UNIT_CUBE);
    bytes.pop();
    let e = parse_stl(&bytes, Path::new("b.stl")).unwrap_err();
    assert_eq!(
        e,
        StlError::Truncated {
            file: "b.stl".into(),
            triangles: 12,
            expected: 684,
            found: 683
        }
    );
    assert!(
        e.to_string().starts_with("b.stl: truncated binary STL"),
        "{e}"
    );
    // A "solid" header with a wrong size is read as text and fails at its binary bytes.
    let mut bytes = binary_stl(b"solid cube", &UNIT_CUBE);
    bytes.pop();
    assert!(matches!(
        parse_stl(&bytes, Path::new("b.stl")).unwrap_err(),
        StlError::Ascii { .. }
    ));
    // Non-finite binary coordinate.
    let mut tris = UNIT_CUBE;
    tris[3][1][2] = f64::NAN;
    let e = parse_stl(&binary_stl(b"bin", &tris), Path::new("b.stl")).unwrap_err();
    assert!(matches!(e, StlError::NonFinite { triangle: 3, .. }), "{e}");
    assert!(
        e.to_string().starts_with("b.stl: binary STL triangle 3"),
        "{e}"
    );
    // Too short, missing file.
    let e = parse_stl(b"abc", Path::new("b.stl")).unwrap_err();
    assert!(matches!(e, StlError::TooShort { found: 3, .. }), "{e}");
    let e = read_stl(Path::new("/nonexistent/x.stl")).unwrap_err();
    assert!(
        e.to_string().starts_with("/nonexistent/x.stl: cannot read"),
        "{e}"
    );
    // Through the map: the error names the model and the file.
    let e = map_with(vec![ModelParams::new("/nonexistent/x.stl", [0.0; 3])]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("map.model[0]: /nonexistent/x.stl"),
        "{e}"
    );
}

#[test]
fn a_scaled_cube_has_the_right_bounds_and_comes_before_the_walls() {
    let map = map_with(vec![model(
        "cube.stl",
        [0.0, 0.0, 1.5],
        [0.0; 3],
        [1.0, 1.0, 2.0],
    )])
    .unwrap();
    let (lo, hi) = face_bounds(model_faces(&map, 0));
    assert_eq!((lo, hi), ([-0.5, -0.5, 0.5], [0.5, 0.5, 2.5]));
    let ob = map.obstacles[0];
    assert_eq!(
        (ob.id, ob.is_static, ob.first_face, ob.face_count),
        (-1, 1, 0, 12)
    );
    assert_eq!(
        (ob.position_m, ob.scale),
        ([0.0, 0.0, 1.5], [1.0, 1.0, 2.0])
    );
    assert_eq!(map.obstacles.len(), 7);
    assert_eq!(map.faces.len(), 12 + 6 * 12);
    assert_eq!(map.obstacles[1].id, WALL_ID);
    assert_eq!(map.obstacles[1].first_face, 12);
    // The walls are as without the model.
    let plain = Map::from_params(&MapParams::default()).unwrap();
    assert_eq!(&map.faces[12..], &plain.faces[..]);
    assert_eq!(map.out_of_map_box(), plain.out_of_map_box());
    // Distance and collision see the model.
    // From (0, 0.9, 1.2): the cube's y = 0.5 face at 0.4 m, the ceiling (z = 2) at 0.8 m.
    assert!((map.min_face_distance([0.0, 0.9, 1.2], 10.0) - 0.4).abs() < 1e-12);
    assert!(map.collides([0.0, 0.7, 1.2], 0.25) && !map.collides([0.0, 0.8, 1.2], 0.25));
}

#[test]
fn rotation_follows_ry_rx_rz_in_degrees() {
    // 90° about z: the x and y extents swap.
    let map = map_with(vec![model(
        "cube.stl",
        [1.0, 2.0, 1.0],
        [0.0, 0.0, 90.0],
        [3.0, 1.0, 0.5],
    )])
    .unwrap();
    let (lo, hi) = face_bounds(model_faces(&map, 0));
    assert!(
        close(lo, [0.5, 0.5, 0.75], 1e-12) && close(hi, [1.5, 3.5, 1.25], 1e-12),
        "{lo:?} {hi:?}"
    );
    assert!(close(
        map.obstacles[0].rotation_rad,
        [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        0.0
    ));
    // [90, 0, 90]: R = Rx(90)·Rz(90) takes x to y, then y to z: the long axis ends up along z
    // (Rz·Rx would leave it along y).
    let map = map_with(vec![model(
        "cube.stl",
        [0.0; 3],
        [90.0, 0.0, 90.0],
        [3.0, 1.0, 1.0],
    )])
    .unwrap();
    let (lo, hi) = face_bounds(model_faces(&map, 0));
    assert!(
        close(lo, [-0.5, -0.5, -1.5], 1e-12) && close(hi, [0.5, 0.5, 1.5], 1e-12),
        "{lo:?} {hi:?}"
    );
    // A mesh not centred at its origin turns about its vertex mean c: v' = R((v − c)∘s) + c + p.
    let tris = read_stl(&stl("cylinder_rough.stl")).unwrap();
    let c = vertex_mean(&tris);
    let (rot, s, p) = ([10.0, 20.0, 30.0], [1.0, 2.0, 0.5], [1.0, -2.0, 0.5]);
    let map = map_with(vec![model("cylinder_rough.stl", p, rot, s)]).unwrap();
    let r = map_rotation(rot.map(f64::to_radians));
    for (t, f) in tris.iter().zip(model_faces(&map, 0)) {
        let want = |v: V3| {
            let local = [0, 1, 2].map(|k| (v[k] - c[k]) * s[k]);
            let w = mat_vec(&r, local);
            [0, 1, 2].map(|k| w[k] + c[k] + p[k])
        };
        assert!(close(f.a_m, want(t[0]), 1e-12) && close(f.c_m, want(t[2]), 1e-12));
    }
}

/// Signed solid angle of triangle (a, b, c) seen from `p` (Van Oosterom–Strackee).
fn solid_angle(p: V3, a: V3, b: V3, c: V3) -> f64 {
    let (a, b, c) = (sub(a, p), sub(b, p), sub(c, p));
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let num = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    2.0 * num.atan2(den)
}

/// The winding number of `p` with every face wound so that its normal is its right-hand normal:
/// 1 inside and 0 outside a closed mesh exactly when all normals point outward.
fn winding(p: V3, faces: &[Face]) -> f64 {
    let total: f64 = faces
        .iter()
        .map(|f| {
            let rh = cross(sub(f.b_m, f.a_m), sub(f.c_m, f.a_m));
            if dot(rh, f.normal) >= 0.0 {
                solid_angle(p, f.a_m, f.b_m, f.c_m)
            } else {
                solid_angle(p, f.a_m, f.c_m, f.b_m)
            }
        })
        .sum();
    total / (4.0 * std::f64::consts::PI)
}

fn centroid(f: &Face) -> V3 {
    [0, 1, 2].map(|k| (f.a_m[k] + f.b_m[k] + f.c_m[k]) / 3.0)
}

fn assert_outward(faces: &[Face], what: &str) {
    for (k, f) in faces.iter().enumerate() {
        assert!(
            (norm(f.normal) - 1.0).abs() < 1e-12,
            "{what} face {k}: |n| = {}",
            norm(f.normal)
        );
        let raw = cross(sub(f.a_m, f.b_m), sub(f.c_m, f.b_m));
        assert!(
            norm(cross(raw, f.normal)) <= 1e-9 * norm(raw),
            "{what} face {k}: n ∦ (A−B)×(C−B)"
        );
        let g = centroid(f);
        let out = [0, 1, 2].map(|i| g[i] + 1e-3 * f.normal[i]);
        let inn = [0, 1, 2].map(|i| g[i] - 1e-3 * f.normal[i]);
        let (wo, wi) = (winding(out, faces), winding(inn, faces));
        assert!(wo.abs() < 1e-6, "{what} face {k}: winding outside = {wo}");
        assert!(
            (wi - 1.0).abs() < 1e-6,
            "{what} face {k}: winding inside = {wi}"
        );
    }
}

#[test]
fn normals_point_outward_for_every_shipped_mesh() {
    for name in SHIPPED {
        let map = map_with(vec![model(name, [0.5, -0.5, 1.0], [0.0; 3], [1.0; 3])]).unwrap();
        assert_outward(model_faces(&map, 0), name);
    }
    // Rotated, stretched and mirrored (a negative scale turns the winding inside out).
    for name in ["cylinder_rough.stl", "ring_rough.stl", "sphere_rough.stl"] {
        let map = map_with(vec![model(
            name,
            [0.0; 3],
            [30.0, -45.0, 60.0],
            [2.0, -1.0, 0.5],
        )])
        .unwrap();
        assert_outward(model_faces(&map, 0), name);
    }
}

#[test]
fn normals_are_outward_for_mixed_winding_and_hollow_solids() {
    let dir = tempfile::tempdir().unwrap();
    // The sphere with every other triangle's winding reversed.
    let mut tris = read_stl(&stl("sphere_rough.stl")).unwrap();
    for t in tris.iter_mut().step_by(2) {
        t.swap(1, 2);
    }
    let mixed = dir.path().join("mixed.stl");
    std::fs::write(&mixed, ascii_stl(&tris)).unwrap();
    let map = map_with(vec![ModelParams::new(&mixed, [0.0, 0.0, 1.0])]).unwrap();
    assert_outward(model_faces(&map, 0), "mixed winding");
    // A cube whose first triangle is split at the middle of the diagonal it shares with the
    // second: a T-junction, so the two top triangles are not welded (separate patches).
    let mut split: Vec<Triangle> = UNIT_CUBE.to_vec();
    let [a, b, c] = split[0];
    let m = [0, 1, 2].map(|k| 0.5 * (a[k] + c[k]));
    split[0] = [a, b, m];
    split.push([m, b, c]);
    let path = dir.path().join("split.stl");
    std::fs::write(&path, ascii_stl(&split)).unwrap();
    let map = map_with(vec![ModelParams::new(&path, [0.0, 0.0, 1.0])]).unwrap();
    assert_eq!(model_faces(&map, 0).len(), 13);
    assert_outward(model_faces(&map, 0), "T-junction cube");
    // A hollow box: outer shell 2 m, inner 1 m, both wound as cube.stl. The inner shell's
    // normals must point into the cavity, towards the centre.
    let shell = |s: f64| UNIT_CUBE.map(|t| t.map(|v| v.map(|x| x * s)));
    let hollow: Vec<Triangle> = shell(2.0).into_iter().chain(shell(1.0)).collect();
    let path = dir.path().join("hollow.stl");
    std::fs::write(&path, ascii_stl(&hollow)).unwrap();
    let map = map_with(vec![ModelParams::new(&path, [0.0, 0.0, 1.0])]).unwrap();
    let faces = model_faces(&map, 0);
    for (k, f) in faces.iter().enumerate() {
        let away = dot(f.normal, sub(centroid(f), [0.0, 0.0, 1.0]));
        if k < 12 {
            assert!(away > 0.0, "outer face {k} points inward");
        } else {
            assert!(away < 0.0, "inner face {k} points away from the cavity");
        }
    }
}

fn brute_distance(faces: &[Face], p: V3) -> f64 {
    faces
        .iter()
        .map(|f| point_triangle_distance(p, f.a_m, f.b_m, f.c_m))
        .fold(f64::INFINITY, f64::min)
}

fn check_index_against_brute_force(map: &Map, seed: u64, points: usize) {
    let mut rng = SplitMix64(seed);
    for _ in 0..points {
        let p = [0, 1, 2].map(|_| 6.0 * rng.next_f64() - 3.0);
        let p = [p[0], p[1], p[2] / 3.0 + 1.0];
        let brute = brute_distance(&map.faces, p);
        for cutoff in [0.05, 0.5, 100.0] {
            let want = if brute < cutoff { brute } else { f64::INFINITY };
            assert_eq!(
                map.min_face_distance(p, cutoff),
                want,
                "p = {p:?}, cutoff {cutoff}"
            );
            assert_eq!(
                map.collides(p, cutoff),
                brute < cutoff,
                "p = {p:?}, r {cutoff}"
            );
        }
    }
}

#[test]
fn face_index_equals_brute_force_on_the_sphere() {
    let map = map_with(vec![
        model("sphere.stl", [0.0, 0.0, 1.0], [0.0; 3], [1.0; 3]),
        model("cube.stl", [2.0, 0.0, 1.0], [0.0, 0.0, 30.0], [0.5; 3]),
    ])
    .unwrap();
    assert_eq!(map.faces.len(), 2352 + 12 + 72);
    check_index_against_brute_force(&map, 7, 3000);
}

/// parameters_obstacles.xml's cube: (0, 0, 1.5), scale (1, 1, 2), dynamic id 1.
fn moving_cube() -> ModelParams {
    ModelParams {
        is_static: PerInstance::One(false),
        id: Some(PerInstance::One(1)),
        ..model("cube.stl", [0.0, 0.0, 1.5], [0.0; 3], [1.0, 1.0, 2.0])
    }
}

fn edge_lengths(f: &Face) -> [f64; 3] {
    [
        norm(sub(f.b_m, f.a_m)),
        norm(sub(f.c_m, f.b_m)),
        norm(sub(f.a_m, f.c_m)),
    ]
}

#[test]
fn the_dynamic_cube_moves_and_rotates_as_the_shipped_hook() {
    let still = ModelParams {
        is_static: PerInstance::One(false),
        id: Some(PerInstance::One(2)),
        ..model("sphere_rough.stl", [0.0, 2.5, 1.5], [0.0; 3], [1.0; 3])
    };
    let mut map = map_with(vec![
        moving_cube(),
        still,
        model(
            "cylinder_rough.stl",
            [-2.5, 2.5, 1.5],
            [0.0; 3],
            [1.0, 1.0, 2.0],
        ),
    ])
    .unwrap();
    assert_eq!((map.obstacles[0].id, map.obstacles[0].is_static), (1, 0));
    assert_eq!((map.obstacles[1].id, map.obstacles[1].is_static), (2, 0));
    assert_eq!((map.obstacles[2].id, map.obstacles[2].is_static), (-1, 1));
    let initial = map.faces.clone();
    let lengths0: Vec<[f64; 3]> = model_faces(&map, 0).iter().map(edge_lengths).collect();
    let dt = 0.1;
    // The hook by hand: v starts at +0.1, turns beyond ±1.5; x += v dt; rot_x += 5 dt.
    let (mut x, mut v, mut rot) = (0.0f64, 0.1f64, 0.0f64);
    let mut turns = 0;
    for step in 1..=500 {
        let t = step as f64 * dt;
        let before = allocations();
        map.update_dynamic(t, dt);
        assert_eq!(allocations() - before, 0, "update_dynamic allocated");
        let v_before = v;
        if x > 1.5 {
            v = -0.1;
        }
        if x < -1.5 {
            v = 0.1;
        }
        if v != v_before {
            turns += 1;
        }
        x += v * dt;
        rot += 5.0 * dt;
        let ob = map.obstacles[0];
        assert!(
            (ob.position_m[0] - x).abs() < 1e-12,
            "step {step}: x {} vs {x}",
            ob.position_m[0]
        );
        assert_eq!([ob.position_m[1], ob.position_m[2]], [0.0, 1.5]);
        assert!((ob.rotation_rad[0] - rot.to_radians()).abs() < 1e-12);
        assert_eq!(ob.scale, [1.0, 1.0, 2.0]);
        if step % 50 == 0 {
            // The faces are those of a cube freshly placed at the current pose.
            let fresh = map_with(vec![model(
                "cube.stl",
                ob.position_m,
                [rot, 0.0, 0.0],
                [1.0, 1.0, 2.0],
            )])
            .unwrap();
            for (k, (f, g)) in model_faces(&map, 0)
                .iter()
                .zip(model_faces(&fresh, 0))
                .enumerate()
            {
                assert!(
                    close(f.a_m, g.a_m, 1e-9) && close(f.b_m, g.b_m, 1e-9),
                    "step {step} face {k}"
                );
                assert!(
                    close(f.c_m, g.c_m, 1e-9) && close(f.normal, g.normal, 1e-9),
                    "step {step} face {k}"
                );
            }
            for (l, l0) in model_faces(&map, 0).iter().map(edge_lengths).zip(&lengths0) {
                assert!(close(l, *l0, 1e-12), "edges {l:?} vs {l0:?}");
            }
            assert_outward(model_faces(&map, 0), "moving cube");
            check_index_against_brute_force(&map, step, 200);
        }
    }
    // Up to 1.5 (150 steps), down to −1.5 (300 more), then up again.
    assert_eq!(turns, 2);
    assert!(x > -1.5 && x < -0.5 && v > 0.0, "x = {x}, v = {v}");
    // The id-2 model, the static model and the walls never moved.
    assert_eq!(&map.faces[12..], &initial[12..]);
    assert_eq!(map.obstacles[1].position_m, [0.0, 2.5, 1.5]);
}

#[test]
fn shills_surround_a_placed_cylinder() {
    let p = ShillParams::default(); // dim 2, cut at 0.7 m, spacing 0.1 m
    let centre = [2.0, 3.0, 1.0];
    let map = map_with(vec![model(
        "cylinder.stl",
        centre,
        [0.0; 3],
        [1.0, 1.0, 2.0],
    )])
    .unwrap();
    let plain = Map::from_params(&MapParams::default()).unwrap();
    let walls = generate_shills(&plain, &p);
    let all = generate_shills(&map, &p);
    assert_eq!(walls.len(), 1204);
    let on_model: Vec<_> = all
        .iter()
        .filter(|s| (s.position_m[0] - centre[0]).hypot(s.position_m[1] - centre[1]) < 1.0)
        .collect();
    assert_eq!(all.len(), walls.len() + on_model.len());
    // A ring around the circle of radius 0.5 (perimeter 3.14 m): no gap wider than the
    // spacing, no two points closer than half of it (the de-duplication radius).
    let mut angles: Vec<f64> = on_model
        .iter()
        .map(|s| (s.position_m[1] - centre[1]).atan2(s.position_m[0] - centre[0]))
        .collect();
    angles.sort_by(f64::total_cmp);
    assert!(
        angles.len() >= 32,
        "{} shills on the cylinder",
        angles.len()
    );
    for (k, a) in angles.iter().enumerate() {
        let next = angles
            .get(k + 1)
            .copied()
            .unwrap_or(angles[0] + std::f64::consts::TAU);
        let gap_m = 0.5 * (next - a);
        assert!(
            (0.05..=0.1 + 1e-9).contains(&gap_m),
            "gap {gap_m} m after angle {a}"
        );
    }
    for s in &on_model {
        let d = [s.position_m[0] - centre[0], s.position_m[1] - centre[1]];
        let r = d[0].hypot(d[1]);
        assert!((0.49..=0.5 + 1e-6).contains(&r), "r = {r}");
        assert_eq!(s.position_m[2], 0.7);
        let cos = (d[0] * s.direction[0] + d[1] * s.direction[1]) / r;
        assert!(
            cos > 0.99,
            "direction {:?} not outward at {:?}",
            s.direction,
            s.position_m
        );
        assert_eq!(s.direction[2], 0.0);
    }
}

#[test]
fn instances_follow_the_originals_columns() {
    let m = ModelParams {
        position_m: PerInstance::Many(vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]),
        is_static: PerInstance::Many(vec![false, true, false]),
        id: Some(PerInstance::Many(vec![4, 9, 5])),
        scale: PerInstance::Many(vec![[0.5; 3]]),
        ..ModelParams::new(stl("cube.stl"), [0.0; 3])
    };
    let inst = m.instances().unwrap();
    assert_eq!(inst.len(), 3);
    assert_eq!(inst.iter().map(|i| i.id).collect::<Vec<_>>(), [4, -1, 5]);
    assert!(inst.iter().all(|i| i.scale == [0.5; 3]));
    let map = map_with(vec![m.clone()]).unwrap();
    assert_eq!(map.obstacles[1].first_face, 12);
    assert_eq!(map.obstacles[2].position_m, [2.0, 0.0, 0.0]);
    let bad = ModelParams {
        rotation_deg: PerInstance::Many(vec![[0.0; 3]; 2]),
        ..m.clone()
    };
    assert_eq!(
        bad.instances().unwrap_err(),
        ModelParamsError::Count {
            field: "rotation_deg",
            found: 2,
            expected: 3
        }
    );
    let e = map_with(vec![bad]).unwrap_err();
    assert!(e.to_string().starts_with("map.model[0] ("), "{e}");
    let no_id = ModelParams { id: None, ..m };
    assert_eq!(
        no_id.instances().unwrap_err(),
        ModelParamsError::MissingId { instance: 0 }
    );
}

const SCENARIO: &str = r#"name = "models"
number = 2
time_max = 1
sample_time_motion = 0.1
sample_time_control_upper = 0.1
sample_time_control_bottom = 0.1
motion_model_type = "point_mass"
swarm_algorithm_type = "vasarhelyi"
evaluation_metric_type = "evaluation_0"

[initial]
kind = "grid"
columns = 2
spacing_m = 1.0
origin_m = [0, 0, 1]

[map]
x_range = [-5, 5]
y_range = [-5, 5]
z_range = [0, 3]

[[map.model]]
stl = "meshes/cube.stl"
position_m = [0, 0, 1.5]
rotation_deg = [0, 0, 0]
scale = [1, 1, 2]
color = [1, 0, 0]
alpha = 1
static = false
id = 1

[[map.model]]
stl = "meshes/cube.stl"
position_m = [[-2.5, 2.5, 1.5], [2.5, 2.5, 1.5]]
scale = [0.5, 0.5, 0.5]
"#;

#[test]
fn a_scenario_with_models_loads() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/cube.stl"), ascii_stl(&UNIT_CUBE)).unwrap();
    let file = dir.path().join("scenario.toml");
    std::fs::write(&file, SCENARIO).unwrap();
    let s = load_file(&file, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.map.model.len(), 2);
    assert_eq!(s.map.model[0].stl, dir.path().join("meshes/cube.stl"));
    assert_eq!(s.map.model[0].id, Some(PerInstance::One(1)));
    assert_eq!(s.map.model[1].instances().unwrap().len(), 2);
    let map = Map::from_params(&s.map).unwrap();
    assert_eq!(map.obstacles.len(), 3 + 6);
    assert_eq!(map.faces.len(), 36 + 72);
    assert_eq!((map.obstacles[0].id, map.obstacles[0].is_static), (1, 0));
    assert_eq!(map.obstacles[2].position_m, [2.5, 2.5, 1.5]);
    // The resolved scenario writes and reads back unchanged.
    let mut back = load_str(&s.to_toml_string(), None, &[]).unwrap();
    back.origin = s.origin.clone();
    assert_eq!(back, s);
}

#[test]
fn bad_models_in_a_scenario_name_the_line() {
    let err = |text: String| {
        load_str(&text, Some(Path::new("cfg/x.toml")), &[])
            .unwrap_err()
            .to_string()
    };
    let no_id = SCENARIO.replace("id = 1\n", "");
    let e = err(no_id);
    assert!(e.starts_with("cfg/x.toml:29: map.model[0].static"), "{e}");
    let mismatch = SCENARIO.replace(
        "scale = [0.5, 0.5, 0.5]",
        "scale = [[1, 1, 1], [1, 1, 1], [1, 1, 1]]",
    );
    let e = err(mismatch);
    assert!(e.starts_with("cfg/x.toml:35: map.model[1].scale"), "{e}");
    assert!(e.contains("3 values but another field has 2"), "{e}");
    let unknown = SCENARIO.replace("alpha = 1", "alpah = 1");
    let e = err(unknown);
    assert!(e.contains("map.model[0].alpah"), "{e}");
    let wrong = SCENARIO.replace("position_m = [0, 0, 1.5]", "position_m = [0, 1.5]");
    let e = err(wrong);
    assert!(
        e.starts_with("cfg/x.toml:24: map.model[0].position_m"),
        "{e}"
    );
    // Relative paths without a file stay relative.
    let s = load_str(SCENARIO, None, &[]).unwrap();
    assert_eq!(s.map.model[0].stl, Path::new("meshes/cube.stl"));
    let s = load_str(SCENARIO, Some(Path::new("cfg/x.toml")), &[]).unwrap();
    assert_eq!(s.map.model[0].stl, Path::new("cfg/meshes/cube.stl"));
}

#[test]
fn the_obstacles_scenario_map_builds_in_the_originals_order() {
    // parameters_obstacles.xml: map ±5 × ±5 × [0, 3] and its four models.
    let mut models = vec![moving_cube()];
    for (name, position_m, scale) in [
        ("cylinder_rough.stl", [-2.5, 2.5, 1.5], [1.0, 1.0, 2.0]),
        ("ring_rough.stl", [2.5, 2.5, 1.5], [1.0; 3]),
        ("sphere_rough.stl", [0.0, 2.5, 1.5], [1.0; 3]),
    ] {
        models.push(model(name, position_m, [0.0; 3], scale));
    }
    let map = Map::from_params(&MapParams {
        x_range: Some([-5.0, 5.0]),
        y_range: Some([-5.0, 5.0]),
        z_range: Some([0.0, 3.0]),
        model: models,
        ..MapParams::default()
    })
    .unwrap();
    let ids: Vec<i32> = map.obstacles.iter().map(|o| o.id).collect();
    assert_eq!(ids, [1, -1, -1, -1, -2, -2, -2, -2, -2, -2]);
    let firsts: Vec<u32> = map.obstacles.iter().map(|o| o.first_face).collect();
    assert_eq!(firsts, [0, 12, 56, 188, 304, 316, 328, 340, 352, 364]);
    assert_eq!(map.faces.len(), 376);
    // The sphere's vertex mean sits at c + p: the placement keeps it where the STL had it.
    let sphere = model_faces(&map, 3);
    let mean = vertex_mean(
        &sphere
            .iter()
            .map(|f| [f.a_m, f.b_m, f.c_m])
            .collect::<Vec<_>>(),
    );
    let c = [-0.001878, -0.037410, 0.013729];
    assert!(
        close(mean, [c[0], 2.5 + c[1], 1.5 + c[2]], 1e-6),
        "{mean:?}"
    );
}

/// A UV sphere of about `2·rings·segments` faces with no vertex shared exactly between two
/// faces (each face's corners scaled by its own 1 + k·1e-12) and every other face wound
/// backwards: a triangle soup, one orientation patch per face, as an unwelded export gives.
fn sphere_soup(rings: usize, segments: usize) -> Vec<Triangle> {
    use std::f64::consts::PI;
    let at = |r: usize, s: usize| {
        let (th, ph) = (
            PI * r as f64 / rings as f64,
            2.0 * PI * s as f64 / segments as f64,
        );
        [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]
    };
    let mut tris = Vec::new();
    for r in 0..rings {
        for s in 0..segments {
            let (a, b) = (at(r, s), at(r, s + 1));
            let (c, d) = (at(r + 1, s), at(r + 1, s + 1));
            if r > 0 {
                tris.push([a, c, b]);
            }
            if r + 1 < rings {
                tris.push([b, c, d]);
            }
        }
    }
    for (k, t) in tris.iter_mut().enumerate() {
        let f = 1.0 + (k % 97 + 1) as f64 * 1e-12;
        *t = t.map(|v| v.map(|x| x * f));
        if k % 2 == 1 {
            t.swap(1, 2);
        }
    }
    tris
}

/// The placed faces of `tris` as one model of a map without walls or shills.
fn soup_map(tris: &[Triangle], dir: &Path) -> Map {
    let path = dir.join("soup.stl");
    std::fs::write(&path, ascii_stl(tris)).unwrap();
    Map::from_params(&MapParams {
        model: vec![ModelParams::new(&path, [0.0, 0.0, 5.0])],
        x_range: None,
        y_range: None,
        z_range: None,
        shill: ShillParams {
            activate: false,
            ..ShillParams::default()
        },
        ..MapParams::default()
    })
    .unwrap()
}

#[test]
fn a_triangle_soup_gets_outward_normals() {
    // One patch per face: every face is decided by its own parity rays (the case that was
    // quadratic). The sphere's faces must all point away from its centre.
    let dir = tempfile::tempdir().unwrap();
    let tris = sphere_soup(40, 50);
    let map = soup_map(&tris, dir.path());
    let faces = model_faces(&map, 0);
    assert_eq!(faces.len(), tris.len());
    let mean = faces.iter().map(centroid).fold([0.0; 3], |m, g| {
        [0, 1, 2].map(|k| m[k] + g[k] / faces.len() as f64)
    });
    for (k, f) in faces.iter().enumerate() {
        assert!(
            dot(f.normal, sub(centroid(f), mean)) > 0.0,
            "face {k} points inward"
        );
    }
}

/// Brute-force parity of the original's kind (every face against every face, three rays), the
/// "before" of the benchmark below.
fn brute_soup_normals(tris: &[Triangle]) -> usize {
    let dirs = [
        [0.5773502691896258, 0.6123724356957945, 0.5400617248673217],
        [-0.3826834323650898, 0.7071067811865475, -0.5946035575013605],
        [0.2672612419124244, -0.5345224838248488, -0.8017837257372732],
    ];
    let hits = |p: V3, d: V3, [a, b, c]: &Triangle| {
        let (e1, e2) = (sub(*b, *a), sub(*c, *a));
        let h = cross(d, e2);
        let det = dot(e1, h);
        if det == 0.0 {
            return false;
        }
        let s = sub(p, *a);
        let u = dot(s, h) / det;
        let q = cross(s, e1);
        let v = dot(d, q) / det;
        (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && dot(e2, q) / det > 0.0
    };
    let mut flipped = 0;
    for t in tris {
        let n = cross(sub(t[0], t[1]), sub(t[2], t[1]));
        let g = [0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0 + 1e-6 * n[k]);
        let votes = dirs
            .iter()
            .filter(|&&d| tris.iter().filter(|u| hits(g, d, u)).count() % 2 == 1)
            .count();
        flipped += usize::from(votes >= 2);
    }
    flipped
}

/// `cargo nextest run -p coflyers-sim --run-ignored only soup_loading_time`: load times of a
/// 20k- and a 200k-face triangle soup (printed, not asserted), with the brute-force parity the
/// loader used before for the 20k soup.
#[test]
#[ignore = "benchmark: prints times"]
fn soup_loading_time() {
    let dir = tempfile::tempdir().unwrap();
    for (rings, segments) in [(100, 100), (300, 334)] {
        let tris = sphere_soup(rings, segments);
        let t0 = std::time::Instant::now();
        let map = soup_map(&tris, dir.path());
        let load_s = t0.elapsed().as_secs_f64();
        println!(
            "soup of {} faces: map with the model built in {load_s:.2} s",
            map.faces.len()
        );
        if tris.len() <= 20_000 {
            let t0 = std::time::Instant::now();
            let flipped = brute_soup_normals(&tris);
            println!(
                "  brute-force parity of all {} faces (the old cost): {:.2} s ({flipped} flipped)",
                tris.len(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
}
