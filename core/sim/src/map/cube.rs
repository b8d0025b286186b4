//! The unit cube mesh (`cube.stl`) and axis-aligned boxes built from it.

use coflyers_abi::env::Face;

use crate::math::{V3, cross, dot, norm, sub};

const P: f64 = 0.5;
const M: f64 = -0.5;

/// The 12 triangles of the shipped `cube.stl`, vertices A, B, C in file order, on [−0.5, 0.5]³.
///
/// Faces 0–1 are z = +0.5, 2–3 z = −0.5, 4–5 y = −0.5, 6–7 x = −0.5, 8–9 y = +0.5,
/// 10–11 x = +0.5 (0-based). The order fixes the order of map faces and shill agents.
pub const UNIT_CUBE: [[V3; 3]; 12] = [
    [[P, P, P], [M, P, P], [M, M, P]],
    [[P, P, P], [M, M, P], [P, M, P]],
    [[P, P, M], [M, P, M], [M, M, M]],
    [[P, P, M], [M, M, M], [P, M, M]],
    [[M, M, P], [P, M, P], [P, M, M]],
    [[M, M, P], [M, M, M], [P, M, M]],
    [[M, P, P], [M, M, P], [M, M, M]],
    [[M, P, P], [M, P, M], [M, M, M]],
    [[P, P, P], [M, P, P], [M, P, M]],
    [[P, P, P], [P, P, M], [M, P, M]],
    [[P, P, P], [P, M, P], [P, M, M]],
    [[P, P, P], [P, P, M], [P, M, M]],
];

/// The 12 faces of the box `[lo_m, hi_m]`, in [`UNIT_CUBE`] order, with outward unit normals.
///
/// Each unit-cube coordinate −0.5 maps to `lo_m` and +0.5 to `hi_m`. This is the original's
/// placement `v' = (v − c)∘s + c + p` (c = 0, no rotation) with `s = hi − lo` and
/// `p = (lo + hi)/2`, except that the box faces land exactly on `lo_m` and `hi_m` instead of
/// within a rounding error of them.
pub fn box_faces(lo_m: V3, hi_m: V3) -> [Face; 12] {
    let place = |v: V3| -> V3 {
        let mut r = [0.0; 3];
        for k in 0..3 {
            r[k] = if v[k] > 0.0 { hi_m[k] } else { lo_m[k] };
        }
        r
    };
    let centre = [
        0.5 * (lo_m[0] + hi_m[0]),
        0.5 * (lo_m[1] + hi_m[1]),
        0.5 * (lo_m[2] + hi_m[2]),
    ];
    UNIT_CUBE.map(|[a, b, c]| {
        let (a_m, b_m, c_m) = (place(a), place(b), place(c));
        Face {
            a_m,
            b_m,
            c_m,
            normal: outward_normal(a_m, b_m, c_m, centre),
        }
    })
}

/// The unit normal `normalise((A − B) × (C − B))`, flipped if it points towards `centre`.
///
/// The original flips it when `centroid + 1e-5·n` lies inside the model (§5.4); for a convex
/// solid such as a box this is the same as pointing away from the solid's centre.
fn outward_normal(a: V3, b: V3, c: V3, centre: V3) -> V3 {
    let raw = cross(sub(a, b), sub(c, b));
    let len = norm(raw);
    let n = raw.map(|x| x / len);
    let centroid = [
        (a[0] + b[0] + c[0]) / 3.0,
        (a[1] + b[1] + c[1]) / 3.0,
        (a[2] + b[2] + c[2]) / 3.0,
    ];
    if dot(n, sub(centroid, centre)) < 0.0 {
        [-n[0], -n[1], -n[2]]
    } else {
        n
    }
}
