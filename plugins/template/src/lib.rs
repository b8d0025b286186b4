//! A minimal swarm plugin: every agent flies at `v_flock` along the swarm's mean horizontal
//! heading and holds `height` — the behaviour of the original's generated `user_swarm` module.
//!
//! `coflyers new-plugin NAME` copies this file into a new crate; edit `PARAMS`, `create` and
//! `step`. Rules: allocate in `create` only (sized from `Capacity`), draw randomness from
//! `random`, keep no `thread_local!` with a destructor.

use coflyers_abi::{
    AgentObservation, Capacity, ControlMode, Input, ParamSpec, RandomSource, StepError,
    SwarmAlgorithm, UpperCommand, export_plugin,
};

/// Declared parameters: config keys `swarm.template.<name>`, passed to `create` in this order.
pub const PARAMS: [ParamSpec; 2] = [
    ParamSpec::new("v_flock", "m/s", 0.1, 0.0, 100.0, "flight speed"),
    ParamSpec::new("height", "m", 1.0, -1.0e4, 1.0e5, "commanded altitude"),
];

/// The template's behaviour, shared with plugins that keep it (e.g. `crossing`): every agent
/// flies at `v_flock_mps` along the unit mean of all horizontal velocities (zero if that mean is
/// zero) and holds `height_m`. Writes `min(agents.len(), out.len())` commands; allocation-free.
pub fn fly_mean_heading(
    agents: &[AgentObservation],
    v_flock_mps: f64,
    height_m: f64,
    out: &mut [UpperCommand],
) {
    let (mut mx, mut my) = (0.0, 0.0);
    for a in agents {
        mx += a.velocity_mps[0];
        my += a.velocity_mps[1];
    }
    let len = (mx * mx + my * my).sqrt();
    let heading = if len > 0.0 {
        [mx / len, my / len]
    } else {
        [0.0, 0.0]
    };
    for (a, c) in agents.iter().zip(out.iter_mut()) {
        *c = UpperCommand {
            mode: ControlMode::VELOCITY_HORIZONTAL,
            position_m: [a.position_m[0], a.position_m[1], height_m],
            velocity_mps: [v_flock_mps * heading[0], v_flock_mps * heading[1], 0.0],
            ..UpperCommand::default()
        };
    }
}

/// The plugin instance.
pub struct TemplateSwarm {
    v_flock_mps: f64,
    height_m: f64,
}

impl SwarmAlgorithm for TemplateSwarm {
    const NAME: &'static str = "template";
    const VERSION: &'static str = env!("CARGO_PKG_VERSION");
    const DESCRIPTION: &'static str = "fly along the mean heading at v_flock, hold height";
    const PARAMS: &'static [ParamSpec] = &PARAMS;

    fn create(params: &[f64], _capacity: Capacity) -> Result<Self, StepError> {
        Ok(Self {
            v_flock_mps: params[0],
            height_m: params[1],
        })
    }

    fn step(
        &mut self,
        input: &Input<'_>,
        _random: &mut RandomSource,
        out: &mut [UpperCommand],
    ) -> Result<(), StepError> {
        fly_mean_heading(input.agents, self.v_flock_mps, self.height_m, out);
        Ok(())
    }

    fn set_params(&mut self, params: &[f64]) -> Result<(), StepError> {
        *self = Self::create(params, Capacity::default())?;
        Ok(())
    }
}

export_plugin!(TemplateSwarm);

#[cfg(test)]
mod tests {
    use super::*;
    use coflyers_abi::{AgentObservation, ArenaView, Env};

    #[test]
    fn flies_along_the_mean_heading_at_height() {
        let agents = [
            AgentObservation {
                velocity_mps: [1.0, 0.0, 0.0],
                ..Default::default()
            },
            AgentObservation {
                position_m: [2.0, 3.0, 0.5],
                velocity_mps: [0.0, 1.0, 0.0],
                ..Default::default()
            },
        ];
        let env = Env {
            arena: ArenaView::default(),
            shills: &[],
            obstacles: &[],
            faces: &[],
            terrain: None,
        };
        let input = Input {
            time_s: 0.0,
            dt_s: 0.1,
            agents: &agents,
            own: &[],
            heard: None,
            env,
            lidar: None,
        };
        let mut p = TemplateSwarm::create(
            &[0.2, 1.5],
            Capacity {
                max_agents: 2,
                max_shills: 0,
            },
        )
        .unwrap();
        let mut out = [UpperCommand::default(); 2];
        p.step(&input, &mut RandomSource::none(), &mut out).unwrap();
        let s = 0.2 / 2f64.sqrt();
        for c in &out {
            assert_eq!(c.mode, ControlMode::VELOCITY_HORIZONTAL);
            assert!((c.velocity_mps[0] - s).abs() < 1e-15 && (c.velocity_mps[1] - s).abs() < 1e-15);
            assert_eq!(c.position_m[2], 1.5);
        }
        assert_eq!(out[1].position_m[..2], [2.0, 3.0]);
    }
}
