//! Vásárhelyi et al. (2018) flocking as a coflyers plugin, exactly as the original CoFlyers
//! `Vasarhelyi_module_generate_desire` computes it (spec §2.1): self-propulsion at `v_flock`,
//! linear repulsion, braking-curve velocity alignment ("friction"), shill agents for walls and
//! terrain, a speed cap, horizontal (2-D) motion at a fixed height, or (`dim = 3`) the same
//! terms on 3-D distances and velocities with a 3-D velocity command (robotsim's 3-D mode).
//!
//! Neighbour and shill searches use uniform grids with exact cutoffs derived from the braking
//! curve, and terms are summed in ascending index order, so results are bit-identical to the
//! all-pairs definition.

mod braking;
mod params;
mod terms;

use coflyers_abi::{
    Capacity, ControlMode, Input, ParamSpec, RandomSource, StepError, SwarmAlgorithm, UpperCommand,
    export_plugin,
};

pub use braking::{braking_distance, braking_speed};
pub use params::{PARAMS, Params};

use coflyers_neighbours::Grid2;

/// Plugin instance: parameters plus buffers sized at create.
pub struct Vasarhelyi {
    params: Params,
    agents: Grid2,
    shills: Grid2,
    /// Identity of the shill set the shill grid was built for (pointer, count).
    shill_key: (usize, usize),
    candidates: Vec<u32>,
    capacity: Capacity,
}

impl SwarmAlgorithm for Vasarhelyi {
    const NAME: &'static str = "vasarhelyi";
    const VERSION: &'static str = env!("CARGO_PKG_VERSION");
    const DESCRIPTION: &'static str =
        "Vásárhelyi et al. 2018 flocking: repulsion, braking-curve alignment, shill walls";
    const PARAMS: &'static [ParamSpec] = &PARAMS;

    fn create(values: &[f64], capacity: Capacity) -> Result<Self, StepError> {
        let params = Params::from_values(values)?;
        Ok(Self {
            params,
            agents: Grid2::with_capacity(capacity.max_agents),
            shills: Grid2::with_capacity(capacity.max_shills),
            shill_key: (0, usize::MAX),
            candidates: Vec::with_capacity(capacity.max_agents.max(capacity.max_shills)),
            capacity,
        })
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        let n = input.agents.len();
        if n > self.capacity.max_agents {
            return Err(StepError::invalid_input(
                "more agents than the capacity given at create",
            ));
        }
        let shills = input.env.shills;
        if shills.len() > self.capacity.max_shills {
            return Err(StepError::invalid_input(
                "more shill agents than the capacity given at create",
            ));
        }
        let key = (shills.as_ptr() as usize, shills.len());
        if key != self.shill_key {
            self.shills.rebuild(
                shills.iter().map(|s| [s.position_m[0], s.position_m[1]]),
                shills_cell(&self.params),
            );
            self.shill_key = key;
        }
        // Own measured states may differ from what the others receive (unit model): both count.
        let dim3 = self.params.dim3;
        let v_all_max = input
            .agents
            .iter()
            .chain(input.own)
            .map(|a| speed(a.velocity_mps, dim3))
            .fold(0.0, f64::max);
        // Cell size: the largest interaction cutoff any agent can have this tick.
        let cell = self.params.neighbour_cutoff(v_all_max, v_all_max);
        self.agents.rebuild(
            input
                .agents
                .iter()
                .map(|a| [a.position_m[0], a.position_m[1]]),
            cell,
        );
        for (i, cmd) in out.iter_mut().enumerate() {
            let v = terms::desired_velocity(
                &self.params,
                input,
                i,
                v_all_max,
                &self.agents,
                &self.shills,
                &mut self.candidates,
                random,
            );
            let a = input.own(i);
            *cmd = if self.params.dim3 {
                UpperCommand {
                    mode: ControlMode::VELOCITY,
                    position_m: a.position_m,
                    velocity_mps: v,
                    ..UpperCommand::default()
                }
            } else {
                UpperCommand {
                    mode: ControlMode::VELOCITY_HORIZONTAL,
                    position_m: [a.position_m[0], a.position_m[1], self.params.height],
                    velocity_mps: [v[0], v[1], 0.0],
                    ..UpperCommand::default()
                }
            };
        }
        Ok(())
    }

    fn set_params(&mut self, values: &[f64]) -> Result<(), StepError> {
        self.params = Params::from_values(values)?;
        self.shill_key = (0, usize::MAX);
        Ok(())
    }
}

/// Horizontal (2-D) or full (3-D) speed, m/s.
fn speed(v: [f64; 3], dim3: bool) -> f64 {
    let z = if dim3 { v[2] * v[2] } else { 0.0 };
    (v[0] * v[0] + v[1] * v[1] + z).sqrt()
}

/// Shill-grid cell size: the shill cutoff at the capped speed.
fn shills_cell(p: &Params) -> f64 {
    p.shill_cutoff(p.v_max.max(p.v_flock))
}

export_plugin!(Vasarhelyi);
