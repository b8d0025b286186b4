//! The simulated world of coflyers-rs.
//!
//! A [`world::World`] owns the agents' true states, a motion model, the map, the noise module,
//! the evaluation metric and the seeded random stream, and steps them exactly in the order of the
//! original CoFlyers prototype loop. The swarm algorithm is a plugin
//! ([`coflyers_abi::host::PluginInstance`]), the same one the commander flies.

mod commands;
pub mod evaluation;
pub mod import;
pub mod map;
pub mod math;
pub mod motion;
pub mod noise;
pub mod record;
pub mod rng;
pub mod scenario;
pub mod sensor;
pub mod surroundings;
pub mod unit;
pub mod world;
