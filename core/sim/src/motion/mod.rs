//! Motion models: point mass, point mass + rotation, quadcopter (spec §4).
//!
//! [`MotionSwarm`] owns the agents' true states and bottom controllers of the selected model.
//! Each model reproduces the original's numerics (explicit Euler etc.; the quadcopter matches
//! the original's 200-step reference trace to < 1e-9). Deliberate differences, each documented
//! where it is made:
//! * bug #12: the quadcopter's vertical velocity feed-forward is masked by bit 4, not bit 3;
//! * bug #13: PID memories are per agent, not shared by the swarm;
//! * bug #24: point_mass_rotation does not divide by a zero speed;
//! * bug #25: the quadcopter dynamics use the `gravity` parameter, not a literal 9.81;
//! * the quadcopter's yaw error is wrapped to [−π, π];
//! * a mode the model does not define holds the agent in place instead of failing;
//! * rounding-level changes for speed (reciprocals, arithmetic `atan2`/`asin`, a Newton 1/√,
//!   a PID derivative flushed to 0 instead of a subnormal).
//!
//! The quadcopter keeps its drones in SIMD lane groups ([`lanes`]) and runs about 30 ns per
//! drone and motion step (bottom control included) on AVX-512 hardware.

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
