//! Field-of-view filtering.

use crate::position::Position;
use crate::space::{Space, norm};

/// True if `offset` lies within the half-angle `alpha_rad` of `heading`:
/// `arccos(clamp(offset·heading / (|offset||heading|), −1, 1)) < alpha_rad`.
/// A zero offset or heading gives NaN, hence false.
#[inline]
pub fn in_field_of_view(offset: [f64; 3], heading: [f64; 3], alpha_rad: f64) -> bool {
    let dot = offset[0] * heading[0] + offset[1] * heading[1] + offset[2] * heading[2];
    let c = dot / (norm(offset) * norm(heading));
    c.clamp(-1.0, 1.0).acos() < alpha_rad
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
