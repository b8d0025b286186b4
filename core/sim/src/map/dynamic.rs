//! Dynamic obstacles (`map_module_update_map3d` with the shipped `update_map3d_user`, §5.6).

use coflyers_abi::env::{Face, ObstacleView};

use super::model::Pose;
use crate::math::{V3, mat_mul, mat_vec, normalize};

/// Id of the model the shipped hook moves.
pub const MOVING_ID: i32 = 1;
/// Speed of the moving model along x, m/s.
const HOOK_SPEED_MPS: f64 = 0.1;
/// |x| beyond which the moving model turns back, m.
const HOOK_TURN_X_M: f64 = 1.5;
/// Spin of the moving model about x, degrees per second.
const HOOK_SPIN_DEG_PER_S: f64 = 5.0;

/// One dynamic model: its faces as built and its current pose.
#[derive(Clone, Debug)]
pub(crate) struct DynamicModel {
    /// Index in the map's obstacle list.
    pub obstacle: usize,
    /// User id (≥ 0).
    pub id: i32,
    /// The pose the faces were built at.
    pub pose0: Pose,
    /// The current pose.
    pub pose: Pose,
    /// The faces at `pose0`, so that every update starts from exact geometry (no drift).
    pub base: Vec<Face>,
}

/// The shipped hook's state: the velocity along x shared by every id-1 model, m/s.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Hook {
    velocity_mps: Option<f64>,
}

impl Hook {
    /// The shipped `update_map3d_user`: only id 1 moves. The velocity starts at +0.1 m/s (and is
    /// reset to it at t = 0); it turns to −0.1 beyond x = 1.5 and to +0.1 below x = −1.5; then
    /// x += v·dt and the rotation about x grows by 5°/s·dt.
    ///
    /// Divergence (bug #26): the state lives in the map, so each run starts at +0.1 m/s, where
    /// the original's persistent variable carried the direction over between runs.
    pub fn advance(&mut self, id: i32, pose: &mut Pose, time_s: f64, dt_s: f64) {
        if id != MOVING_ID {
            return;
        }
        if self.velocity_mps.is_none() || time_s == 0.0 {
            self.velocity_mps = Some(HOOK_SPEED_MPS);
        }
        let x = pose.position_m[0];
        if x > HOOK_TURN_X_M {
            self.velocity_mps = Some(-HOOK_SPEED_MPS);
        }
        if x < -HOOK_TURN_X_M {
            self.velocity_mps = Some(HOOK_SPEED_MPS);
        }
        pose.position_m[0] += self.velocity_mps.unwrap_or(HOOK_SPEED_MPS) * dt_s;
        pose.rotation_deg[0] += HOOK_SPIN_DEG_PER_S * dt_s;
    }
}

impl DynamicModel {
    /// Writes the faces at the current pose into `faces` (this model's slice) and updates
    /// `view`; no allocation.
    ///
    /// Vertices go from the build pose to the current one as
    /// `v = R·diag(s/s0)·R0⁻¹·(v0 − pivot0) + pivot`, pivot = vertex mean + position (the
    /// position itself for an STL centred at its origin), and normals by the inverse transpose
    /// `R·diag(s0/s)·R0⁻¹`, re-normalised, so they stay outward. Divergence (bugs #10, #11): the
    /// original rotates by R_new⁻¹·R_old (the reverse of the intended change) about the current
    /// vertex mean and never applies a scale change (its factor is new/new = 1).
    pub fn write(&self, faces: &mut [Face], view: &mut ObstacleView) {
        let (p0, p) = (&self.pose0, &self.pose);
        let r0_inv = transpose(&p0.rotation());
        let r = p.rotation();
        let stretch = diag([0, 1, 2].map(|k| p.scale[k] / p0.scale[k]));
        let shrink = diag([0, 1, 2].map(|k| p0.scale[k] / p.scale[k]));
        let m = mat_mul(&mat_mul(&r, &stretch), &r0_inv);
        let n = mat_mul(&mat_mul(&r, &shrink), &r0_inv);
        let (pivot0, pivot) = (p0.pivot_m(), p.pivot_m());
        let move_to = |v: V3| {
            let local = mat_vec(&m, [0, 1, 2].map(|k| v[k] - pivot0[k]));
            [0, 1, 2].map(|k| local[k] + pivot[k])
        };
        for (out, f) in faces.iter_mut().zip(&self.base) {
            *out = Face {
                a_m: move_to(f.a_m),
                b_m: move_to(f.b_m),
                c_m: move_to(f.c_m),
                normal: normalize(mat_vec(&n, f.normal)),
            };
        }
        view.position_m = p.position_m;
        view.rotation_rad = p.rotation_deg.map(f64::to_radians);
        view.scale = p.scale;
    }
}

fn transpose(m: &[V3; 3]) -> [V3; 3] {
    [0, 1, 2].map(|i| [m[0][i], m[1][i], m[2][i]])
}

fn diag(d: V3) -> [V3; 3] {
    [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::cube::UNIT_CUBE;
    use crate::map::model::place;

    fn pose(position_m: V3, rotation_deg: V3, scale: V3) -> Pose {
        Pose {
            centre_m: [0.1, -0.2, 0.3],
            position_m,
            rotation_deg,
            scale,
        }
    }

    /// Any change of pose, scale included, gives the faces of a fresh placement at the new pose.
    #[test]
    fn a_pose_change_equals_a_fresh_placement() {
        let p0 = pose([1.0, 2.0, 3.0], [10.0, 20.0, 30.0], [1.0, 2.0, 0.5]);
        let p1 = pose([-1.0, 0.5, 2.0], [-40.0, 5.0, 75.0], [3.0, -0.5, 1.5]);
        let base = place(&UNIT_CUBE, &p0);
        let d = DynamicModel {
            obstacle: 0,
            id: 3,
            pose0: p0,
            pose: p1,
            base: base.clone(),
        };
        let mut faces = base.clone();
        let mut view = p0.view(3, 0, 12);
        d.write(&mut faces, &mut view);
        let want = place(&UNIT_CUBE, &p1);
        let close = |a: V3, b: V3| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12);
        for (f, g) in faces.iter().zip(&want) {
            assert!(close(f.a_m, g.a_m) && close(f.b_m, g.b_m) && close(f.c_m, g.c_m));
            assert!(
                close(f.normal, g.normal),
                "{:?} vs {:?}",
                f.normal,
                g.normal
            );
        }
        assert_eq!(view, p1.view(3, 0, 12));
    }
}
