//! The scenario's seeded random streams.
//!
//! Two kinds: a fast ChaCha8 stream (default), and MATLAB's default stream (mt19937ar seeded
//! 5489 for seed 0, doubles by `genrand_res53`) so that an imported CoFlyers scenario draws
//! exactly the numbers the original draws, in the same order. Normal draws come from a separate
//! stream in both kinds, as in GNU Octave (where the reference data was produced: `randn` does
//! not advance `rand`'s state), so velocity noise never shifts the uniform stream. The normal
//! stream does not reproduce MATLAB's ziggurat; with noise off that is irrelevant, otherwise
//! compare noisy runs statistically.

use coflyers_abi::RandomStream;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use rand_mt::Mt;

use crate::scenario::RngKind;

/// MATLAB's default seed (`rng('default')`).
pub const MATLAB_DEFAULT_SEED: u32 = 5489;

enum Uniform {
    Fast(Box<ChaCha8Rng>),
    Matlab(Box<Mt>),
}

/// A scenario's random streams: uniform (algorithm, evaluation, initial states) and normal
/// (noise).
pub struct SimRng {
    uniform: Uniform,
    normal: ChaCha8Rng,
    spare_normal: Option<f64>,
    uniform_draws: u64,
}

impl SimRng {
    /// Streams for `kind` and `seed` (for `Matlab`, seed 0 means MATLAB's 5489).
    pub fn new(kind: RngKind, seed: u64) -> Self {
        let uniform = match kind {
            RngKind::Fast => Uniform::Fast(Box::new(ChaCha8Rng::seed_from_u64(seed))),
            RngKind::Matlab => {
                let s = if seed == 0 {
                    MATLAB_DEFAULT_SEED
                } else {
                    seed as u32
                };
                Uniform::Matlab(Box::new(Mt::new(s)))
            }
        };
        let mut normal = ChaCha8Rng::seed_from_u64(seed);
        normal.set_stream(1);
        Self {
            uniform,
            normal,
            spare_normal: None,
            uniform_draws: 0,
        }
    }

    /// Uniform draw in [0, 1) (53-bit resolution).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        self.uniform_draws += 1;
        match &mut self.uniform {
            Uniform::Fast(r) => (r.next_u64() >> 11) as f64 * (1.0 / 9007199254740992.0),
            Uniform::Matlab(mt) => {
                // genrand_res53
                let a = (mt.next_u32() >> 5) as f64;
                let b = (mt.next_u32() >> 6) as f64;
                (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)
            }
        }
    }

    /// Standard normal draw (Box–Muller on the separate normal stream).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let u1 = ((self.normal.next_u64() >> 11) as f64 + 1.0) * (1.0 / 9007199254740993.0);
        let u2 = (self.normal.next_u64() >> 11) as f64 * (1.0 / 9007199254740992.0);
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some(r * s);
        r * c
    }

    /// Number of uniform draws so far (the reference metadata counts MATLAB's `rand` draws).
    pub fn uniform_draws(&self) -> u64 {
        self.uniform_draws
    }
}

impl RandomStream for SimRng {
    fn uniform(&mut self) -> f64 {
        SimRng::uniform(self)
    }

    fn normal(&mut self) -> f64 {
        SimRng::normal(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matlab_stream_starts_like_matlab() {
        // MATLAB: rng('default'); rand(1,3) → 0.8147 0.9058 0.1270 (documented first draws).
        let mut r = SimRng::new(RngKind::Matlab, 0);
        let v: Vec<f64> = (0..3).map(|_| r.uniform()).collect();
        assert_eq!(v[0], 0.8147236863931789);
        assert_eq!(v[1], 0.9057919370756192);
        assert!((v[2] - 0.1270).abs() < 1e-4);
        assert_eq!(r.uniform_draws(), 3);
    }

    #[test]
    fn normals_do_not_shift_uniforms() {
        let mut a = SimRng::new(RngKind::Fast, 9);
        let mut b = SimRng::new(RngKind::Fast, 9);
        for _ in 0..7 {
            b.normal();
        }
        assert_eq!(a.uniform().to_bits(), b.uniform().to_bits());
    }

    #[test]
    fn normal_moments() {
        let mut r = SimRng::new(RngKind::Fast, 3);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = r.normal();
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
            "mean {mean} var {var}"
        );
    }

    #[test]
    fn seeds_differ_and_repeat() {
        let draw = |seed| {
            let mut r = SimRng::new(RngKind::Fast, seed);
            (0..4).map(|_| r.uniform().to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(draw(1), draw(1));
        assert_ne!(draw(1), draw(2));
    }
}
