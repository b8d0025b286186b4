//! Evaluation metrics.

pub mod evaluation_0;
mod pairs;
pub mod params;

pub use evaluation_0::Evaluation0;
