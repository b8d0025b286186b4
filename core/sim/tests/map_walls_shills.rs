//! Range walls, face queries, out-of-map box and shill agents of the map module.

use coflyers_abi::env::{Face, ShillAgent};
use coflyers_sim::map::geometry::point_triangle_distance;
use coflyers_sim::map::{Map, MapError, UNIT_CUBE, WALL_ID, generate_shills};
use coflyers_sim::scenario::{MapParams, ShillParams};

fn default_map() -> Map {
    Map::from_params(&MapParams::default()).expect("default map")
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn close3(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| close(a[k], b[k], tol))
}

/// SplitMix64, enough for reproducible test inputs.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn centroid(f: &Face) -> [f64; 3] {
    [0, 1, 2].map(|k| (f.a_m[k] + f.b_m[k] + f.c_m[k]) / 3.0)
}

#[test]
fn default_map_has_six_walls_with_the_golden_centres_and_scales() {
    let map = default_map();
    assert!(map.is_active());
    assert_eq!(map.obstacles.len(), 6);
    assert_eq!(map.faces.len(), 72);
    let golden = [
        ([-15.15, 0.0, 1.0], [0.3, 30.0, 2.0]),
        ([15.15, 0.0, 1.0], [0.3, 30.0, 2.0]),
        ([0.0, -15.15, 1.0], [30.0, 0.3, 2.0]),
        ([0.0, 15.15, 1.0], [30.0, 0.3, 2.0]),
        ([0.0, 0.0, -0.01], [30.0, 30.0, 0.02]),
        ([0.0, 0.0, 2.01], [30.0, 30.0, 0.02]),
    ];
    for (k, (ob, (centre, scale))) in map.obstacles.iter().zip(golden).enumerate() {
        assert_eq!(ob.id, WALL_ID);
        assert_eq!(ob.is_static, 1);
        assert_eq!(ob.first_face, 12 * k as u32);
        assert_eq!(ob.face_count, 12);
        assert_eq!(ob.rotation_rad, [0.0; 3]);
        assert!(
            close3(ob.position_m, centre, 1e-12),
            "wall {k}: {:?}",
            ob.position_m
        );
        assert!(close3(ob.scale, scale, 1e-12), "wall {k}: {:?}", ob.scale);
    }
    assert_eq!(map.arena.min_m, [-15.0, -15.0, 0.0]);
    assert_eq!(map.arena.max_m, [15.0, 15.0, 2.0]);
    assert_eq!(map.arena.walled_axes, 0b111);
    assert_eq!(map.arena.periodic_axes, 0);
}

#[test]
fn wall_faces_follow_cube_stl_order_with_outward_unit_normals() {
    let map = default_map();
    for (k, ob) in map.obstacles.iter().enumerate() {
        let faces = &map.faces[12 * k..12 * k + 12];
        for (t, f) in faces.iter().enumerate() {
            // Every vertex is the slab corner selected by the unit-cube signs.
            for (v, unit) in [f.a_m, f.b_m, f.c_m].into_iter().zip(UNIT_CUBE[t]) {
                let expected = [0, 1, 2].map(|a| ob.position_m[a] + unit[a] * ob.scale[a]);
                assert!(
                    close3(v, expected, 1e-12),
                    "wall {k} face {t}: {v:?} vs {expected:?}"
                );
            }
            let n = f.normal;
            assert!(close(
                (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt(),
                1.0,
                1e-15
            ));
            let out = centroid(f);
            let d: f64 = (0..3).map(|a| n[a] * (out[a] - ob.position_m[a])).sum();
            assert!(
                d > 0.0,
                "wall {k} face {t}: normal {n:?} points into the slab"
            );
        }
    }
    // The first face of the x_min wall is cube.stl's z = +0.5 face: normal +z.
    assert_eq!(map.faces[0].a_m, [-15.0, 15.0, 2.0]);
    assert_eq!(map.faces[0].normal, [0.0, 0.0, 1.0]);
    // cube.stl faces 11-12 are x = +0.5: the x_min wall's inner faces, normal +x.
    assert_eq!(map.faces[10].normal, [1.0, 0.0, 0.0]);
    assert_eq!(map.faces[11].normal, [1.0, 0.0, 0.0]);
}

#[test]
fn inner_wall_faces_lie_exactly_on_the_range() {
    let map = default_map();
    // (wall, axis, bound, inward normal sign)
    let inner = [
        (0, 0, -15.0, 1.0),
        (1, 0, 15.0, -1.0),
        (2, 1, -15.0, 1.0),
        (3, 1, 15.0, -1.0),
    ];
    let inner = inner
        .into_iter()
        .chain([(4, 2, 0.0, 1.0), (5, 2, 2.0, -1.0)]);
    for (wall, axis, bound, sign) in inner {
        let faces: Vec<&Face> = map.faces[12 * wall..12 * wall + 12]
            .iter()
            .filter(|f| f.normal[axis] == sign)
            .collect();
        assert_eq!(faces.len(), 2, "wall {wall}");
        for f in faces {
            for v in [f.a_m, f.b_m, f.c_m] {
                assert_eq!(v[axis], bound, "wall {wall}");
            }
        }
    }
}

#[test]
fn out_of_map_box_is_the_box_of_wall_centres() {
    let map = default_map();
    let (lo, hi) = map.out_of_map_box();
    assert!(close3(lo, [-15.15, -15.15, -0.01], 1e-12), "{lo:?}");
    assert!(close3(hi, [15.15, 15.15, 2.01], 1e-12), "{hi:?}");
    assert!(!map.out_of_map([0.0, 0.0, 1.0]));
    assert!(!map.out_of_map([15.1, -15.1, 2.005]));
    assert!(map.out_of_map([15.2, 0.0, 1.0]));
    assert!(map.out_of_map([0.0, -15.2, 1.0]));
    assert!(map.out_of_map([0.0, 0.0, -0.02]));
    assert!(map.out_of_map([0.0, 0.0, 2.02]));
}

#[test]
fn no_map_means_everything_is_out_of_map_and_no_faces() {
    for map in [
        Map::empty(),
        Map::from_params(&MapParams {
            activate: false,
            ..MapParams::default()
        })
        .unwrap(),
    ] {
        assert!(!map.is_active());
        assert!(map.faces.is_empty() && map.obstacles.is_empty());
        assert!(map.out_of_map([0.0, 0.0, 1.0]));
        assert_eq!(
            map.min_face_distance([0.0; 3], f64::INFINITY),
            f64::INFINITY
        );
        assert!(!map.collides([0.0; 3], 1e9));
        assert_eq!(map.arena.walled_axes, 0);
        let shills = generate_shills(&map, &ShillParams::default());
        assert!(shills.is_empty());
    }
}

#[test]
fn inactive_map_keeps_ranges_and_periodic_axes_for_wrapping() {
    let p = MapParams {
        activate: false,
        activate_periodic_boundary: true,
        ..MapParams::default()
    };
    let map = Map::from_params(&p).unwrap();
    assert_eq!(map.arena.min_m, [-15.0, -15.0, 0.0]);
    assert_eq!(map.arena.periodic_axes, 0b111);
    assert_eq!(map.arena.walled_axes, 0);
}

#[test]
fn axis_without_range_has_no_walls_and_is_unbounded() {
    let p = MapParams {
        z_range: None,
        ..MapParams::default()
    };
    let map = Map::from_params(&p).unwrap();
    assert_eq!(map.obstacles.len(), 4);
    assert_eq!(map.faces.len(), 48);
    // The x and y walls are sized with z in [0, 1], as in the original.
    assert!(close3(
        map.obstacles[0].position_m,
        [-15.15, 0.0, 0.5],
        1e-12
    ));
    assert!(close3(map.obstacles[0].scale, [0.3, 30.0, 1.0], 1e-12));
    assert_eq!(map.arena.walled_axes, 0b011);
    assert_eq!(map.arena.min_m[2], f64::NEG_INFINITY);
    // Divergence (bug #18): the original's box would be z in [0.5, 0.5].
    assert!(!map.out_of_map([0.0, 0.0, 100.0]));
    assert!(map.out_of_map([16.0, 0.0, 0.5]));
}

#[test]
fn invalid_ranges_and_shill_parameters_name_the_field() {
    let p = MapParams {
        x_range: Some([3.0, 1.0]),
        ..MapParams::default()
    };
    let e = Map::from_params(&p).unwrap_err();
    assert_eq!(e.to_string(), "map.x_range: min 3 must be < max 1");
    let p = MapParams {
        z_range: Some([0.0, f64::NAN]),
        ..MapParams::default()
    };
    assert!(matches!(
        Map::from_params(&p),
        Err(MapError::RangeNotFinite { axis: 'z', .. })
    ));
    let shill = ShillParams {
        dim: 4,
        ..ShillParams::default()
    };
    let p = MapParams {
        shill: shill.clone(),
        ..MapParams::default()
    };
    assert_eq!(
        Map::from_params(&p).unwrap_err().to_string(),
        "map.shill.dim: 4 must be 2 or 3"
    );
    let p = MapParams {
        shill: ShillParams {
            spacing_m: 0.0,
            ..ShillParams::default()
        },
        ..MapParams::default()
    };
    assert_eq!(
        Map::from_params(&p).unwrap_err(),
        MapError::ShillSpacing(0.0)
    );
    // Unused shill parameters are not checked.
    let shill = ShillParams {
        activate: false,
        dim: 9,
        ..ShillParams::default()
    };
    assert!(
        Map::from_params(&MapParams {
            shill,
            ..MapParams::default()
        })
        .is_ok()
    );
}

#[test]
fn point_triangle_distance_hand_cases() {
    let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let d = |p| point_triangle_distance(p, a, b, c);
    // Projection inside: distance to the plane.
    assert_eq!(d([0.25, 0.25, 2.0]), 2.0);
    assert_eq!(d([0.25, 0.25, -3.0]), 3.0);
    // On the triangle.
    assert_eq!(d([0.2, 0.3, 0.0]), 0.0);
    // Edge AB, perpendicular foot on the edge.
    assert_eq!(d([0.5, -1.0, 0.0]), 1.0);
    assert!(close(d([0.5, -1.0, 1.0]), 2f64.sqrt(), 1e-15));
    // Hypotenuse BC.
    assert!(close(d([1.0, 1.0, 0.0]), 0.5f64.sqrt(), 1e-15));
    // Vertices.
    assert!(close(d([2.0, -1.0, 0.0]), 2f64.sqrt(), 1e-15));
    assert!(close(d([-1.0, -1.0, 3.0]), 11f64.sqrt(), 1e-15));
    assert!(close(d([-1.0, 3.0, 0.0]), 5f64.sqrt(), 1e-15));
    // The vertex order (orientation) does not matter.
    assert_eq!(point_triangle_distance([0.25, 0.25, 2.0], a, c, b), 2.0);
    // Degenerate triangle: distance to its edges.
    assert_eq!(point_triangle_distance([0.5, 1.0, 0.0], a, b, b), 1.0);
}

#[test]
fn face_queries_in_the_default_map() {
    let map = default_map();
    assert_eq!(map.min_face_distance([0.0, 0.0, 1.0], f64::INFINITY), 1.0);
    assert_eq!(map.min_face_distance([0.0, 0.0, 1.0], 0.5), f64::INFINITY);
    assert_eq!(map.min_face_distance([0.0, 0.0, 0.7], 1.0), 0.7);
    assert!(!map.collides([0.0, 0.0, 1.0], 1.0));
    assert!(map.collides([0.0, 0.0, 1.0], 1.0 + 1e-12));
    let near = map.min_face_distance([14.9, 3.0, 1.0], 1.0);
    assert!(close(near, 0.1, 1e-12), "{near}");
    assert!(map.collides([14.9, 3.0, 1.0], 0.2));
    assert!(!map.collides([14.7, 3.0, 1.0], 0.2));
    // Outside the arena the outer faces count too.
    assert!(close(
        map.min_face_distance([15.5, 0.0, 1.0], 1.0),
        0.2,
        1e-12
    ));
}

#[test]
fn face_queries_match_brute_force_on_random_points() {
    let map = Map::from_params(&MapParams {
        x_range: Some([-3.0, 4.0]),
        y_range: Some([-2.0, 5.0]),
        z_range: Some([0.0, 2.5]),
        ..MapParams::default()
    })
    .unwrap();
    let mut rng = Rng(7);
    for _ in 0..20_000 {
        let p = [
            rng.uniform(-5.0, 6.0),
            rng.uniform(-4.0, 7.0),
            rng.uniform(-1.0, 3.5),
        ];
        let cutoff = rng.uniform(0.0, 2.0);
        let brute = map
            .faces
            .iter()
            .map(|f| point_triangle_distance(p, f.a_m, f.b_m, f.c_m))
            .fold(f64::INFINITY, f64::min);
        assert_eq!(map.min_face_distance(p, f64::INFINITY), brute, "{p:?}");
        let within = if brute < cutoff { brute } else { f64::INFINITY };
        assert_eq!(
            map.min_face_distance(p, cutoff),
            within,
            "{p:?} cutoff {cutoff}"
        );
        assert_eq!(map.collides(p, cutoff), brute < cutoff, "{p:?} r {cutoff}");
    }
}

#[test]
fn face_queries_match_brute_force_with_many_models() {
    // The default walls plus 300 small random triangles in 60 models (more models than fit
    // under one index node), added by hand.
    let mut map = default_map();
    let mut rng = Rng(21);
    for m in 0..60 {
        let first = map.faces.len() as u32;
        let c = [
            rng.uniform(-14.0, 14.0),
            rng.uniform(-14.0, 14.0),
            rng.uniform(0.0, 2.0),
        ];
        for _ in 0..5 {
            let mut v = || [0, 1, 2].map(|k| c[k] + rng.uniform(-0.5, 0.5));
            let (a_m, b_m, c_m) = (v(), v(), v());
            map.faces.push(Face {
                a_m,
                b_m,
                c_m,
                normal: [0.0, 0.0, 1.0],
            });
        }
        map.obstacles.push(coflyers_abi::env::ObstacleView {
            id: m,
            first_face: first,
            face_count: 5,
            ..Default::default()
        });
    }
    map.rebuild_index();
    for _ in 0..20_000 {
        let p = [
            rng.uniform(-16.0, 16.0),
            rng.uniform(-16.0, 16.0),
            rng.uniform(-0.5, 2.5),
        ];
        let cutoff = rng.uniform(0.0, 1.0);
        let brute = map
            .faces
            .iter()
            .map(|f| point_triangle_distance(p, f.a_m, f.b_m, f.c_m))
            .fold(f64::INFINITY, f64::min);
        assert_eq!(map.min_face_distance(p, f64::INFINITY), brute, "{p:?}");
        assert_eq!(map.collides(p, cutoff), brute < cutoff, "{p:?} r {cutoff}");
    }
}

fn default_shills() -> Vec<ShillAgent> {
    generate_shills(&default_map(), &ShillParams::default())
}

/// Checks `n` shills from `start` at `first + k·step` (k = 0..n) in the plane z = 0.7.
fn check_run(
    s: &[ShillAgent],
    start: usize,
    n: usize,
    first: [f64; 2],
    step: [f64; 2],
    e: [f64; 3],
) {
    for k in 0..n {
        let sh = &s[start + k];
        let expected = [
            first[0] + k as f64 * step[0],
            first[1] + k as f64 * step[1],
            0.7,
        ];
        assert!(
            close3(sh.position_m, expected, 1e-9),
            "shill {}: {:?}",
            start + k,
            sh.position_m
        );
        assert_eq!(sh.direction, e, "shill {}", start + k);
    }
}

#[test]
fn default_map_gives_1204_shills_in_wall_order() {
    let s = default_shills();
    assert_eq!(s.len(), 1204);
    // x = -15: (-15, -15.0 .. -4.5), then (-15, 15.0 .. -4.4), e = +x.
    check_run(&s, 0, 106, [-15.0, -15.0], [0.0, 0.1], [1.0, 0.0, 0.0]);
    check_run(&s, 106, 195, [-15.0, 15.0], [0.0, -0.1], [1.0, 0.0, 0.0]);
    assert!(close(s[300].position_m[1], -4.4, 1e-9));
    // x = +15, e = -x.
    check_run(&s, 301, 106, [15.0, -15.0], [0.0, 0.1], [-1.0, 0.0, 0.0]);
    check_run(&s, 407, 195, [15.0, 15.0], [0.0, -0.1], [-1.0, 0.0, 0.0]);
    // y = -15, e = +y.
    check_run(&s, 602, 106, [-15.0, -15.0], [0.1, 0.0], [0.0, 1.0, 0.0]);
    check_run(&s, 708, 195, [15.0, -15.0], [-0.1, 0.0], [0.0, 1.0, 0.0]);
    // y = +15, e = -y: the diagonal meets this wall at x = +4.5.
    check_run(&s, 903, 106, [15.0, 15.0], [-0.1, 0.0], [0.0, -1.0, 0.0]);
    check_run(&s, 1009, 195, [-15.0, 15.0], [0.1, 0.0], [0.0, -1.0, 0.0]);
    assert!(close(s[1203].position_m[0], 4.4, 1e-9));
}

#[test]
fn shill_spacing_is_the_parameter_and_no_close_aligned_pair_survives() {
    let s = default_shills();
    for w in s.windows(2) {
        let d = ((w[1].position_m[0] - w[0].position_m[0]).powi(2)
            + (w[1].position_m[1] - w[0].position_m[1]).powi(2))
        .sqrt();
        // Consecutive points are 0.1 apart within a segment; across segments they jump.
        assert!(close(d, 0.1, 1e-9) || d > 1.0, "{:?} -> {:?}", w[0], w[1]);
    }
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let (a, b) = (s[i], s[j]);
            let d = ((a.position_m[0] - b.position_m[0]).powi(2)
                + (a.position_m[1] - b.position_m[1]).powi(2))
            .sqrt();
            let cos: f64 = (0..3).map(|k| a.direction[k] * b.direction[k]).sum();
            assert!(
                !(d < 0.05 && cos > 0.5),
                "shills {i} and {j} are duplicates"
            );
        }
    }
}

#[test]
fn deduplication_keeps_shills_near_the_origin() {
    // A wall through the origin: the original (bug #9) would move the deleted diagonal duplicate
    // of the x = 0 wall to (0, 0) and let it delete the real shill there.
    let p = MapParams {
        x_range: Some([0.0, 10.0]),
        y_range: Some([-5.0, 5.0]),
        ..MapParams::default()
    };
    let s = generate_shills(&Map::from_params(&p).unwrap(), &ShillParams::default());
    assert_eq!(s.len(), 4 * (36 + 66 - 1));
    let at_origin = s
        .iter()
        .filter(|sh| sh.position_m[0].abs() < 1e-9 && sh.position_m[1].abs() < 1e-9)
        .count();
    assert_eq!(at_origin, 1);
}

#[test]
#[should_panic(expected = "map.shill.dim: 4 must be 2 or 3")]
fn generating_shills_with_invalid_parameters_panics() {
    let shill = ShillParams {
        dim: 4,
        ..ShillParams::default()
    };
    generate_shills(&default_map(), &shill);
}

#[test]
fn shills_off_and_cut_above_the_walls_give_nothing() {
    let off = ShillParams {
        activate: false,
        ..ShillParams::default()
    };
    assert!(generate_shills(&default_map(), &off).is_empty());
    let above = ShillParams {
        height_m: 3.0,
        ..ShillParams::default()
    };
    assert!(generate_shills(&default_map(), &above).is_empty());
}

#[test]
fn dim3_shills_lie_on_the_inner_faces_along_their_normals() {
    let p = MapParams {
        x_range: Some([0.0, 2.0]),
        y_range: Some([0.0, 1.0]),
        z_range: Some([0.0, 1.0]),
        ..MapParams::default()
    };
    let map = Map::from_params(&p).unwrap();
    let shill = ShillParams {
        dim: 3,
        spacing_m: 0.25,
        ..ShillParams::default()
    };
    let s = generate_shills(&map, &shill);
    assert!(!s.is_empty());
    for sh in &s {
        let q = sh.position_m;
        // On the boundary of the box [0,2]x[0,1]x[0,1], direction pointing inwards.
        let on = (0..3).filter(|&k| {
            let hi = [2.0, 1.0, 1.0][k];
            (q[k].abs() < 1e-12 && sh.direction[k] == 1.0)
                || ((q[k] - hi).abs() < 1e-12 && sh.direction[k] == -1.0)
        });
        assert!(on.count() >= 1, "{sh:?}");
        assert!(map.min_face_distance(q, 1.0) < 1e-12, "{sh:?}");
    }
    // The floor (2 x 1 m) is covered: every point of it is within one spacing of a floor shill,
    // and its corners are shills.
    let floor: Vec<[f64; 3]> = s
        .iter()
        .filter(|sh| sh.direction == [0.0, 0.0, 1.0])
        .map(|sh| sh.position_m)
        .collect();
    let nearest = |q: [f64; 3]| {
        floor
            .iter()
            .map(|f| ((f[0] - q[0]).powi(2) + (f[1] - q[1]).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min)
    };
    let mut rng = Rng(3);
    for _ in 0..2000 {
        let q = [rng.uniform(0.0, 2.0), rng.uniform(0.0, 1.0), 0.0];
        assert!(nearest(q) <= 0.25, "{q:?}");
    }
    for corner in [
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 1.0, 0.0],
    ] {
        assert!(nearest(corner) < 1e-12, "{corner:?}");
    }
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let d: f64 = (0..3)
                .map(|k| (s[i].position_m[k] - s[j].position_m[k]).powi(2))
                .sum();
            assert!(
                !(d.sqrt() < 0.125 && s[i].direction == s[j].direction),
                "{i} {j}"
            );
        }
    }
}

#[test]
fn env_view_points_at_the_map_and_shills() {
    let map = default_map();
    let shills = default_shills();
    let v = map.env_view(&shills);
    assert_eq!(v.n_faces, 72);
    assert_eq!(v.n_obstacles, 6);
    assert_eq!(v.n_shills, 1204);
    assert_eq!(v.faces, map.faces.as_ptr());
    assert_eq!(v.obstacles, map.obstacles.as_ptr());
    assert_eq!(v.shills, shills.as_ptr());
    assert_eq!(v.has_terrain, 0);
    assert!(v.terrain.heights_m.is_null());
    assert_eq!(v.arena, map.arena);
}
