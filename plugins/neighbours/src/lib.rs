//! Neighbour selection shared by the swarm plugins (spec §2.8), on 2-D (x, y) or 3-D positions,
//! optionally with minimum-image offsets in a periodic box.
//!
//! Every selector writes agent indices into a caller-provided buffer and returns how many it
//! wrote, so plugins call them from `step` without allocating:
//! * [`metric`]: indices at distance `d < r` (strict), ascending; [`metric_in_grid`] gives the
//!   same result from a [`Grid2`] without visiting every pair; [`squared_bound`] turns the
//!   range test into `d² < b` without roots;
//! * [`topological`]: the `k` nearest, by (distance, index), i.e. ties go to the lower index;
//! * [`field_of_view`]: keeps the indices whose direction lies within a half-angle of a heading,
//!   `arccos(clamp(r̂·v̂, −1, 1)) < alpha`.

mod fov;
mod grid;
mod position;
mod select;
mod space;

pub use fov::{FieldOfView, field_of_view, in_field_of_view};
pub use grid::{Grid2, squared_bound};
pub use position::Position;
pub use select::{in_index_order, metric, metric_in_grid, topological};
pub use space::Space;
