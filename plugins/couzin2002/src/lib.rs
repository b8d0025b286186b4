//! Couzin et al. (2002) zones of repulsion, orientation and attraction as a coflyers plugin
//! (spec §2.3), with a field of view and rotational noise; 3-D by default.
//!
//! By default it follows the paper where the original CoFlyers code differs (spec bug #21):
//! the agent's own heading counts in the zone of orientation, d_o and d_a are normalised before
//! they are averaged, the desired direction is a unit vector (so the commanded speed is
//! `v_flock`, bug #30), the noise axis is uniform on the sphere (about z for dim = 2), and
//! dim = 2 flies horizontally at `height`. `sigma` is the std of the noise angle in radians in
//! both modes (the original's degree round trip gives the same std). `compat_original = 1`
//! reproduces the original's rules exactly.
//!
//! Draw order per step (the original's): 3·N uniforms, agent by agent (MATLAB `rand(3, N)`,
//! column-major), then N normals, fetched with one `fill_uniform` and one `fill_normal` call
//! into buffers sized at create. The default mode consumes the same draws (the third uniform
//! of each agent is unused), so both modes keep the host stream aligned.
//!
//! Results are deterministic on every CPU: the zone sums are exact fixed-point sums and the
//! geometry and noise use IEEE operations and `coflyers_fastmath` only (no libm), so the
//! vectorised kernels (AVX-512, AVX2, picked at run time) give the bits of the scalar
//! definitions (`zones::direction`, `noise::noisy`); see `zones` for the rounding-level
//! differences from the spec's formulas.

mod noise;
mod params;
mod vec3;
mod zones;

use coflyers_abi::{
    Capacity, ControlMode, Input, ParamSpec, RandomSource, StepError, SwarmAlgorithm, UpperCommand,
    export_plugin,
};
use coflyers_neighbours::Space;

pub use params::{PARAMS, Params};
use vec3::{V3, norm, scale};

/// Regulariser of the heading normalisation V̂ = v/(|v| + 1e-8), m/s (the original's).
const HEADING_EPS_MPS: f64 = 1e-8;

/// Plugin instance: parameters plus per-agent buffers sized at create.
pub struct Couzin2002 {
    params: Params,
    headings: Vec<V3>,
    /// The step's 3·N uniforms (agent by agent) and N normals.
    uniforms: Vec<f64>,
    normals: Vec<f64>,
    /// Desired directions, before and then after the noise, one per agent.
    directions: Vec<V3>,
    /// Structure-of-arrays copies for the blocked zone evaluation.
    blocks: zones::Blocks,
    /// The vectorised noise rotation.
    noise: noise::Noise,
}

impl SwarmAlgorithm for Couzin2002 {
    const NAME: &'static str = "couzin2002";
    const VERSION: &'static str = env!("CARGO_PKG_VERSION");
    const DESCRIPTION: &'static str =
        "Couzin et al. 2002: zones of repulsion, orientation and attraction, field of view, noise";
    const PARAMS: &'static [ParamSpec] = &PARAMS;

    fn create(values: &[f64], capacity: Capacity) -> Result<Self, StepError> {
        let n = capacity.max_agents;
        Ok(Self {
            params: Params::from_values(values)?,
            headings: vec![[0.0; 3]; n],
            uniforms: vec![0.0; 3 * n],
            normals: vec![0.0; n],
            directions: vec![[0.0; 3]; n],
            blocks: zones::Blocks::with_capacity(n),
            noise: noise::Noise::new(n),
        })
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        let agents = input.agents;
        let n = agents.len();
        if n > self.headings.len() {
            return Err(StepError::invalid_input(
                "more agents than the capacity given at create",
            ));
        }
        let p = self.params;
        let planar = p.dim == 2 && !p.compat_original;
        let space = if planar {
            Space::PLANAR
        } else {
            Space::SPATIAL
        };
        for (h, a) in self.headings.iter_mut().zip(agents) {
            let mut v = a.velocity_mps;
            if planar {
                v[2] = 0.0;
            }
            *h = scale(v, 1.0 / (norm(v) + HEADING_EPS_MPS));
        }
        random.fill_uniform(&mut self.uniforms[..3 * n]);
        random.fill_normal(&mut self.normals[..n]);
        self.blocks.directions(
            &p,
            &space,
            agents,
            &self.headings[..n],
            &mut self.directions[..n],
        );
        self.noise.apply(
            &p,
            planar,
            &mut self.directions[..n],
            &self.uniforms[..3 * n],
            &self.normals[..n],
        );
        for (i, cmd) in out.iter_mut().enumerate().take(n) {
            let d = self.directions[i];
            let a = &agents[i];
            let (mode, z) = if p.dim == 3 {
                (ControlMode::VELOCITY, a.position_m[2])
            } else if planar {
                (ControlMode::VELOCITY_HORIZONTAL, p.height)
            } else {
                (ControlMode::VELOCITY_HORIZONTAL, a.position_m[2])
            };
            *cmd = UpperCommand {
                mode,
                position_m: [a.position_m[0], a.position_m[1], z],
                velocity_mps: scale(d, p.v_flock),
                ..UpperCommand::default()
            };
        }
        Ok(())
    }

    fn set_params(&mut self, values: &[f64]) -> Result<(), StepError> {
        self.params = Params::from_values(values)?;
        Ok(())
    }
}

export_plugin!(Couzin2002);
