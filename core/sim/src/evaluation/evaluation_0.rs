//! `evaluation_0` (§3.1–3.2): Vásárhelyi-style order and safety metrics per upper step, and the
//! fitness over a run.

use coflyers_abi::observation::AgentObservation;

use super::pairs::PairScratch;
use super::params::Evaluation0Params;
use crate::map::Map;

/// Scale of the random velocity nudge that avoids 0/0 for agents at rest, m/s.
const NUDGE_MPS: f64 = 1e-20;

/// The per-step metric with its preallocated scratch.
#[derive(Clone, Debug)]
pub struct Evaluation0 {
    params: Evaluation0Params,
    pairs: PairScratch,
}

impl Evaluation0 {
    /// Names of the per-step values, in output order.
    pub const NAMES: [&'static str; 5] = ["phi_corr", "phi_vel", "phi_coll", "phi_wall", "phi_mnd"];
    /// Names of the [`Evaluation0::average`] outputs: the fitness, then the means.
    pub const AVERAGE_NAMES: [&'static str; 6] = [
        "fitness", "phi_corr", "phi_vel", "phi_coll", "phi_wall", "phi_mnd",
    ];

    /// A metric for swarms of up to `max_agents` agents without allocating (larger swarms
    /// allocate once on first use).
    pub fn new(params: &Evaluation0Params, max_agents: usize) -> Self {
        Self {
            params: params.clone(),
            pairs: PairScratch::with_capacity(max_agents),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &Evaluation0Params {
        &self.params
    }

    /// One step (§3.1) on the true observations: `out = [φ_corr, φ_vel, φ_coll, φ_wall, φ_MND]`.
    ///
    /// `nudges[i]` are agent i's two U[0,1) draws (the original's `rand(2, N)`, column-major:
    /// draws 2i and 2i + 1); the horizontal velocity becomes v + 1e-20·(u1, u2) before
    /// normalising, as in the original. Positions and velocities are
    /// horizontal except for φ_wall, which is the fraction of agents out of map or at 3-D distance
    /// < r_coll/2 from a face ([`Map::out_of_map`], [`Map::collides`]: with no map φ_wall = 1).
    /// φ_coll (fraction of pairs closer than r_coll) and φ_MND (r_coll / minimum pair distance)
    /// are 0 for one agent; everything is 0 for an empty swarm.
    ///
    /// # Panics
    /// If `nudges` is shorter than `agents`.
    pub fn evaluate(
        &mut self,
        agents: &[AgentObservation],
        map: &Map,
        nudges: &[[f64; 2]],
        out: &mut [f64; 5],
    ) {
        let n = agents.len();
        assert!(
            nudges.len() >= n,
            "evaluation_0: {} nudges for {n} agents",
            nudges.len()
        );
        if n == 0 {
            *out = [0.0; 5];
            return;
        }
        let r_coll = self.params.r_coll;
        let (phi_coll, phi_mnd) = if n > 1 {
            let horizontal = agents.iter().map(|a| [a.position_m[0], a.position_m[1]]);
            let (close, min_m) = self.pairs.stats(horizontal, r_coll);
            let pairs = (n as u64 * (n as u64 - 1) / 2) as f64;
            (close as f64 / pairs, r_coll / min_m)
        } else {
            (0.0, 0.0)
        };
        let (mut sum_x, mut sum_y, mut sum_speed) = (0.0, 0.0, 0.0);
        for (a, u) in agents.iter().zip(nudges) {
            let vx = a.velocity_mps[0] + NUDGE_MPS * u[0];
            let vy = a.velocity_mps[1] + NUDGE_MPS * u[1];
            let speed = (vx * vx + vy * vy).sqrt();
            sum_x += vx / speed;
            sum_y += vy / speed;
            sum_speed += speed;
        }
        let nf = n as f64;
        let (mx, my) = (sum_x / nf, sum_y / nf);
        let order_sq = mx * mx + my * my;
        let phi_corr = if n == 1 {
            order_sq
        } else {
            (nf * order_sq - 1.0) / (nf - 1.0)
        };
        let phi_vel = sum_speed / nf / self.params.v_flock;
        let r_wall = r_coll / 2.0;
        let walled = agents
            .iter()
            .filter(|a| map.out_of_map(a.position_m) || map.collides(a.position_m, r_wall))
            .count();
        let phi_wall = walled as f64 / nf;
        *out = [phi_corr, phi_vel, phi_coll, phi_wall, phi_mnd];
    }

    /// The fitness over a run (§3.2) from all per-step rows (the t = 0 row included):
    /// returns (F, the column means Φ in [`Evaluation0::NAMES`] order).
    ///
    /// F = 1 − H(Φ_vel)·Φ_vel · f3(Φ_coll) · f3(Φ_wall) · H(Φ_corr)·Φ_corr, with the Heaviside
    /// H(0) = ½ and f3(φ) = a_tol²/(φ + a_tol)²; lower is better, and F can be slightly negative
    /// since Φ_vel is not capped. With no rows the means and F are NaN.
    pub fn average(series_rows: &[[f64; 5]], params: &Evaluation0Params) -> (f64, [f64; 5]) {
        let mut means = [0.0; 5];
        for row in series_rows {
            for (m, v) in means.iter_mut().zip(row) {
                *m += v;
            }
        }
        let count = series_rows.len() as f64;
        for m in &mut means {
            *m /= count;
        }
        let [corr, vel, coll, wall, _] = means;
        let a = params.a_tol;
        let f3 = |phi: f64| a * a / ((phi + a) * (phi + a));
        let fitness = 1.0 - heaviside(vel) * vel * f3(coll) * f3(wall) * heaviside(corr) * corr;
        (fitness, means)
    }
}

/// The Heaviside step with H(0) = ½ (MATLAB's `heaviside`); NaN stays NaN.
fn heaviside(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        0.0
    } else if x == 0.0 {
        0.5
    } else {
        f64::NAN
    }
}
