//! The scenario's seeded random streams.
//!
//! Two kinds: a fast ChaCha8 stream (default), and MATLAB's default stream (mt19937ar seeded
//! 5489 for seed 0, doubles by `genrand_res53`) so that an imported CoFlyers scenario draws
//! exactly the numbers the original draws, in the same order. Normal draws come from a separate
//! stream in both kinds, as in GNU Octave (where the reference data was produced: `randn` does
//! not advance `rand`'s state), so velocity noise never shifts the uniform stream. The normal
//! stream does not reproduce MATLAB's ziggurat; with noise off that is irrelevant, otherwise
//! compare noisy runs statistically.

//!
//! Plugins draw through [`RandomStream::fill_uniform`] / [`RandomStream::fill_normal`]: one
//! call per block of draws, the MATLAB stream producing whole generator blocks at a time.

mod mt19937;

use coflyers_abi::RandomStream;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use crate::scenario::RngKind;
use mt19937::Mt19937;

/// MATLAB's default seed (`rng('default')`).
pub const MATLAB_DEFAULT_SEED: u32 = 5489;

enum Uniform {
    Fast(Box<ChaCha8Rng>),
    Matlab(Box<Mt19937>),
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
                Uniform::Matlab(Box::new(Mt19937::new(s)))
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
            Uniform::Matlab(mt) => mt.res53(),
        }
    }

    /// `out.len()` uniform draws, the same numbers as that many [`Self::uniform`] calls.
    pub fn fill_uniform(&mut self, out: &mut [f64]) {
        self.uniform_draws += out.len() as u64;
        match &mut self.uniform {
            Uniform::Fast(r) => {
                for u in out.iter_mut() {
                    *u = (r.next_u64() >> 11) as f64 * (1.0 / 9007199254740992.0);
                }
            }
            Uniform::Matlab(mt) => mt.fill_res53(out),
        }
    }

    /// `out.len()` normal draws, the same numbers as that many [`Self::normal`] calls (the
    /// Box–Muller pairs, and a pair split across calls, exactly as the single draws).
    pub fn fill_normal(&mut self, out: &mut [f64]) {
        let rest = match (self.spare_normal, out.split_first_mut()) {
            (Some(z), Some((first, tail))) => {
                self.spare_normal = None;
                *first = z;
                tail
            }
            (_, _) => out,
        };
        let mut pairs = rest.chunks_exact_mut(2);
        for pair in &mut pairs {
            let (c, s) = self.box_muller();
            pair[0] = c;
            pair[1] = s;
        }
        if let [last] = pairs.into_remainder() {
            let (c, s) = self.box_muller();
            *last = c;
            self.spare_normal = Some(s);
        }
    }

    /// One Box–Muller pair (r·cos, r·sin) from two draws of the normal stream.
    #[inline]
    fn box_muller(&mut self) -> (f64, f64) {
        let u1 = ((self.normal.next_u64() >> 11) as f64 + 1.0) * (1.0 / 9007199254740993.0);
        let u2 = (self.normal.next_u64() >> 11) as f64 * (1.0 / 9007199254740992.0);
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        (r * c, r * s)
    }

    /// Standard normal draw (Box–Muller on the separate normal stream).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let (c, s) = self.box_muller();
        self.spare_normal = Some(s);
        c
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

    fn fill_uniform(&mut self, out: &mut [f64]) {
        SimRng::fill_uniform(self, out)
    }

    fn fill_normal(&mut self, out: &mut [f64]) {
        SimRng::fill_normal(self, out)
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

    /// Fills and single draws interleaved: the same numbers in the same order, the draw count
    /// kept, in both kinds (MATLAB: across several 312-double blocks; normals: odd lengths so
    /// the spare of a pair crosses calls).
    #[test]
    fn fills_equal_single_draws() {
        for kind in [RngKind::Matlab, RngKind::Fast] {
            let (mut a, mut b) = (SimRng::new(kind, 0), SimRng::new(kind, 0));
            let mut buf = vec![0.0; 1000];
            for len in [7usize, 1, 312, 0, 999, 2, 625] {
                a.fill_uniform(&mut buf[..len]);
                for x in &buf[..len] {
                    assert_eq!(x.to_bits(), b.uniform().to_bits(), "{kind:?} uniform");
                }
                assert_eq!(a.uniform().to_bits(), b.uniform().to_bits());
                a.fill_normal(&mut buf[..len]);
                for x in &buf[..len] {
                    assert_eq!(x.to_bits(), b.normal().to_bits(), "{kind:?} normal");
                }
                assert_eq!(a.normal().to_bits(), b.normal().to_bits());
                assert_eq!(a.uniform_draws(), b.uniform_draws());
            }
        }
    }

    /// The MATLAB stream is rand_mt's mt19937 with genrand_res53.
    #[test]
    fn matlab_stream_is_mt19937_res53() {
        let mut mt = rand_mt::Mt::new(MATLAB_DEFAULT_SEED);
        let mut r = SimRng::new(RngKind::Matlab, 0);
        let mut buf = vec![0.0; 1500];
        r.fill_uniform(&mut buf);
        for x in buf {
            let a = (mt.next_u32() >> 5) as f64;
            let b = (mt.next_u32() >> 6) as f64;
            assert_eq!(x, (a * 67108864.0 + b) * (1.0 / 9007199254740992.0));
        }
    }

    /// Prints the fill and single-call speeds (ns per double; no assertion on time):
    /// `cargo test --release -p coflyers-sim --lib fill_speed -- --ignored --nocapture`.
    #[test]
    #[ignore = "a measurement, not a test"]
    fn fill_speed() {
        let cpu_ns = || {
            let t = std::time::Instant::now();
            move || t.elapsed().as_nanos() as f64
        };
        let mut buf = vec![0.0; 300];
        let rounds = 20_000;
        for kind in [RngKind::Matlab, RngKind::Fast] {
            let mut r = SimRng::new(kind, 0);
            let mut lent = coflyers_abi::RandomSource::lend(&mut r);
            let elapsed = cpu_ns();
            for _ in 0..rounds {
                buf.iter_mut().for_each(|u| *u = lent.uniform());
            }
            let single = elapsed() / (rounds * buf.len()) as f64;
            let elapsed = cpu_ns();
            for _ in 0..rounds {
                lent.fill_uniform(&mut buf);
            }
            let fill = elapsed() / (rounds * buf.len()) as f64;
            let elapsed = cpu_ns();
            for _ in 0..rounds / 10 {
                lent.fill_normal(&mut buf);
            }
            let normal = elapsed() / (rounds / 10 * buf.len()) as f64;
            println!(
                "{kind:?}: uniform {single:.2} ns single (through the ABI), {fill:.2} ns filled; \
                 normal {normal:.2} ns filled"
            );
        }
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
