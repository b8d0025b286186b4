//! Motion models: point mass, point mass + rotation, quadcopter.

pub mod params;
