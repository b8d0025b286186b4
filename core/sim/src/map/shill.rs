//! Shill agents (`map_module_generate_shill_agent`, §5.7): evenly spaced virtual agents on the
//! walls and obstacles, each with the unit direction pointing into free space.

use std::collections::HashMap;

use coflyers_abi::env::{Face, ShillAgent};

#[cfg(doc)]
use super::MapError;
use super::{Map, validate_shill};
use crate::math::{V3, norm, normalize, sub};
use crate::scenario::ShillParams;

/// Relative tolerance of the dim-3 inside-the-triangle test.
const INSIDE_TOL: f64 = 1e-9;

/// The shill agents of `map` (§5.7): on the inner faces of the range walls and on all model
/// faces, then de-duplicated. Empty when `p.activate` is false or there is no map.
///
/// * `dim = 2`: each face is cut by the plane z = `p.height_m`; a cut segment of length L gives
///   ceil(L / spacing) + 1 evenly spaced points from its first to its second end (both
///   included) at z = `height_m`, directed along the face normal with its z part removed.
/// * `dim = 3`: a skewed grid A + a·e1 + b·e2 per face (a, b multiples of the spacing plus the
///   edge lengths), kept inside the triangle, directed along the face normal.
///
/// De-duplication keeps, in order, each point unless an earlier *kept* point lies closer than
/// spacing/2 with a direction less than 30° apart. Divergence (bug #9): the original also moves
/// every deleted point to (0, 0) and lets it go on deleting, so that real shills near the origin
/// could vanish; here deleted points are simply dropped.
///
/// For the default map this gives 1204 shills: per wall 106 + 196 − 1 (the diagonal point where
/// the wall's two triangles meet is kept once).
///
/// # Panics
/// If `p.activate` and the parameters are invalid (spacing not finite and > 0, dim not 2 or 3,
/// height not finite); [`Map::from_params`] rejects them with a [`MapError`].
pub fn generate_shills(map: &Map, p: &ShillParams) -> Vec<ShillAgent> {
    if !p.activate || !map.is_active() {
        return Vec::new();
    }
    if let Err(e) = validate_shill(p) {
        panic!("generate_shills: {e}");
    }
    let mut candidates = Vec::new();
    for face in map.shill_source_faces() {
        if p.dim == 2 {
            cut_face(face, p.height_m, p.spacing_m, &mut candidates);
        } else {
            grid_face(face, p.spacing_m, &mut candidates);
        }
    }
    deduplicate(candidates, p.spacing_m)
}

/// Appends the points of the cut of `face` by the plane z = `height_m` (dim 2).
///
/// Edges are taken A→B, B→C, C→A; an edge P1→P2 crosses at P1 + t(P2 − P1) with
/// t = (h − z1)/(z2 − z1), valid iff 0 < t ≤ 1. A face with fewer than two crossings gives
/// nothing; with three (a rounding accident the original would crash on), the first two are used.
fn cut_face(face: &Face, height_m: f64, spacing_m: f64, out: &mut Vec<ShillAgent>) {
    let v = [face.a_m, face.b_m, face.c_m];
    let mut ends = [[0.0; 2]; 2];
    let mut found = 0;
    for e in 0..3 {
        let (p1, p2) = (v[e], v[(e + 1) % 3]);
        let t = (height_m - p1[2]) / (p2[2] - p1[2]);
        if t > 0.0 && t <= 1.0 && found < 2 {
            ends[found] = [p1[0] + t * (p2[0] - p1[0]), p1[1] + t * (p2[1] - p1[1])];
            found += 1;
        }
    }
    let n2 = [face.normal[0], face.normal[1]];
    let n2_len = n2[0].hypot(n2[1]);
    if found < 2 || n2_len == 0.0 {
        return;
    }
    let direction = [n2[0] / n2_len, n2[1] / n2_len, 0.0];
    let [p1, p2] = ends;
    let length = (p2[0] - p1[0]).hypot(p2[1] - p1[1]);
    let count = (length / spacing_m).ceil() as usize + 1;
    for k in 0..count {
        let [x, y] = if k + 1 == count {
            p2
        } else {
            let f = k as f64 / (count - 1) as f64;
            [p1[0] + f * (p2[0] - p1[0]), p1[1] + f * (p2[1] - p1[1])]
        };
        out.push(ShillAgent {
            position_m: [x, y, height_m],
            direction,
        });
    }
}

/// Appends the grid points of `face` that lie inside it (dim 3).
///
/// a runs over 0, dr, 2dr, … ≤ |AB| and then |AB| itself (b likewise over |AC|), b fastest; the
/// inside test is u + v ≤ 1 on the barycentric coordinates u = a/|AB|, v = b/|AC|, with a
/// relative tolerance of 1e-9 so that points on edge BC stay in.
fn grid_face(face: &Face, spacing_m: f64, out: &mut Vec<ShillAgent>) {
    let (ab, ac) = (sub(face.b_m, face.a_m), sub(face.c_m, face.a_m));
    let (l1, l2) = (norm(ab), norm(ac));
    if l1 == 0.0 || l2 == 0.0 {
        return;
    }
    let (e1, e2) = (normalize(ab), normalize(ac));
    for a in steps(l1, spacing_m) {
        for b in steps(l2, spacing_m) {
            if a / l1 + b / l2 > 1.0 + INSIDE_TOL {
                continue;
            }
            let position_m: V3 = [0, 1, 2].map(|k| face.a_m[k] + a * e1[k] + b * e2[k]);
            out.push(ShillAgent {
                position_m,
                direction: face.normal,
            });
        }
    }
}

/// 0, dr, 2dr, … while ≤ `length`, then `length` if the last step fell short of it.
fn steps(length: f64, dr: f64) -> impl Iterator<Item = f64> {
    let n = (length / dr).floor() as usize;
    let last_short = (n as f64) * dr < length;
    (0..=n)
        .map(move |k| k as f64 * dr)
        .chain(last_short.then_some(length))
}

/// Keeps each point unless an earlier kept one is closer than `spacing_m / 2` and aligned
/// within 30° (see [`generate_shills`]).
fn deduplicate(points: Vec<ShillAgent>, spacing_m: f64) -> Vec<ShillAgent> {
    let radius = spacing_m / 2.0;
    // Cells a hair wider than the radius, so that rounding never puts a close pair two cells apart.
    let cell_m = radius * (1.0 + 1e-9);
    let cell = |p: V3| p.map(|c| (c / cell_m).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    let mut kept: Vec<ShillAgent> = Vec::with_capacity(points.len());
    for s in points {
        let c = cell(s.position_m);
        let mut duplicate = false;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let key = [c[0] + dx, c[1] + dy, c[2] + dz];
                    for &j in grid.get(&key).map(Vec::as_slice).unwrap_or(&[]) {
                        if close_and_aligned(&kept[j], &s, radius) {
                            duplicate = true;
                            break 'search;
                        }
                    }
                }
            }
        }
        if !duplicate {
            grid.entry(c).or_default().push(kept.len());
            kept.push(s);
        }
    }
    kept
}

/// Distance `< radius` and angle between the directions `< π/6`.
fn close_and_aligned(a: &ShillAgent, b: &ShillAgent, radius: f64) -> bool {
    if norm(sub(a.position_m, b.position_m)) >= radius {
        return false;
    }
    let (da, db) = (a.direction, b.direction);
    let cos = (da[0] * db[0] + da[1] * db[1] + da[2] * db[2]) / (norm(da) * norm(db));
    cos.clamp(-1.0, 1.0).acos() < std::f64::consts::PI / 6.0
}
