//! Motion models: point mass, point mass + rotation, quadcopter (spec §4).
//!
//! [`MotionSwarm`] owns the agents' true states and bottom controllers of the selected model.
//! Each model reproduces the original's numerics (explicit Euler etc.); the few places where it
//! deliberately differs are documented on the function concerned, with the spec's bug number.

pub mod euler;
pub mod lanes;
pub mod masks;
pub mod params;
pub mod pid;
pub mod point_mass;
pub mod point_mass_rotation;
pub mod quadcopter;
mod swarm;

pub use masks::BottomMask;
pub use swarm::MotionSwarm;
