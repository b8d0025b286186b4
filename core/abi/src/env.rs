//! The environment an algorithm may react to: arena, shill (wall) agents, obstacles, terrain
//! and lidar. All pointers are host-owned and valid for the duration of one `step` call.

/// The flight volume, world frame ENU.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArenaView {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
    /// Bit k set: axis k has walls (x = 1, y = 2, z = 4).
    pub walled_axes: u32,
    /// Bit k set: axis k wraps around (periodic boundary).
    pub periodic_axes: u32,
}

/// A virtual agent on an obstacle or wall surface (Vásárhelyi's shill agent).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShillAgent {
    pub position_m: [f64; 3],
    /// Unit vector pointing from the surface into free space.
    pub direction: [f64; 3],
}

/// One triangle of the map with its outward unit normal.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Face {
    pub a_m: [f64; 3],
    pub b_m: [f64; 3],
    pub c_m: [f64; 3],
    pub normal: [f64; 3],
}

/// One placed map model (the original's `map3d_struct` column).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObstacleView {
    /// −2 range wall, −1 static model, ≥ 0 user id (PSO target is id 0).
    pub id: i32,
    /// 1 static, 0 dynamic.
    pub is_static: u32,
    pub position_m: [f64; 3],
    /// Rotation about x, y, z in radians, applied as R = Ry·Rx·Rz.
    pub rotation_rad: [f64; 3],
    pub scale: [f64; 3],
    /// First face of this model in [`EnvironmentView::faces`].
    pub first_face: u32,
    pub face_count: u32,
}

/// A row-major elevation map; cell (r, c) 0-based sits at (origin + (c+1)·cell, origin + (r+1)·cell),
/// matching the original's 1-based `(c·dx + x0, r·dy + y0)`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct TerrainView {
    /// `rows * cols` heights in metres, row-major (row index follows +y).
    pub heights_m: *const f64,
    pub rows: u32,
    pub cols: u32,
    pub origin_m: [f64; 3],
    pub cell_m: [f64; 3],
}

/// Per-agent lidar ranges for one tick.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct LidarView {
    pub n_azimuth: u32,
    pub n_elevation: u32,
    /// `n_agents * n_elevation * n_azimuth` ranges in metres (+inf = no hit), agent-major,
    /// then elevation, then azimuth.
    pub ranges_m: *const f64,
    pub azimuth_rad: *const f64,
    pub elevation_rad: *const f64,
}

/// Everything about the world except the agents.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct EnvironmentView {
    pub arena: ArenaView,
    pub shills: *const ShillAgent,
    pub n_shills: u32,
    pub n_obstacles: u32,
    pub obstacles: *const ObstacleView,
    pub faces: *const Face,
    pub n_faces: u32,
    /// 1 if `terrain` is valid.
    pub has_terrain: u32,
    pub terrain: TerrainView,
}
