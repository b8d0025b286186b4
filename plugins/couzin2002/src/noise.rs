//! The rotational noise (spec §2.3 step 6) for all agents at once.
//!
//! [`noisy`] is the definition for one agent. [`Noise::apply`] runs it over all agents in one
//! loop compiled also for AVX2 and AVX-512 (picked at run time): it uses only IEEE operations
//! and [`coflyers_fastmath::sin_cos`], so every path gives the bits of [`noisy`].

use coflyers_fastmath::{Simd, multiversion};

use crate::params::Params;
use crate::vec3::{V3, norm, rotate, scale};

/// `d` rotated by the noise: axis from the three uniforms `u`, angle from the standard normal
/// `z`.
///
/// With `compat_original` (the original's rule): axis u/|u| (first octant), angle drawn in
/// degrees (z·sigma·180/π) and converted back. Otherwise the angle is sigma·z rad about the
/// z axis when `planar`, else about the axis uniform on the sphere given by u[0] (its cosine
/// to z) and u[1] (its azimuth); u[2] is unused (drawn to keep the stream aligned).
#[inline(always)]
pub(crate) fn noisy(p: &Params, planar: bool, d: V3, u: V3, z: f64) -> V3 {
    if p.compat_original {
        let e = scale(u, 1.0 / norm(u));
        let phi_deg = z * (p.sigma * 180.0 / std::f64::consts::PI);
        return rotate(d, e, phi_deg * std::f64::consts::PI / 180.0);
    }
    let phi = p.sigma * z;
    if planar {
        return rotate(d, [0.0, 0.0, 1.0], phi);
    }
    let cz = 2.0 * u[0] - 1.0;
    let s = (1.0 - cz * cz).max(0.0).sqrt();
    let (sin_psi, cos_psi) = coflyers_fastmath::sin_cos(std::f64::consts::TAU * u[1]);
    rotate(d, [s * cos_psi, s * sin_psi, cz], phi)
}

/// The noise loop with the kernel copy detected once, and structure-of-arrays buffers for
/// it (sized at create).
pub(crate) struct Noise {
    /// Directions x, y, z; uniforms 0, 1, 2; normals (one entry per agent each).
    soa: [Vec<f64>; 7],
    simd: Simd,
}

impl Noise {
    /// Buffers for up to `n` agents; detects the CPU's vector extensions.
    pub(crate) fn new(n: usize) -> Self {
        Self {
            soa: std::array::from_fn(|_| vec![0.0; n]),
            simd: Simd::detect(),
        }
    }

    /// `dirs[i] = noisy(p, planar, dirs[i], uniforms[3i..3i + 3], normals[i])` for every i
    /// (at most the capacity; `uniforms` and `normals` hold at least 3·len and len values).
    pub(crate) fn apply(
        &mut self,
        p: &Params,
        planar: bool,
        dirs: &mut [V3],
        uniforms: &[f64],
        normals: &[f64],
    ) {
        let n = dirs.len();
        let [dx, dy, dz, u0, u1, u2, z] = &mut self.soa;
        for (i, d) in dirs.iter().enumerate() {
            (dx[i], dy[i], dz[i]) = (d[0], d[1], d[2]);
            (u0[i], u1[i], u2[i]) = (uniforms[3 * i], uniforms[3 * i + 1], uniforms[3 * i + 2]);
            z[i] = normals[i];
        }
        let lanes = Lanes {
            d: [&mut dx[..n], &mut dy[..n], &mut dz[..n]],
            u: [&u0[..n], &u1[..n], &u2[..n]],
            z: &z[..n],
        };
        run(self.simd, p, planar, lanes);
        for (i, d) in dirs.iter_mut().enumerate() {
            *d = [dx[i], dy[i], dz[i]];
        }
    }
}

multiversion! {
    /// The loop through the copy compiled for `simd`.
    fn run(p: &Params, planar: bool, lanes: Lanes<'_>) => run_lanes
}

/// Equal-length per-agent slices: directions (rotated in place), uniforms, normals.
struct Lanes<'a> {
    d: [&'a mut [f64]; 3],
    u: [&'a [f64]; 3],
    z: &'a [f64],
}

/// One loop per mode (so the mode tests leave the loop bodies).
#[inline(always)]
fn run_lanes(p: &Params, planar: bool, lanes: Lanes<'_>) {
    let Lanes {
        d: [dx, dy, dz],
        u: [u0, u1, u2],
        z,
    } = lanes;
    match (p.compat_original, planar) {
        (true, _) => each(p, true, false, dx, dy, dz, u0, u1, u2, z),
        (false, true) => each(p, false, true, dx, dy, dz, u0, u1, u2, z),
        (false, false) => each(p, false, false, dx, dy, dz, u0, u1, u2, z),
    }
}

/// [`noisy`] for every lane, with the mode fixed (the slices are separate reference
/// arguments, so the compiler knows they do not overlap and vectorises the loop).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn each(
    p: &Params,
    compat: bool,
    planar: bool,
    dx: &mut [f64],
    dy: &mut [f64],
    dz: &mut [f64],
    u0: &[f64],
    u1: &[f64],
    u2: &[f64],
    z: &[f64],
) {
    let mut q = *p;
    q.compat_original = compat;
    let n = z.len();
    let (dx, dy, dz) = (&mut dx[..n], &mut dy[..n], &mut dz[..n]);
    let (u0, u1, u2) = (&u0[..n], &u1[..n], &u2[..n]);
    for i in 0..n {
        let d = noisy(
            &q,
            planar,
            [dx[i], dy[i], dz[i]],
            [u0[i], u1[i], u2[i]],
            z[i],
        );
        (dx[i], dy[i], dz[i]) = (d[0], d[1], d[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_path_gives_the_bits_of_the_definition() {
        let mut s = 17u64;
        let mut rng = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 203;
        let dirs: Vec<V3> = (0..n)
            .map(|_| [rng() - 0.5, rng() - 0.5, rng() - 0.5])
            .collect();
        let uniforms: Vec<f64> = (0..3 * n).map(|_| rng()).collect();
        let normals: Vec<f64> = (0..n).map(|_| (rng() - 0.5) * 8.0).collect();
        for compat in [0.0, 1.0] {
            for dim in [2.0, 3.0] {
                let p =
                    Params::from_values(&[3.0, 1.0, 2.0, 4.0, 2.0, 1.3, dim, 1.0, compat]).unwrap();
                let planar = p.dim == 2 && !p.compat_original;
                let want: Vec<V3> = (0..n)
                    .map(|i| {
                        let u = [uniforms[3 * i], uniforms[3 * i + 1], uniforms[3 * i + 2]];
                        std::hint::black_box(noisy)(&p, planar, dirs[i], u, normals[i])
                    })
                    .collect();
                let mut noise = Noise::new(n);
                for variant in Simd::available() {
                    noise.simd = variant;
                    let mut got = dirs.clone();
                    noise.apply(&p, planar, &mut got, &uniforms, &normals);
                    for i in 0..n {
                        assert_eq!(
                            got[i].map(f64::to_bits),
                            want[i].map(f64::to_bits),
                            "compat {compat} dim {dim} i {i} ({variant:?})"
                        );
                    }
                }
            }
        }
    }
}
