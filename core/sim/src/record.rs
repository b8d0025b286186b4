//! What a run produces, as plain data for writers and plots (`coflyers-lab`).

use coflyers_abi::{AgentObservation, ArenaView, Face};

/// Recorded agent observations, frame-major (`states[frame * n_agents + agent]`).
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    pub n_agents: usize,
    /// Time of each frame, s (the original's convention: frame m holds the pre-update state).
    pub times_s: Vec<f64>,
    pub states: Vec<AgentObservation>,
}

impl Trajectory {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// True if no frame was recorded.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// Agents of frame `m`.
    pub fn frame(&self, m: usize) -> &[AgentObservation] {
        &self.states[m * self.n_agents..(m + 1) * self.n_agents]
    }

    /// Appends a frame.
    pub fn push(&mut self, time_s: f64, agents: &[AgentObservation]) {
        debug_assert_eq!(agents.len(), self.n_agents);
        self.times_s.push(time_s);
        self.states.extend_from_slice(agents);
    }
}

/// Per-upper-step metric values, row-major (`values[step * names.len() + metric]`).
#[derive(Clone, Debug, Default)]
pub struct MetricSeries {
    pub names: Vec<String>,
    pub times_s: Vec<f64>,
    pub values: Vec<f64>,
}

impl MetricSeries {
    /// Values of step `k`.
    pub fn row(&self, k: usize) -> &[f64] {
        let m = self.names.len();
        &self.values[k * m..(k + 1) * m]
    }

    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// True if no step was recorded.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }
}

/// The averaged result of a run: fitness first, then every averaged metric.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Averages {
    /// Fitness (lower is better for evaluation_0).
    pub fitness: f64,
    /// (name, mean) for every per-step metric.
    pub means: Vec<(String, f64)>,
}

/// Static geometry for drawing: arena and map faces.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub arena: ArenaView,
    pub faces: Vec<Face>,
}
