//! Parameter auto-tuning (the original's `main_auto_tuning`, spec §7.2) with CMA-ES.
//!
//! A TUNE file ([`TuneConfig`]) names dotted scenario parameters with bounds; CMA-ES searches
//! the unit box mapped onto them. Every candidate runs K times with seeds
//! `repeat_seed + 0..K`, reduced by a [`Statistic`]. A whole generation is evaluated in
//! parallel (rayon) and reduced in index order, so a run is deterministic for its seed at any
//! thread count. The simulation itself is a callback ([`Evaluate`]): this crate does not know
//! the plugin registry.

pub mod checkpoint;
pub mod cmaes;
pub mod config;
pub mod convergence_plot;
pub mod error;
pub mod history;
pub mod history_csv;
pub mod overlay;
pub mod place;
pub mod run;
pub mod space;
pub mod statistic;

mod eigen;
mod rng;

pub use config::{ParamProblem, TuneConfig, TuneParam};
pub use error::TuneError;
pub use history::{Candidate, History};
pub use place::FilePlace;
pub use run::{Evaluate, Quiet, TuneObserver, TuneOptions, TuneOutcome, tune};
pub use statistic::Statistic;
