//! A compact (μ/μ_w, λ)-CMA-ES with ask/tell control (Hansen, "The CMA Evolution Strategy: A
//! Tutorial", 2016, with its default constants).
//!
//! Why not the `cmaes` crate (0.2.2): its `CMAES::next` evaluates the objective itself, one
//! candidate after another, so a generation cannot be handed to rayon as a batch of
//! independent runs and reduced in index order; and its state (nalgebra matrices and an
//! internal RNG) cannot be saved, so a checkpoint could not be resumed bit for bit. This
//! implementation is deterministic for a seed (its own SplitMix64 stream, nalgebra's
//! sequential symmetric eigen-solver), and a run is resumed by replaying the recorded fitness values through
//! [`Cmaes::ask`]/[`Cmaes::tell`], which restores the state exactly.

use super::eigen::symmetric_eigen;
use super::rng::SplitMix64;

/// CMA-ES state in `n` dimensions.
#[derive(Clone, Debug)]
pub struct Cmaes {
    n: usize,
    lambda: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    mean: Vec<f64>,
    sigma: f64,
    cov: Vec<f64>,
    /// Eigenvectors (columns) and square roots of the eigenvalues of `cov`.
    basis: Vec<f64>,
    scales: Vec<f64>,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    generation: usize,
    rng: SplitMix64,
    /// The steps `y = B D z` of the last `ask`, one per candidate.
    pending: Vec<Vec<f64>>,
}

/// The default population size, 4 + ⌊3 ln n⌋.
pub fn default_population(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

impl Cmaes {
    /// A search starting at `mean` with step size `sigma`, population `lambda` (≥ 2) and `seed`.
    pub fn new(mean: Vec<f64>, sigma: f64, lambda: usize, seed: u64) -> Self {
        let n = mean.len();
        let lambda = lambda.max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let nf = n as f64;
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let mut identity = vec![0.0; n * n];
        for i in 0..n {
            identity[i * n + i] = 1.0;
        }
        Self {
            n,
            lambda,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n: nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf)),
            mean,
            sigma,
            cov: identity.clone(),
            basis: identity,
            scales: vec![1.0; n],
            p_sigma: vec![0.0; n],
            p_c: vec![0.0; n],
            generation: 0,
            rng: SplitMix64::new(seed),
            pending: Vec::new(),
        }
    }

    /// Population size λ.
    pub fn lambda(&self) -> usize {
        self.lambda
    }

    /// Completed generations (calls of [`Cmaes::tell`]).
    pub fn generation(&self) -> usize {
        self.generation
    }

    /// The current mean (the search's estimate of the optimum).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The current step size σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Samples the next generation: λ candidates `m + σ B D z`, `z ~ N(0, I)`.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.n;
        self.pending = (0..self.lambda)
            .map(|_| {
                let z: Vec<f64> = (0..n)
                    .map(|k| self.scales[k] * self.rng.next_normal())
                    .collect();
                (0..n)
                    .map(|i| (0..n).map(|k| self.basis[i * n + k] * z[k]).sum())
                    .collect()
            })
            .collect();
        self.pending
            .iter()
            .map(|y| {
                y.iter()
                    .zip(&self.mean)
                    .map(|(y, m)| m + self.sigma * y)
                    .collect()
            })
            .collect()
    }

    /// Updates the state from the fitness of the last [`Cmaes::ask`]'s candidates, in their
    /// order (lower is better; NaN ranks last; ties keep the candidate order).
    ///
    /// # Panics
    /// If `fitness.len()` is not λ or no `ask` preceded.
    pub fn tell(&mut self, fitness: &[f64]) {
        assert_eq!(
            fitness.len(),
            self.pending.len(),
            "one fitness per candidate"
        );
        let n = self.n;
        let mut order: Vec<usize> = (0..fitness.len()).collect();
        order.sort_by(|&a, &b| rank_key(fitness[a]).total_cmp(&rank_key(fitness[b])));
        let ys = std::mem::take(&mut self.pending);
        let mut y_w = vec![0.0; n];
        for (w, &k) in self.weights.iter().zip(&order) {
            for (acc, y) in y_w.iter_mut().zip(&ys[k]) {
                *acc += w * y;
            }
        }
        for (m, y) in self.mean.iter_mut().zip(&y_w) {
            *m += self.sigma * y;
        }
        // C^{-1/2} y_w = B D^{-1} B^T y_w.
        let bt_y: Vec<f64> = (0..n)
            .map(|k| (0..n).map(|i| self.basis[i * n + k] * y_w[i]).sum::<f64>() / self.scales[k])
            .collect();
        let c_inv_half_y: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k| self.basis[i * n + k] * bt_y[k]).sum())
            .collect();
        let cs = (self.c_sigma * (2.0 - self.c_sigma) * self.mu_eff).sqrt();
        for (p, v) in self.p_sigma.iter_mut().zip(&c_inv_half_y) {
            *p = (1.0 - self.c_sigma) * *p + cs * v;
        }
        let ps_norm = self.p_sigma.iter().map(|p| p * p).sum::<f64>().sqrt();
        self.generation += 1;
        let decay = 1.0 - (1.0 - self.c_sigma).powi(2 * self.generation as i32);
        let h_sigma = ps_norm / decay.sqrt() < (1.4 + 2.0 / (n as f64 + 1.0)) * self.chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        let cc = (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt();
        for (p, y) in self.p_c.iter_mut().zip(&y_w) {
            *p = (1.0 - self.c_c) * *p + h * cc * y;
        }
        let old = (1.0 - self.c_1 - self.c_mu) + self.c_1 * (1.0 - h) * self.c_c * (2.0 - self.c_c);
        for i in 0..n {
            for j in 0..n {
                let rank_mu: f64 = self
                    .weights
                    .iter()
                    .zip(&order)
                    .map(|(w, &k)| w * ys[k][i] * ys[k][j])
                    .sum();
                self.cov[i * n + j] = old * self.cov[i * n + j]
                    + self.c_1 * self.p_c[i] * self.p_c[j]
                    + self.c_mu * rank_mu;
            }
        }
        self.sigma *= ((self.c_sigma / self.d_sigma) * (ps_norm / self.chi_n - 1.0)).exp();
        self.decompose();
    }

    /// Refreshes `basis` and `scales` from `cov` (symmetrised first).
    fn decompose(&mut self) {
        let n = self.n;
        for i in 0..n {
            for j in 0..i {
                let s = 0.5 * (self.cov[i * n + j] + self.cov[j * n + i]);
                self.cov[i * n + j] = s;
                self.cov[j * n + i] = s;
            }
        }
        let (values, vectors) = symmetric_eigen(&self.cov, n);
        self.scales = values.iter().map(|v| v.max(1e-300).sqrt()).collect();
        self.basis = vectors;
    }
}

/// NaN ranks after everything.
fn rank_key(f: f64) -> f64 {
    if f.is_nan() { f64::INFINITY } else { f }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn minimise(f: impl Fn(&[f64]) -> f64, x0: Vec<f64>, generations: usize) -> (Vec<f64>, f64) {
        let lambda = default_population(x0.len());
        let mut es = Cmaes::new(x0, 0.5, lambda, 42);
        let mut best = (Vec::new(), f64::INFINITY);
        for _ in 0..generations {
            let xs = es.ask();
            let fs: Vec<f64> = xs.iter().map(|x| f(x)).collect();
            for (x, &v) in xs.iter().zip(&fs) {
                if v < best.1 {
                    best = (x.clone(), v);
                }
            }
            es.tell(&fs);
        }
        best
    }

    #[test]
    fn sphere_reaches_the_optimum() {
        let (x, f) = minimise(
            |x| x.iter().map(|v| (v - 0.3) * (v - 0.3)).sum(),
            vec![2.0; 5],
            150,
        );
        assert!(f < 1e-12, "f = {f}, x = {x:?}");
    }

    #[test]
    fn rosenbrock_reaches_the_optimum() {
        let rosen = |x: &[f64]| {
            x.windows(2)
                .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
                .sum()
        };
        let (x, f) = minimise(rosen, vec![-1.0, 1.5, 0.5, -0.5], 800);
        assert!(f < 1e-10, "f = {f}");
        for v in x {
            assert!((v - 1.0).abs() < 1e-4, "{v}");
        }
    }

    #[test]
    fn same_seed_same_samples() {
        let mut a = Cmaes::new(vec![0.0; 3], 1.0, 6, 7);
        let mut b = Cmaes::new(vec![0.0; 3], 1.0, 6, 7);
        for g in 0..5 {
            let (xa, xb) = (a.ask(), b.ask());
            assert_eq!(xa, xb);
            let f: Vec<f64> = xa.iter().map(|x| x[0] * x[0] + g as f64).collect();
            a.tell(&f);
            b.tell(&f);
        }
        assert_eq!(a.mean(), b.mean());
    }
}
