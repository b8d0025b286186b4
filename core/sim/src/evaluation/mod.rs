//! Evaluation metrics.

pub mod params;
