//! `Vicsek1995_eva` (§3.4): the order parameter φ_v = |mean_i v_i| / v_flock on 3-D velocities;
//! the fitness is its mean.

use coflyers_abi::observation::AgentObservation;

use super::params::Vicsek1995EvaParams;

/// The per-step metric.
#[derive(Clone, Debug)]
pub struct Vicsek1995Eva {
    params: Vicsek1995EvaParams,
}

impl Vicsek1995Eva {
    /// Names of the per-step values, in output order.
    pub const NAMES: [&'static str; 1] = ["phi_v"];

    /// A metric with these parameters.
    pub fn new(params: &Vicsek1995EvaParams) -> Self {
        Self {
            params: params.clone(),
        }
    }

    /// One step on the true observations: `out = [φ_v]` (NaN for an empty swarm).
    pub fn evaluate(&self, agents: &[AgentObservation], out: &mut [f64; 1]) {
        let mut s = [0.0; 3];
        for a in agents {
            for (s, v) in s.iter_mut().zip(a.velocity_mps) {
                *s += v;
            }
        }
        let n = agents.len() as f64;
        let m = [s[0] / n, s[1] / n, s[2] / n];
        out[0] = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt() / self.params.v_flock;
    }

    /// The fitness over a run: (F = mean φ_v, [mean φ_v]); NaN with no rows.
    pub fn average(rows: &[f64]) -> (f64, [f64; 1]) {
        let mean = rows.iter().sum::<f64>() / rows.len() as f64;
        (mean, [mean])
    }
}
