//! Shared test scaffolding: a deterministic random swarm, square-arena shills and a host.
#![allow(dead_code)]

use coflyers_abi::host::PluginInstance;
use coflyers_abi::{
    AgentObservation, ArenaView, Capacity, EnvironmentView, RandomSource, ShillAgent, TerrainView,
    UpperCommand,
};

/// `n` agents uniformly in [-half, half]² at z = 0.7 with speeds up to 0.3 m/s.
pub fn swarm(n: usize, half: f64, seed: u64) -> Vec<AgentObservation> {
    let mut r = coflyers_testkit::SplitMix64(seed);
    (0..n)
        .map(|i| AgentObservation {
            id: i as u32,
            position_m: [
                (r.next_f64() * 2.0 - 1.0) * half,
                (r.next_f64() * 2.0 - 1.0) * half,
                0.7,
            ],
            velocity_mps: [(r.next_f64() - 0.5) * 0.6, (r.next_f64() - 0.5) * 0.6, 0.0],
            ..Default::default()
        })
        .collect()
}

/// Shill agents every `dr` metres along the four walls of [-half, half]², pointing inward.
pub fn square_shills(half: f64, dr: f64) -> Vec<ShillAgent> {
    let n = (2.0 * half / dr).round() as usize;
    let mut out = Vec::new();
    for k in 0..=n {
        let t = -half + k as f64 * dr;
        out.push(ShillAgent {
            position_m: [-half, t, 0.7],
            direction: [1.0, 0.0, 0.0],
        });
        out.push(ShillAgent {
            position_m: [half, t, 0.7],
            direction: [-1.0, 0.0, 0.0],
        });
        out.push(ShillAgent {
            position_m: [t, -half, 0.7],
            direction: [0.0, 1.0, 0.0],
        });
        out.push(ShillAgent {
            position_m: [t, half, 0.7],
            direction: [0.0, -1.0, 0.0],
        });
    }
    out
}

/// An environment view borrowing `shills`.
pub fn env(shills: &[ShillAgent], half: f64) -> EnvironmentView {
    EnvironmentView {
        arena: ArenaView {
            min_m: [-half, -half, 0.0],
            max_m: [half, half, 2.0],
            walled_axes: 7,
            periodic_axes: 0,
        },
        shills: shills.as_ptr(),
        n_shills: shills.len() as u32,
        n_obstacles: 0,
        obstacles: core::ptr::null(),
        faces: core::ptr::null(),
        n_faces: 0,
        has_terrain: 0,
        terrain: TerrainView {
            heights_m: core::ptr::null(),
            rows: 0,
            cols: 0,
            origin_m: [0.0; 3],
            cell_m: [1.0; 3],
        },
    }
}

/// A static-linked instance with the given parameter values.
pub fn instance(values: &[f64], max_agents: usize, max_shills: usize) -> PluginInstance {
    // SAFETY: the static vtable lives for the whole program.
    unsafe {
        PluginInstance::create(
            vasarhelyi::vtable(),
            values,
            Capacity {
                max_agents,
                max_shills,
            },
        )
    }
    .expect("create")
}

/// Runs one step and returns the commands.
pub fn step(
    inst: &mut PluginInstance,
    agents: &[AgentObservation],
    env: &EnvironmentView,
) -> Vec<UpperCommand> {
    let mut out = vec![UpperCommand::default(); agents.len()];
    inst.step(0.1, 0.1, agents, env, None, RandomSource::none(), &mut out)
        .expect("step");
    out
}
