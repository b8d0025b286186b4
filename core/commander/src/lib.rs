//! The commander: the process that flies a real swarm.
//!
//! A fixed-rate loop ([`rt`]) takes the newest pose of every drone from the fleet links
//! ([`poses`]), runs the swarm plugin ([`slot`], hot-swappable at a tick boundary), passes the
//! result through the [`safety`] filter and the per-drone flight [`modes`], and sends the commands.
//! Nothing in a tick allocates. Each tick's inputs and outputs leave the loop through a
//! lock-free ring to the flight [`log`] writer; [`replay`] re-runs a plugin on a log and checks
//! the commands bit for bit. A [`control`] plane (Unix socket) swaps plugins, sets parameters
//! and sends takeoff / land / hover / emergency while the loop runs.

pub mod commander;
pub mod config;
pub mod control;
pub mod log;
pub mod mission;
pub mod modes;
pub mod poses;
pub mod random;
pub mod replay;
pub mod rt;
pub mod safety;
pub mod slot;
