//! `Couzin2002_eva` (§3.3): group polarisation p_group and angular momentum m_group; the
//! fitness is mean(p)·mean(m).

use coflyers_abi::observation::AgentObservation;

use coflyers_fastmath::{Simd, multiversion};

/// Agents per block of the per-agent pass.
const LANES: usize = 8;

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
    ///
    /// The per-agent terms are computed [`LANES`] agents at a time (vectorised), each
    /// normalisation as one reciprocal and three products (each component within about
    /// 1.5 ulp of the quotient); the sums then run in agent order.
    pub fn evaluate(&self, agents: &[AgentObservation], out: &mut [f64; 2]) {
        *out = evaluate_simd(Simd::detect(), agents);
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

/// [`Couzin2002Eva::evaluate`]'s body.
#[inline(always)]
fn evaluate_lanes(agents: &[AgentObservation]) -> [f64; 2] {
    let n = agents.len() as f64;
    let mut c_g = [0.0; 3];
    for a in agents {
        for (c, x) in c_g.iter_mut().zip(a.position_m) {
            *c += x;
        }
    }
    let c_g = c_g.map(|c| c / n);
    let (mut p, mut m) = ([0.0; 3], [0.0; 3]);
    let mut blocks = agents.chunks_exact(LANES);
    for block in &mut blocks {
        let block: &[AgentObservation; LANES] = block.try_into().expect("a block of LANES");
        accumulate(block, c_g, &mut p, &mut m);
    }
    accumulate(blocks.remainder(), c_g, &mut p, &mut m);
    [norm(p) / n, norm(m) / n]
}

/// Adds the terms of `block` (at most [`LANES`] agents) to the sums `p` and `m` in agent
/// order: first every agent's terms (independent, vectorised), then the additions.
#[inline(always)]
fn accumulate(block: &[AgentObservation], c_g: [f64; 3], p: &mut [f64; 3], m: &mut [f64; 3]) {
    let mut h = [[0.0; LANES]; 3];
    let mut u = [[0.0; LANES]; 3];
    for (l, a) in block.iter().enumerate().take(LANES) {
        let (hl, ul) = terms(a, c_g);
        for k in 0..3 {
            h[k][l] = hl[k];
            u[k][l] = ul[k];
        }
    }
    for l in 0..block.len().min(LANES) {
        for k in 0..3 {
            p[k] += h[k][l];
            m[k] += u[k][l];
        }
    }
}

multiversion! {
    /// [`evaluate_lanes`] in the copy for `simd`.
    fn evaluate_simd(agents: &[AgentObservation]) -> [f64; 2] => evaluate_lanes
}

/// One agent's heading V̂ and unit angular term n (0 for a zero cross product).
#[inline(always)]
fn terms(a: &AgentObservation, c_g: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let v = a.velocity_mps;
    let inv = 1.0 / (norm(v) + HEADING_EPS_MPS);
    let h = v.map(|x| x * inv);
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
    let inv_len = 1.0 / len;
    let u = x.map(|x| if len > 0.0 { x * inv_len } else { 0.0 });
    (h, u)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kernel copy gives the scalar copy's bits, and the values are within rounding of
    /// the quotient form.
    #[test]
    fn kernel_copies_agree() {
        let mut s = 7u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let agents: Vec<AgentObservation> = (0..203)
            .map(|i| AgentObservation {
                position_m: [rnd() * 10.0, rnd() * 10.0, rnd() * 10.0],
                velocity_mps: if i % 9 == 0 {
                    [0.0; 3]
                } else {
                    [rnd() * 3.0, rnd() * 3.0, rnd() * 3.0]
                },
                ..AgentObservation::default()
            })
            .collect();
        let scalar = evaluate_simd(Simd::SCALAR, &agents);
        for simd in Simd::available() {
            let got = evaluate_simd(simd, &agents);
            assert_eq!(got.map(f64::to_bits), scalar.map(f64::to_bits), "{simd:?}");
        }
        // The quotient form (the original's).
        let n = agents.len() as f64;
        let mut c_g = [0.0; 3];
        for a in &agents {
            for (c, x) in c_g.iter_mut().zip(a.position_m) {
                *c += x / n;
            }
        }
        let (mut p, mut m) = ([0.0; 3], [0.0; 3]);
        for a in &agents {
            let v = a.velocity_mps;
            let h = v.map(|x| x / (norm(v) + HEADING_EPS_MPS));
            let r = [0, 1, 2].map(|k| a.position_m[k] - c_g[k]);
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
        let reference = [norm(p) / n, norm(m) / n];
        for k in 0..2 {
            assert!(
                (scalar[k] - reference[k]).abs() < 1e-12,
                "{scalar:?} {reference:?}"
            );
        }
    }
}
