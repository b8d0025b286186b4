//! Outward normals of a closed triangle mesh.
//!
//! The original flips each face's normal when `centroid + 1e-5·n` lies inside the model, by
//! casting 50 lidar rays per face (§5.4), which costs O(F²). Here the mesh is first oriented
//! consistently patch by patch, walking the faces across shared edges (vertices welded by
//! exact coordinates), and one point per patch (next to its largest face) is tested by ray
//! parity against the whole mesh; the patch is flipped if that point is inside. Each parity ray
//! visits only the faces over its cell of a [`RayGrid`], so this is near-linear even for a
//! triangle soup of one patch per face, and, for a closed mesh, the original's result: nested shells (a
//! hollow solid) come out right because the parity counts every shell, and an unwelded seam
//! only splits a patch in two. Faces of a patch that cannot be oriented consistently (a
//! Möbius-like contradiction) are tested one by one, as in the original.

use std::collections::HashMap;

use crate::math::{V3, add, cross, dot, norm, normalize, scale, sub};

use super::ray_grid::RayGrid;
use super::stl::Triangle;

/// Directions of the parity rays: irrational-looking, so that grazing an edge or a vertex is
/// unlikely; the majority of three decides.
const RAY_DIRECTIONS: [V3; 3] = [
    [0.5773502691896258, 0.6123724356957945, 0.5400617248673217],
    [-0.3826834323650898, 0.7071067811865475, -0.5946035575013605],
    [0.2672612419124244, -0.5345224838248488, -0.8017837257372732],
];

/// Offset of the test point from a face, as a fraction of the mesh's bounding-box diagonal.
const OFFSET_FRACTION: f64 = 1e-6;

/// The unit normal `normalise((A − B) × (C − B))` of each triangle, flipped to point out of the
/// solid. A degenerate (zero-area) triangle gets the zero vector.
pub(crate) fn outward_normals(tris: &[Triangle]) -> Vec<V3> {
    let raw: Vec<V3> = tris
        .iter()
        .map(|[a, b, c]| normalize(cross(sub(*a, *b), sub(*c, *b))))
        .collect();
    let offset = OFFSET_FRACTION * diagonal(tris).max(f64::MIN_POSITIVE);
    let grids = RAY_DIRECTIONS.map(|d| RayGrid::new(tris, d));
    let test = |k: usize, n: V3| inside(add(centroid(&tris[k]), scale(n, offset)), tris, &grids);
    let o = orient(tris);
    // Per consistent patch, its largest face decides.
    let mut largest: Vec<Option<usize>> = vec![None; o.consistent.len()];
    for (k, &p) in o.patch.iter().enumerate() {
        let best = &mut largest[p as usize];
        if best.is_none_or(|b| area(&tris[k]) > area(&tris[b])) {
            *best = Some(k);
        }
    }
    let flip: Vec<f64> = largest
        .iter()
        .zip(&o.consistent)
        .map(|(k, &ok)| match k {
            Some(k) if ok && test(*k, scale(raw[*k], o.sign[*k])) => -1.0,
            _ => 1.0,
        })
        .collect();
    (0..tris.len())
        .map(|k| {
            let p = o.patch[k] as usize;
            if o.consistent[p] {
                scale(raw[k], o.sign[k] * flip[p])
            } else if test(k, raw[k]) {
                scale(raw[k], -1.0)
            } else {
                raw[k]
            }
        })
        .collect()
}

/// The mesh split into patches that can be oriented consistently.
struct Orientation {
    /// Per face, ±1 making the raw normals of its patch consistent.
    sign: Vec<f64>,
    /// Per face, its patch.
    patch: Vec<u32>,
    /// Per patch, whether walking it met no contradiction (else its faces are tested singly).
    consistent: Vec<bool>,
}

/// Walks the faces across manifold edges (shared by exactly two faces, vertices welded by
/// exact coordinates), choosing each face's sign so that neighbours run their shared edge in
/// opposite directions. Boundary and non-manifold edges (an unwelded seam, a T-junction, three
/// faces on one edge) do not connect patches; a Möbius-like contradiction marks the patch
/// inconsistent.
fn orient(tris: &[Triangle]) -> Orientation {
    let mut ids: HashMap<[u64; 3], u32> = HashMap::new();
    let mut id = |v: V3| {
        let key = v.map(|x| (x + 0.0).to_bits()); // −0 and +0 weld
        let next = ids.len() as u32;
        *ids.entry(key).or_insert(next)
    };
    // Undirected edge → the faces using it, with whether they run low → high.
    let mut edges: HashMap<(u32, u32), Vec<(u32, bool)>> = HashMap::new();
    let mut face_edges = Vec::with_capacity(tris.len());
    for (k, t) in tris.iter().enumerate() {
        let v = t.map(&mut id);
        let mut keys = [None; 3];
        for e in 0..3 {
            let (p, q) = (v[e], v[(e + 1) % 3]);
            if p != q {
                let key = (p.min(q), p.max(q));
                edges.entry(key).or_default().push((k as u32, p < q));
                keys[e] = Some(key);
            }
        }
        face_edges.push(keys);
    }
    let mut o = Orientation {
        sign: vec![0.0; tris.len()],
        patch: vec![u32::MAX; tris.len()],
        consistent: Vec::new(),
    };
    let mut stack = Vec::new();
    for seed in 0..tris.len() {
        if o.patch[seed] != u32::MAX {
            continue;
        }
        let patch = o.consistent.len() as u32;
        o.consistent.push(true);
        o.patch[seed] = patch;
        o.sign[seed] = 1.0;
        stack.push(seed);
        while let Some(f) = stack.pop() {
            for key in face_edges[f].iter().flatten() {
                let uses = &edges[key];
                if uses.len() != 2 {
                    continue;
                }
                let (mine, other) = if uses[0].0 as usize == f {
                    (uses[0], uses[1])
                } else {
                    (uses[1], uses[0])
                };
                let g = other.0 as usize;
                let want = if mine.1 == other.1 {
                    -o.sign[f]
                } else {
                    o.sign[f]
                };
                if o.patch[g] == u32::MAX {
                    o.patch[g] = patch;
                    o.sign[g] = want;
                    stack.push(g);
                } else if o.sign[g] != want {
                    o.consistent[patch as usize] = false;
                }
            }
        }
    }
    o
}

/// Whether `p` is inside the closed mesh: the majority of three ray-parity tests, one per
/// direction of [`RAY_DIRECTIONS`] (`grids` built for them, in that order).
fn inside(p: V3, tris: &[Triangle], grids: &[RayGrid; 3]) -> bool {
    let votes = RAY_DIRECTIONS
        .iter()
        .zip(grids)
        .filter(|&(&d, grid)| {
            let mut hits = 0usize;
            grid.candidates(p, |k| hits += usize::from(ray_hits(p, d, &tris[k])));
            hits % 2 == 1
        })
        .count();
    votes >= 2
}

/// Möller–Trumbore: whether the ray `p + t·d`, t > 0, crosses the triangle.
fn ray_hits(p: V3, d: V3, [a, b, c]: &Triangle) -> bool {
    let e1 = sub(*b, *a);
    let e2 = sub(*c, *a);
    let h = cross(d, e2);
    let det = dot(e1, h);
    if det == 0.0 {
        return false;
    }
    let s = sub(p, *a);
    let u = dot(s, h) / det;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = cross(s, e1);
    let v = dot(d, q) / det;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    dot(e2, q) / det > 0.0
}

fn centroid([a, b, c]: &Triangle) -> V3 {
    [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0)
}

fn area([a, b, c]: &Triangle) -> f64 {
    0.5 * norm(cross(sub(*b, *a), sub(*c, *a)))
}

fn diagonal(tris: &[Triangle]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in tris.iter().flatten() {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    norm(sub(hi, lo))
}
