//! Missions: unattended flights scripted as a list of steps (take off to a height, wait, fly
//! the algorithm for a while, swap the plugin, set parameters, hover, land), per drone set.
//! [`file`] reads and checks a mission file; [`runner`] runs it beside the loop through the
//! control API and logs each step as a flight-log event.

pub mod file;
pub mod runner;

pub use file::{Action, Mission, MissionError, Step};
pub use runner::{MissionReport, MissionRunner};
