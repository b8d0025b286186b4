//! Axis-aligned extents of the arena, the faces and the recorded positions.

use coflyers_abi::ArenaView;
use coflyers_sim::record::{Scene, Trajectory};

/// An axis-aligned box; an axis with `min > max` is empty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    /// The box containing nothing.
    pub const EMPTY: Self = Self {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };

    /// Grows the box to contain the finite coordinates of `p`.
    pub fn include(&mut self, p: [f64; 3]) {
        for (k, &v) in p.iter().enumerate() {
            if v.is_finite() {
                self.min[k] = self.min[k].min(v);
                self.max[k] = self.max[k].max(v);
            }
        }
    }

    /// The union of two boxes.
    pub fn union(mut self, other: &Self) -> Self {
        for k in 0..3 {
            self.min[k] = self.min[k].min(other.min[k]);
            self.max[k] = self.max[k].max(other.max[k]);
        }
        self
    }

    /// True if axis `k` contains at least one point.
    pub fn has_axis(&self, k: usize) -> bool {
        self.min[k] <= self.max[k]
    }
}

/// Extent of every finite recorded position.
pub fn trajectory_box(trajectory: &Trajectory) -> Aabb {
    let mut b = Aabb::EMPTY;
    trajectory
        .states
        .iter()
        .for_each(|s| b.include(s.position_m));
    b
}

/// Extent of every face vertex.
pub fn faces_box(scene: &Scene) -> Aabb {
    let mut b = Aabb::EMPTY;
    for f in &scene.faces {
        [f.a_m, f.b_m, f.c_m].into_iter().for_each(|p| b.include(p));
    }
    b
}

/// The arena box; an axis whose arena bounds are not finite with `max > min` takes the
/// trajectory's extent instead, or `[0, 0]` if there is none.
pub fn arena_box(arena: &ArenaView, trajectory: &Trajectory) -> Aabb {
    let traj = trajectory_box(trajectory);
    let mut b = Aabb {
        min: [0.0; 3],
        max: [0.0; 3],
    };
    for k in 0..3 {
        let (lo, hi) = (arena.min_m[k], arena.max_m[k]);
        if lo.is_finite() && hi.is_finite() && hi > lo {
            (b.min[k], b.max[k]) = (lo, hi);
        } else if traj.has_axis(k) {
            (b.min[k], b.max[k]) = (traj.min[k], traj.max[k]);
        }
    }
    b
}

/// True if the arena itself bounds the horizontal axes (x and y).
pub fn arena_has_xy(arena: &ArenaView) -> bool {
    (0..2).all(|k| {
        let (lo, hi) = (arena.min_m[k], arena.max_m[k]);
        lo.is_finite() && hi.is_finite() && hi > lo
    })
}
