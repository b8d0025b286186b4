//! `Couzin2002_eva` (§3.3): group polarisation p_group and angular momentum m_group; the
//! fitness is mean(p)·mean(m).

use coflyers_abi::observation::AgentObservation;

/// Regulariser of the heading normalisation V̂ = v/(|v| + 1e-8), m/s (the original's).
const HEADING_EPS_MPS: f64 = 1e-8;

/// The per-step metric (no parameters).
#[derive(Clone, Debug, Default)]
pub struct Couzin2002Eva;

impl Couzin2002Eva {
    /// Names of the per-step values, in output order.
    pub const NAMES: [&'static str; 2] = ["p_group", "m_group"];

    /// One step on the true 3-D observations, `out = [p_group, m_group]`:
    /// p_group = |Σ V̂_i|/N with V̂_i = v_i/(|v_i| + 1e-8); m_group = |(1/N) Σ n_i| with
    /// n_i = unit((c_i − c_g) × V̂_i), c_g the mean position, and a zero cross product counting
    /// as 0 (as the original's NaN → 0). NaN for an empty swarm.
    pub fn evaluate(&self, agents: &[AgentObservation], out: &mut [f64; 2]) {
        let n = agents.len() as f64;
        let mut c_g = [0.0; 3];
        for a in agents {
            for (c, x) in c_g.iter_mut().zip(a.position_m) {
                *c += x;
            }
        }
        let c_g = c_g.map(|c| c / n);
        let (mut p, mut m) = ([0.0; 3], [0.0; 3]);
        for a in agents {
            let v = a.velocity_mps;
            let h = v.map(|x| x / (norm(v) + HEADING_EPS_MPS));
            let r = [
                a.position_m[0] - c_g[0],
                a.position_m[1] - c_g[1],
                a.position_m[2] - c_g[2],
            ];
            let x = [
                r[1] * h[2] - r[2] * h[1],
                r[2] * h[0] - r[0] * h[2],
                r[0] * h[1] - r[1] * h[0],
            ];
            let len = norm(x);
            for k in 0..3 {
                p[k] += h[k];
                if len > 0.0 {
                    m[k] += x[k] / len;
                }
            }
        }
        *out = [norm(p) / n, norm(m) / n];
    }

    /// The fitness over a run from row-major `[p, m]` rows: (F = mean p · mean m,
    /// [mean p, mean m]); NaN with no rows.
    pub fn average(rows: &[f64]) -> (f64, [f64; 2]) {
        let count = (rows.len() / 2) as f64;
        let (mut p, mut m) = (0.0, 0.0);
        for r in rows.chunks_exact(2) {
            p += r[0];
            m += r[1];
        }
        let (p, m) = (p / count, m / count);
        (p * m, [p, m])
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
