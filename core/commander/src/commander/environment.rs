//! The map the plugin sees in the commander: the simulator's [`Surroundings`], so that a plugin
//! flown with `coflyers fly` gets the same environment and lidar as under `coflyers sim` for the
//! same scenario and poses (one implementation for both hosts).

use coflyers_abi::Capacity;

pub use coflyers_sim::surroundings::{Surroundings as Environment, ViewDigest};

use super::FleetLink;

/// The arena of `env` as a box, if it has volume on every axis (the default geofence).
pub fn arena_box(env: &Environment) -> Option<([f64; 3], [f64; 3])> {
    let a = &env.map().arena;
    (0..3)
        .all(|k| a.max_m[k] > a.min_m[k] && a.min_m[k].is_finite() && a.max_m[k].is_finite())
        .then_some((a.min_m, a.max_m))
}

/// The capacities a plugin instance needs for these fleets and this map.
pub fn plugin_capacity(fleets: &[FleetLink], env: &Environment) -> Capacity {
    Capacity {
        max_agents: fleets.iter().map(|f| f.drones.len()).sum(),
        max_shills: env.shills().len(),
    }
}
