//! The delay ring: the last `depth` observations of every agent, one frame per tick, so a state
//! from exactly `depth − 1` ticks ago can be read without allocating.

use coflyers_abi::AgentObservation;

/// Frames of `n` observations in a ring of fixed depth.
#[derive(Clone, Debug)]
pub struct DelayRing {
    n: usize,
    depth: usize,
    frames: Vec<AgentObservation>,
    /// Frames pushed so far.
    pushed: u64,
}

impl DelayRing {
    /// A ring delaying by `delay_ticks`, every slot filled with `initial` (the agents wait at
    /// their start state before the run, as robotsim's `Wait` does).
    pub fn new(initial: &[AgentObservation], delay_ticks: usize) -> Self {
        let depth = delay_ticks + 1;
        let mut frames = Vec::with_capacity(initial.len() * depth);
        for _ in 0..depth {
            frames.extend_from_slice(initial);
        }
        Self {
            n: initial.len(),
            depth,
            frames,
            pushed: 0,
        }
    }

    /// Stores the frame of the current tick.
    pub fn push(&mut self, frame: &[AgentObservation]) {
        let slot = (self.pushed % self.depth as u64) as usize;
        self.frames[slot * self.n..(slot + 1) * self.n].copy_from_slice(frame);
        self.pushed += 1;
    }

    /// The frame from `depth − 1` ticks before the last push.
    pub fn delayed(&self) -> &[AgentObservation] {
        let slot = (self.pushed % self.depth as u64) as usize;
        &self.frames[slot * self.n..(slot + 1) * self.n]
    }
}
