//! The map: placed STL models and the range walls (floor and ceiling included) as triangle
//! faces, the queries the evaluation uses (face distance, collision, out of map), the shill
//! agents, the dynamic obstacles and the elevation map (terrain).

mod cube;
mod dynamic;
mod error;
mod face_index;
pub mod geometry;
mod inside;
mod model;
pub mod primitive;
mod ray_grid;
mod shill;
pub mod stl;
pub mod terrain;
mod walls;

use std::collections::HashMap;
use std::ops::Range;
use std::path::PathBuf;

use coflyers_abi::env::{ArenaView, EnvironmentView, Face, ObstacleView, ShillAgent, TerrainView};

use crate::math::V3;
use crate::scenario::{MapParams, ShillParams, TerrainParams};
use dynamic::{DynamicModel, Hook};
use face_index::FaceIndex;
use model::{place, pose_of};
use stl::{Triangle, read_stl};
use walls::{Wall, range_walls};

pub use cube::UNIT_CUBE;
pub use dynamic::MOVING_ID;
pub use error::MapError;
pub use model::vertex_mean;
pub use shill::generate_shills;
pub use stl::StlError;
pub use terrain::{Terrain, TerrainError};
pub use walls::WALL_ID;

/// Tolerance of the original's inner-wall-face test: summed |coordinate − bound| over 3 vertices, m.
const INNER_FACE_TOL_M: f64 = 1e-8;

/// The built map (the original's `map3d_faces` and `map3d_struct`) with a face index.
///
/// `faces` and `obstacles` are public for reading; after changing `faces`, call
/// [`Map::rebuild_index`].
#[derive(Clone, Debug)]
pub struct Map {
    /// The flight volume; axes without a range are (−∞, +∞).
    pub arena: ArenaView,
    /// All faces: the models' (model order, then STL triangle order), then the range walls',
    /// 12 per wall in `cube.stl` order.
    pub faces: Vec<Face>,
    /// One entry per placed model instance; the range walls (id −2) come last.
    pub obstacles: Vec<ObstacleView>,
    active: bool,
    walls: Vec<Wall>,
    dynamic: Vec<DynamicModel>,
    /// The faces of all dynamic models (a hull of their ranges).
    dynamic_faces: Range<usize>,
    hook: Hook,
    box_min_m: V3,
    box_max_m: V3,
    index: FaceIndex,
    terrain: Option<Terrain>,
}

impl Map {
    /// Builds the map of `p` (§5.4): the models' instances in order, then the range walls in
    /// the order x_min, x_max, y_min, y_max, z_min, z_max, and the terrain of `p.terrain`.
    /// With `p.activate = false` the map is empty (no models and no terrain either), but `arena` still carries the ranges and the periodic axes,
    /// since the original wraps positions whether or not a map exists.
    ///
    /// Each STL vertex v of an instance goes to `R·((v − c)∘s) + c + p` with c the vertex mean
    /// of the file, R = Ry(t2)·Rx(t1)·Rz(t3) of `rotation_deg`, s = `scale`, p = `position_m`;
    /// normals are `normalise((A − B) × (C − B))` flipped to point out of the solid. STL paths
    /// are used as given (the scenario loader has made relative ones absolute).
    pub fn from_params(p: &MapParams) -> Result<Map, MapError> {
        let ranges = [p.x_range, p.y_range, p.z_range];
        for (axis, range) in ['x', 'y', 'z'].into_iter().zip(ranges) {
            let Some([min, max]) = range else { continue };
            if !min.is_finite() || !max.is_finite() {
                return Err(MapError::RangeNotFinite { axis, min, max });
            }
            if min >= max {
                return Err(MapError::Range { axis, min, max });
            }
        }
        if p.shill.activate {
            validate_shill(&p.shill)?;
        }
        let mut map = Map::empty();
        for (k, range) in ranges.iter().enumerate() {
            if let Some([min, max]) = *range {
                map.arena.min_m[k] = min;
                map.arena.max_m[k] = max;
                if p.activate_periodic_boundary {
                    map.arena.periodic_axes |= 1 << k;
                }
                if p.activate {
                    map.arena.walled_axes |= 1 << k;
                }
            }
        }
        if !p.activate {
            return Ok(map);
        }
        if let Some(t) = &p.terrain {
            map.terrain = Some(load_terrain(t)?);
        }
        map.add_models(p)?;
        let models = map.obstacles.len();
        let built = range_walls(ranges, map.faces.len(), models);
        for w in &built.walls {
            let centre = built.obstacles[w.obstacle - models].position_m[w.axis];
            map.box_min_m[w.axis] = map.box_min_m[w.axis].min(centre);
            map.box_max_m[w.axis] = map.box_max_m[w.axis].max(centre);
        }
        map.active = true;
        map.faces.extend(built.faces);
        map.obstacles.extend(built.obstacles);
        map.walls = built.walls;
        map.rebuild_index();
        Ok(map)
    }

    /// Places every instance of every model of `p`, each STL read once.
    fn add_models(&mut self, p: &MapParams) -> Result<(), MapError> {
        let mut meshes: HashMap<PathBuf, (Vec<Triangle>, V3)> = HashMap::new();
        for (index, m) in p.model.iter().enumerate() {
            let instances = m.instances().map_err(|error| MapError::Model {
                index,
                stl: m.stl.clone(),
                error,
            })?;
            if !meshes.contains_key(&m.stl) {
                let tris = match m
                    .stl
                    .to_str()
                    .and_then(|s| s.strip_prefix(primitive::PREFIX))
                {
                    Some(name) => primitive::mesh(name).ok_or_else(|| MapError::Builtin {
                        index,
                        name: name.to_string(),
                    })?,
                    None => read_stl(&m.stl).map_err(|error| MapError::Stl { index, error })?,
                };
                let centre = vertex_mean(&tris);
                meshes.insert(m.stl.clone(), (tris, centre));
            }
            let (tris, centre) = &meshes[&m.stl];
            for inst in instances {
                let pose = pose_of(&inst, *centre);
                let faces = place(tris, &pose);
                let first = self.faces.len();
                if !inst.is_static {
                    self.dynamic.push(DynamicModel {
                        obstacle: self.obstacles.len(),
                        id: inst.id,
                        pose0: pose,
                        pose,
                        base: faces.clone(),
                    });
                    let end = first + faces.len();
                    self.dynamic_faces = if self.dynamic_faces.is_empty() {
                        first..end
                    } else {
                        self.dynamic_faces.start.min(first)..end
                    };
                }
                self.obstacles.push(pose.view(inst.id, first, faces.len()));
                self.faces.extend(faces);
            }
        }
        Ok(())
    }

    /// Moves the dynamic models (§5.6) by the shipped hook, after a motion step: `time_s` is
    /// the simulation time after the step, `dt_s` the motion step, s. Only id 1 moves: along x
    /// at ±0.1 m/s, turning back beyond ±1.5 m, spinning 5°/s about x. Faces, normals, the
    /// [`ObstacleView`] and the face index follow; no allocation.
    ///
    /// Divergences (bugs #10, #11, #26): the rotation change is applied as R_new·R_old⁻¹ about
    /// the model's pivot (vertex mean + position), scale changes are applied, and the hook's
    /// velocity starts at +0.1 m/s in every run; see `DynamicModel::write` and `Hook::advance`.
    /// Shill agents are not regenerated (as in the original).
    pub fn update_dynamic(&mut self, time_s: f64, dt_s: f64) {
        if self.dynamic.is_empty() {
            return;
        }
        for d in &mut self.dynamic {
            let before = d.pose;
            self.hook.advance(d.id, &mut d.pose, time_s, dt_s);
            if d.pose == before {
                continue;
            }
            let view = &mut self.obstacles[d.obstacle];
            let first = view.first_face as usize;
            let count = view.face_count as usize;
            d.write(&mut self.faces[first..first + count], view);
        }
        self.index.refit(&self.faces, self.dynamic_faces.clone());
    }

    /// Moves every dynamic model with user id `id` to `position_m` (the original GUI's
    /// mouse-moved PSO target); faces, views and the face index follow. Returns how many moved.
    pub fn move_dynamic(&mut self, id: i32, position_m: V3) -> usize {
        let mut moved = 0;
        for d in self.dynamic.iter_mut().filter(|d| d.id == id) {
            d.pose.position_m = position_m;
            let view = &mut self.obstacles[d.obstacle];
            let first = view.first_face as usize;
            let count = view.face_count as usize;
            d.write(&mut self.faces[first..first + count], view);
            moved += 1;
        }
        if moved > 0 {
            self.index.refit(&self.faces, self.dynamic_faces.clone());
        }
        moved
    }

    /// No map at all (the original's `map.activate = 0`).
    pub fn empty() -> Map {
        Map {
            arena: ArenaView {
                min_m: [f64::NEG_INFINITY; 3],
                max_m: [f64::INFINITY; 3],
                walled_axes: 0,
                periodic_axes: 0,
            },
            faces: Vec::new(),
            obstacles: Vec::new(),
            active: false,
            walls: Vec::new(),
            dynamic: Vec::new(),
            dynamic_faces: 0..0,
            hook: Hook::default(),
            box_min_m: [f64::INFINITY; 3],
            box_max_m: [f64::NEG_INFINITY; 3],
            index: FaceIndex::default(),
            terrain: None,
        }
    }

    /// Whether a map exists (`map.activate`).
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Rebuilds the face index after `faces` changed.
    pub fn rebuild_index(&mut self) {
        // Group faces by model; faces outside every model get groups of their own.
        let mut group: Vec<u32> = (0..self.faces.len() as u32).map(|k| u32::MAX - k).collect();
        for (o, ob) in self.obstacles.iter().enumerate() {
            let first = ob.first_face as usize;
            group[first..first + ob.face_count as usize].fill(o as u32);
        }
        self.index = FaceIndex::build(&self.faces, &group);
    }

    /// The out-of-map box `(min, max)`, m: per walled axis, the extreme wall centres; other axes
    /// are unbounded. With no map it is empty (min +∞, max −∞).
    pub fn out_of_map_box(&self) -> (V3, V3) {
        let mut lo = self.box_min_m;
        let mut hi = self.box_max_m;
        if self.active {
            for k in 0..3 {
                if self.arena.walled_axes & (1 << k) == 0 {
                    (lo[k], hi[k]) = (f64::NEG_INFINITY, f64::INFINITY);
                }
            }
        }
        (lo, hi)
    }

    /// Whether `p` lies outside the box of the range walls' centres (§3.1), strictly.
    ///
    /// As in the original (bug #18, kept as the metric's definition), the box is the arena grown
    /// by half a wall thickness (0.5 % of the range) on each side, and with no map at all every
    /// point is out of map, so that φ_wall = 1. Divergence (bug #18): an axis without a range
    /// is unbounded here, whereas the original bounds it by the other walls' centres
    /// (z ∈ [0.5, 0.5] for an empty z range, so that every agent counted as out of map).
    pub fn out_of_map(&self, p: V3) -> bool {
        if !self.active {
            return true;
        }
        (0..3).any(|k| {
            self.arena.walled_axes & (1 << k) != 0
                && (p[k] < self.box_min_m[k] || p[k] > self.box_max_m[k])
        })
    }

    /// The exact distance from `p` to the nearest face, m, if it is `< cutoff_m`; else +∞
    /// (also when there are no faces).
    pub fn min_face_distance(&self, p: V3, cutoff_m: f64) -> f64 {
        self.index.nearest_within(&self.faces, p, cutoff_m)
    }

    /// Whether some face lies at exact distance `< r_m` from `p` (§5.5).
    ///
    /// This is the original's collision test, kept as the metric's definition (bug #19): a point
    /// deep inside a solid, farther than `r_m` from its faces, does not collide. It takes one
    /// point at a time, so the original's one-agent result shape (bug #27) cannot arise.
    pub fn collides(&self, p: V3, r_m: f64) -> bool {
        self.index.any_within(&self.faces, p, r_m)
    }

    /// The elevation map, if the map has one.
    pub fn terrain(&self) -> Option<&Terrain> {
        self.terrain.as_ref()
    }

    /// Sets (or removes) the elevation map.
    pub fn set_terrain(&mut self, terrain: Option<Terrain>) {
        self.terrain = terrain;
    }

    /// Appends to `out` the index of every face at exact distance `< r_m` from `p` (the lidar's
    /// face selection, §5.2 step 1), in no particular order. Allocates only if `out` lacks room
    /// (a capacity of `faces.len()` always suffices).
    pub fn faces_within(&self, p: V3, r_m: f64, out: &mut Vec<u32>) {
        let faces = &self.faces;
        self.index.for_each_near(p, r_m, |k| {
            let f = &faces[k];
            if geometry::point_triangle_distance(p, f.a_m, f.b_m, f.c_m) < r_m {
                out.push(k as u32);
            }
        });
    }

    /// The raw environment view over this map and `shills`, valid while both are borrowed.
    /// With a terrain, `has_terrain = 1` and `terrain` points at its heights; without one,
    /// `has_terrain = 0` and the terrain pointer is null.
    pub fn env_view(&self, shills: &[ShillAgent]) -> EnvironmentView {
        let (has_terrain, terrain) = match &self.terrain {
            Some(t) => (1, t.view()),
            None => (
                0,
                TerrainView {
                    heights_m: std::ptr::null(),
                    rows: 0,
                    cols: 0,
                    origin_m: [0.0; 3],
                    cell_m: [0.0; 3],
                },
            ),
        };
        EnvironmentView {
            arena: self.arena,
            shills: shills.as_ptr(),
            n_shills: shills.len() as u32,
            n_obstacles: self.obstacles.len() as u32,
            obstacles: self.obstacles.as_ptr(),
            faces: self.faces.as_ptr(),
            n_faces: self.faces.len() as u32,
            has_terrain,
            terrain,
        }
    }

    /// The faces shill agents are generated on, in map order (§5.7 step 1): all model faces and,
    /// of each range wall, only the faces lying on the range bound.
    pub(crate) fn shill_source_faces(&self) -> impl Iterator<Item = &Face> + '_ {
        self.obstacles.iter().enumerate().flat_map(move |(o, ob)| {
            let wall = self.walls.iter().find(|w| w.obstacle == o).copied();
            let first = ob.first_face as usize;
            self.faces[first..first + ob.face_count as usize]
                .iter()
                .filter(move |f| match wall {
                    None => true,
                    Some(w) => {
                        let off = |v: V3| (v[w.axis] - w.inner_m).abs();
                        off(f.a_m) + off(f.b_m) + off(f.c_m) < INNER_FACE_TOL_M
                    }
                })
        })
    }
}

/// Reads or generates the terrain of `t`.
fn load_terrain(t: &TerrainParams) -> Result<Terrain, MapError> {
    let terrain = match (&t.png, &t.builtin) {
        (Some(png), None) => Terrain::from_png(png, t.position_m, t.scale)?,
        (None, Some(name)) => {
            let (rows, cols) = t.builtin_size();
            Terrain::builtin(name, rows, cols, t.position_m, t.scale)?
        }
        _ => return Err(MapError::TerrainSource),
    };
    Ok(terrain)
}

/// Checks the shill parameters.
fn validate_shill(s: &ShillParams) -> Result<(), MapError> {
    if !(s.spacing_m.is_finite() && s.spacing_m > 0.0) {
        return Err(MapError::ShillSpacing(s.spacing_m));
    }
    if !s.height_m.is_finite() {
        return Err(MapError::ShillHeight(s.height_m));
    }
    if s.dim != 2 && s.dim != 3 {
        return Err(MapError::ShillDim(s.dim));
    }
    Ok(())
}
