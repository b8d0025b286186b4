//! Placing an STL mesh in the map (`generate_map3d_from_struct`, §5.4).

use coflyers_abi::env::{Face, ObstacleView};

use super::inside::outward_normals;
use super::stl::Triangle;
use crate::math::{V3, add, map_rotation, mat_vec};
use crate::scenario::ModelInstance;

/// The mean of all 3F vertex coordinates, repetitions included (the original's pivot `c`,
/// not the STL origin), m.
pub fn vertex_mean(tris: &[Triangle]) -> V3 {
    let mut sum = [0.0; 3];
    for v in tris.iter().flatten() {
        sum = add(sum, *v);
    }
    let n = (3 * tris.len()).max(1) as f64;
    sum.map(|x| x / n)
}

/// A mesh's pose: every vertex v goes to `R·((v − c)∘s) + c + p`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pose {
    /// The STL's vertex mean c, m.
    pub centre_m: V3,
    /// p, m.
    pub position_m: V3,
    /// Degrees about x, y, z; R = Ry(t2)·Rx(t1)·Rz(t3).
    pub rotation_deg: V3,
    /// s.
    pub scale: V3,
}

impl Pose {
    /// The rotation matrix R.
    pub fn rotation(&self) -> [V3; 3] {
        map_rotation(self.rotation_deg.map(f64::to_radians))
    }

    /// The pivot c + p about which the mesh is rotated and scaled, m.
    pub fn pivot_m(&self) -> V3 {
        add(self.centre_m, self.position_m)
    }

    /// The placed vertex of STL vertex `v`.
    pub fn apply(&self, r: &[V3; 3], v: V3) -> V3 {
        let local = [0, 1, 2].map(|k| (v[k] - self.centre_m[k]) * self.scale[k]);
        add(add(mat_vec(r, local), self.centre_m), self.position_m)
    }

    /// The map entry of this pose.
    pub fn view(&self, id: i32, first_face: usize, face_count: usize) -> ObstacleView {
        ObstacleView {
            id,
            is_static: u32::from(id < 0),
            position_m: self.position_m,
            rotation_rad: self.rotation_deg.map(f64::to_radians),
            scale: self.scale,
            first_face: first_face as u32,
            face_count: face_count as u32,
        }
    }
}

/// The pose of `inst` for a mesh whose vertex mean is `centre_m`.
pub(crate) fn pose_of(inst: &ModelInstance, centre_m: V3) -> Pose {
    Pose {
        centre_m,
        position_m: inst.position_m,
        rotation_deg: inst.rotation_deg,
        scale: inst.scale,
    }
}

/// The faces of `tris` placed at `pose`, in file order, with outward unit normals.
pub(crate) fn place(tris: &[Triangle], pose: &Pose) -> Vec<Face> {
    let r = pose.rotation();
    let placed: Vec<Triangle> = tris.iter().map(|t| t.map(|v| pose.apply(&r, v))).collect();
    let normals = outward_normals(&placed);
    placed
        .iter()
        .zip(normals)
        .map(|(&[a_m, b_m, c_m], normal)| Face {
            a_m,
            b_m,
            c_m,
            normal,
        })
        .collect()
}
