//! Exact point–triangle distance and axis-aligned bounding boxes.

use crate::math::{V3, cross, dot, norm, sub};

/// An axis-aligned box `[min_m, max_m]`, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min_m: V3,
    pub max_m: V3,
}

impl Aabb {
    /// The empty box (the identity of [`Aabb::union`]).
    pub const EMPTY: Aabb = Aabb {
        min_m: [f64::INFINITY; 3],
        max_m: [f64::NEG_INFINITY; 3],
    };

    /// The bounding box of a triangle.
    pub fn of_triangle(a: V3, b: V3, c: V3) -> Aabb {
        let mut bb = Aabb::EMPTY;
        for p in [a, b, c] {
            bb = bb.grown_to(p);
        }
        bb
    }

    /// The smallest box containing `self` and the point `p`.
    #[inline]
    pub fn grown_to(self, p: V3) -> Aabb {
        Aabb {
            min_m: [0, 1, 2].map(|k| self.min_m[k].min(p[k])),
            max_m: [0, 1, 2].map(|k| self.max_m[k].max(p[k])),
        }
    }

    /// The smallest box containing both boxes.
    #[inline]
    pub fn union(self, o: Aabb) -> Aabb {
        self.grown_to(o.min_m).grown_to(o.max_m)
    }

    /// The centre of the box, m.
    pub fn centre(&self) -> V3 {
        [
            0.5 * (self.min_m[0] + self.max_m[0]),
            0.5 * (self.min_m[1] + self.max_m[1]),
            0.5 * (self.min_m[2] + self.max_m[2]),
        ]
    }

    /// Squared Euclidean distance from `p` to the box (0 inside), m².
    #[inline]
    pub fn distance_sq(&self, p: V3) -> f64 {
        let gap = |k: usize| (self.min_m[k] - p[k]).max(p[k] - self.max_m[k]).max(0.0);
        let (gx, gy, gz) = (gap(0), gap(1), gap(2));
        gx * gx + gy * gy + gz * gz
    }
}

/// Distance from `p` to the segment `a`–`b`, m: the perpendicular distance when the foot falls
/// on the segment, else the distance to the nearer endpoint.
#[inline]
pub fn point_segment_distance(p: V3, a: V3, b: V3) -> f64 {
    let ab = sub(b, a);
    let ap = sub(p, a);
    let len_sq = dot(ab, ab);
    let t = if len_sq > 0.0 {
        (dot(ap, ab) / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    norm([ap[0] - t * ab[0], ap[1] - t * ab[1], ap[2] - t * ab[2]])
}

/// Exact Euclidean distance from `p` to the triangle `a`, `b`, `c`, m (§5.5 `distance2faces`).
///
/// If the projection of `p` onto the triangle's plane lies inside the triangle (same-side tests,
/// boundary included), this is the distance to the plane; otherwise the minimum of the three
/// point–segment distances. A degenerate (zero-area) triangle is treated as its three edges.
#[inline]
pub fn point_triangle_distance(p: V3, a: V3, b: V3, c: V3) -> f64 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let n = cross(ab, ac);
    let n_len = norm(n);
    if n_len > 0.0 {
        let ap = sub(p, a);
        let bp = sub(p, b);
        let cp = sub(p, c);
        let inside = dot(cross(ab, ap), n) >= 0.0
            && dot(cross(sub(c, b), bp), n) >= 0.0
            && dot(cross(sub(a, c), cp), n) >= 0.0;
        if inside {
            return (dot(ap, n) / n_len).abs();
        }
    }
    point_segment_distance(p, a, b)
        .min(point_segment_distance(p, b, c))
        .min(point_segment_distance(p, c, a))
}
