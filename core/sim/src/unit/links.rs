//! Whom each agent hears at a refresh: robotsim's `SelectNearbyVisibleAgents` — a neighbour
//! within the communication range R_C (3-D distance between the true current positions) whose
//! packet is not lost; the loss probability is ratio · (d / d_loss)², drawn independently per
//! observer and neighbour at each refresh.

use coflyers_abi::AgentObservation;

use crate::rng::SimRng;

/// The neighbour lists in CSR form, capacity fixed at construction.
#[derive(Clone, Debug)]
pub struct Links {
    offsets: Vec<u32>,
    ids: Vec<u32>,
    range_m: f64,
    /// ratio / d_loss², 1/m².
    loss_per_m2: f64,
}

impl Links {
    /// Lists for `n` agents: everyone hears everyone until the first [`Links::rebuild`].
    pub fn new(n: usize, range_m: f64, ratio: f64, distance_m: f64) -> Self {
        let mut offsets = Vec::with_capacity(n + 1);
        let mut ids = Vec::with_capacity(n * n.saturating_sub(1));
        offsets.push(0);
        for i in 0..n {
            ids.extend((0..n as u32).filter(|&j| j as usize != i));
            offsets.push(ids.len() as u32);
        }
        Self {
            offsets,
            ids,
            range_m,
            loss_per_m2: ratio / (distance_m * distance_m),
        }
    }

    /// Recomputes the lists from the true positions, drawing one uniform per in-range pair
    /// from `rng` (observer-major, ascending) when packets can be lost.
    pub fn rebuild(&mut self, truth: &[AgentObservation], rng: &mut SimRng) {
        self.ids.clear();
        self.offsets.truncate(1);
        let r2 = self.range_m * self.range_m;
        for (i, a) in truth.iter().enumerate() {
            for (j, b) in truth.iter().enumerate() {
                if i == j {
                    continue;
                }
                let d2 = dist2(a.position_m, b.position_m);
                if d2 > r2 || d2.is_nan() {
                    continue;
                }
                if self.loss_per_m2 > 0.0 && rng.uniform() < d2 * self.loss_per_m2 {
                    continue;
                }
                self.ids.push(j as u32);
            }
            self.offsets.push(self.ids.len() as u32);
        }
    }

    /// `n + 1` offsets into [`Links::ids`].
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// Ascending neighbour indices per observer.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// The agents observer `i` hears.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.ids[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum()
}
