//! Range walls (`generate_map3d_from_range`): one thin slab beyond each end of each ranged axis.

use coflyers_abi::env::{Face, ObstacleView};

use super::cube::box_faces;

/// Map-model id of the range walls.
pub const WALL_ID: i32 = -2;

/// What the shill generator and the out-of-map test need to know about one range wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Wall {
    /// Axis the wall closes (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// Coordinate of the wall's inner face on `axis` (the range bound), m.
    pub inner_m: f64,
    /// Index of the wall in the map's obstacle list.
    pub obstacle: usize,
}

/// The walls of all ranged axes, in the order x_min, x_max, y_min, y_max, z_min, z_max.
pub(crate) struct RangeWalls {
    pub obstacles: Vec<ObstacleView>,
    pub faces: Vec<Face>,
    pub walls: Vec<Wall>,
}

/// Builds the range walls; `first_face` and `first_obstacle` are the counts of model faces and
/// models placed before them.
///
/// Each wall is the unit cube scaled to a slab 1 % of its axis's range thick whose inner face lies
/// exactly on the range bound (§5.4). An axis without a range gets no walls and is taken as
/// [0, 1] when sizing the walls of the other axes, as in the original.
pub(crate) fn range_walls(
    ranges: [Option<[f64; 2]>; 3],
    first_face: usize,
    first_obstacle: usize,
) -> RangeWalls {
    let sized = ranges.map(|r| r.unwrap_or([0.0, 1.0]));
    let length = sized.map(|[lo, hi]| hi - lo);
    let mean = sized.map(|[lo, hi]| (lo + hi) / 2.0);
    let mut out = RangeWalls {
        obstacles: Vec::new(),
        faces: Vec::new(),
        walls: Vec::new(),
    };
    for (axis, range) in ranges.iter().enumerate() {
        let Some([lo, hi]) = *range else { continue };
        for upper in [false, true] {
            let mut lo_m = sized.map(|r| r[0]);
            let mut hi_m = sized.map(|r| r[1]);
            let mut position_m = mean;
            let mut scale = length;
            let thickness = length[axis] / 100.0;
            scale[axis] = thickness;
            if upper {
                (lo_m[axis], hi_m[axis]) = (hi, hi + thickness);
                position_m[axis] = hi + length[axis] / 200.0;
            } else {
                (lo_m[axis], hi_m[axis]) = (lo - thickness, lo);
                position_m[axis] = lo - length[axis] / 200.0;
            }
            let inner_m = if upper { hi } else { lo };
            let obstacle = first_obstacle + out.obstacles.len();
            out.walls.push(Wall {
                axis,
                inner_m,
                obstacle,
            });
            out.obstacles.push(ObstacleView {
                id: WALL_ID,
                is_static: 1,
                position_m,
                rotation_rad: [0.0; 3],
                scale,
                first_face: (first_face + out.faces.len()) as u32,
                face_count: 12,
            });
            out.faces.extend_from_slice(&box_faces(lo_m, hi_m));
        }
    }
    out
}
