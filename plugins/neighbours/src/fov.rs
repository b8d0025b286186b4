//! Field-of-view filtering.

use crate::position::Position;
use crate::space::{Space, norm};

/// A half-angle field of view with its cosine precomputed, so the per-pair test needs no
/// `acos`: arccos is decreasing, hence `arccos(c) < alpha ⟺ c > cos(alpha)`; within 1e-12 of the
/// boundary the arccos form decides, so results equal the definition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldOfView {
    alpha_rad: f64,
    cos_alpha: f64,
}

impl FieldOfView {
    /// A field of view of half-angle `alpha_rad`.
    pub fn new(alpha_rad: f64) -> Self {
        Self {
            alpha_rad,
            cos_alpha: alpha_rad.cos(),
        }
    }

    /// True if the angle whose cosine is `c` (clamped to [−1, 1]) is below the half-angle;
    /// NaN gives false.
    #[inline]
    pub fn contains_cos(&self, c: f64) -> bool {
        let c = c.clamp(-1.0, 1.0);
        if c.is_nan() {
            false
        } else if self.alpha_rad > std::f64::consts::PI {
            true
        } else if (c - self.cos_alpha).abs() > 1e-12 {
            c > self.cos_alpha
        } else {
            c.acos() < self.alpha_rad
        }
    }
}

/// True if `offset` lies within the half-angle `alpha_rad` of `heading`:
/// `arccos(clamp(offset·heading / (|offset||heading|), −1, 1)) < alpha_rad`.
/// A zero offset or heading gives NaN, hence false.
#[inline]
pub fn in_field_of_view(offset: [f64; 3], heading: [f64; 3], alpha_rad: f64) -> bool {
    let dot = offset[0] * heading[0] + offset[1] * heading[1] + offset[2] * heading[2];
    FieldOfView::new(alpha_rad).contains_cos(dot / (norm(offset) * norm(heading)))
}

/// Keeps, in order, the first `len` entries of `indices` whose point is in the field of view
/// of an agent at `centre` heading along `heading` ([`in_field_of_view`] on
/// `space.offset(centre, point)`); returns the new length. Filters in place, so it chains
/// after [`crate::metric`] or [`crate::topological`].
///
/// # Panics
/// If `len > indices.len()` or an index is out of range of `points`.
pub fn field_of_view<P: Position>(
    points: &[P],
    centre: [f64; 3],
    heading: [f64; 3],
    space: &Space,
    alpha_rad: f64,
    indices: &mut [u32],
    len: usize,
) -> usize {
    let mut kept = 0;
    for r in 0..len {
        let j = indices[r];
        let offset = space.offset(centre, points[j as usize].position_m());
        if in_field_of_view(offset, heading, alpha_rad) {
            indices[kept] = j;
            kept += 1;
        }
    }
    kept
}
