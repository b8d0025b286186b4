//! MATLAB's default generator: the Mersenne Twister mt19937ar (Matsumoto & Nishimura), seeded
//! by `init_genrand`, with doubles by `genrand_res53`.
//!
//! Written here rather than taken from `rand_mt` so that whole blocks are cheap: a refill twists
//! all 624 state words in three straight-line segments (each word depends on words after it in
//! the old state or on words at least 227 places before it in the new one, so every segment is
//! a dependency-free loop the compiler vectorises) and tempers them into an output block;
//! [`Mt19937::fill_res53`] turns pairs of output words into doubles in one vector loop. The
//! numbers are those of the reference algorithm bit for bit (tested against `rand_mt`).

/// State words.
const N: usize = 624;
/// The twist's middle offset.
const M: usize = 397;
/// `N - M`: how far back a word of the second segment reads the new state.
const BACK: usize = N - M;
const MATRIX_A: u32 = 0x9908_b0df;
const UPPER_MASK: u32 = 0x8000_0000;
const LOWER_MASK: u32 = 0x7fff_ffff;

use coflyers_fastmath::{Simd, multiversion};

/// One mt19937 stream with its current block of tempered outputs.
#[derive(Clone)]
pub(crate) struct Mt19937 {
    /// The untempered state after the last refill (`mt[]` of the reference code).
    state: [u32; N],
    /// `temper(state[i])`: the outputs of the current block.
    out: [u32; N],
    /// Next unread output in `out` (`N`: the block is used up).
    idx: usize,
    /// The kernel copy the refill and fill use (detected once).
    simd: Simd,
}

impl Mt19937 {
    /// `init_genrand(seed)`; the first draw refills.
    pub(crate) fn new(seed: u32) -> Self {
        let mut state = [0u32; N];
        state[0] = seed;
        for i in 1..N {
            let prev = state[i - 1];
            state[i] = 1_812_433_253u32
                .wrapping_mul(prev ^ (prev >> 30))
                .wrapping_add(i as u32);
        }
        Self {
            state,
            out: [0; N],
            idx: N,
            simd: Simd::detect(),
        }
    }

    /// `genrand_int32`.
    #[inline]
    pub(crate) fn next_u32(&mut self) -> u32 {
        if self.idx >= N {
            self.refill();
        }
        let y = self.out[self.idx];
        self.idx += 1;
        y
    }

    /// `genrand_res53`: a double in [0, 1) from two words.
    #[inline]
    pub(crate) fn res53(&mut self) -> f64 {
        let a = self.next_u32();
        let b = self.next_u32();
        res53_of(a, b)
    }

    /// `out.len()` calls of [`Self::res53`], whole blocks at a time.
    pub(crate) fn fill_res53(&mut self, mut out: &mut [f64]) {
        while !out.is_empty() {
            if self.idx >= N {
                self.refill();
            }
            let pairs = (N - self.idx) / 2;
            if pairs == 0 {
                // One word left in the block: this double straddles the refill.
                out[0] = self.res53();
                out = &mut out[1..];
                continue;
            }
            let k = pairs.min(out.len());
            let (head, tail) = out.split_at_mut(k);
            res53_block_simd(self.simd, &self.out[self.idx..self.idx + 2 * k], head);
            self.idx += 2 * k;
            out = tail;
        }
    }

    /// Twists the state into the next one and tempers it into `out`.
    fn refill(&mut self) {
        refill_simd(self.simd, &mut self.state, &mut self.out);
        self.idx = 0;
    }
}

/// `genrand_res53` of the words `a`, `b`: (a>>5 · 2^26 + b>>6) / 2^53. Exact: both terms and
/// their sum are integers below 2^53, and the scaling by a power of two is exact.
#[inline(always)]
fn res53_of(a: u32, b: u32) -> f64 {
    // Below 2^27, so the signed conversion (one instruction on every x86_64) is exact.
    let a = (a >> 5) as i32 as f64;
    let b = (b >> 6) as i32 as f64;
    (a * 67_108_864.0 + b) * (1.0 / 9_007_199_254_740_992.0)
}

/// The twist of one word from the three words it depends on.
#[inline(always)]
fn twist_word(far: u32, cur: u32, next: u32) -> u32 {
    let y = (cur & UPPER_MASK) | (next & LOWER_MASK);
    // `0 - (next & 1)` is all ones for an odd word: MATRIX_A without a branch.
    far ^ (y >> 1) ^ (MATRIX_A & 0u32.wrapping_sub(next & 1))
}

/// The tempering of one output word.
#[inline(always)]
fn temper(mut y: u32) -> u32 {
    y ^= y >> 11;
    y ^= (y << 7) & 0x9d2c_5680;
    y ^= (y << 15) & 0xefc6_0000;
    y ^ (y >> 18)
}

/// The reference twist (all words in order, in place) computed out of place in three
/// segments: word i < N−M reads old words i, i+1, i+M; word N−M ≤ i < N−1 reads old words i,
/// i+1 and the new word i−(N−M); the last reads old word N−1 and new words 0 and M−1.
/// `state` becomes the new state and `out` its tempered outputs.
#[inline(always)]
fn refill_block(state: &mut [u32; N], out: &mut [u32; N]) {
    let old = &*state;
    let (seg1, rest) = out.split_at_mut(BACK);
    for (i, w) in seg1.iter_mut().enumerate() {
        *w = twist_word(old[i + M], old[i], old[i + 1]);
    }
    // Words BACK..2·BACK read seg1; words 2·BACK..N−1 read the first of those.
    let (seg2, seg3) = rest.split_at_mut(BACK);
    for (j, w) in seg2.iter_mut().enumerate() {
        let i = BACK + j;
        *w = twist_word(seg1[j], old[i], old[i + 1]);
    }
    let last = seg3.len() - 1;
    for (j, w) in seg3[..last].iter_mut().enumerate() {
        let i = 2 * BACK + j;
        *w = twist_word(seg2[j], old[i], old[i + 1]);
    }
    seg3[last] = twist_word(seg2[M - 1 - BACK], old[N - 1], seg1[0]);
    state.copy_from_slice(out);
    for w in out.iter_mut() {
        *w = temper(*w);
    }
}

/// [`res53_of`] of consecutive word pairs.
#[inline(always)]
fn res53_block(words: &[u32], out: &mut [f64]) {
    for (o, w) in out.iter_mut().zip(words.chunks_exact(2)) {
        *o = res53_of(w[0], w[1]);
    }
}

multiversion! {
    /// [`refill_block`] in the copy for `simd`.
    fn refill_simd(state: &mut [u32; N], out: &mut [u32; N]) => refill_block
}

multiversion! {
    /// [`res53_block`] in the copy for `simd`.
    fn res53_block_simd(words: &[u32], out: &mut [f64]) => res53_block
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_mt::Mt;

    #[test]
    fn words_match_rand_mt_over_several_refills() {
        for simd in Simd::available() {
            for seed in [5489u32, 0, 1, 0xdead_beef] {
                let mut ours = Mt19937 {
                    simd,
                    ..Mt19937::new(seed)
                };
                let mut theirs = Mt::new(seed);
                for k in 0..5 * N + 7 {
                    assert_eq!(
                        ours.next_u32(),
                        theirs.next_u32(),
                        "{simd:?} seed {seed} word {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn fills_match_single_draws_across_refills() {
        let reference = |mt: &mut Mt| {
            let a = (mt.next_u32() >> 5) as f64;
            let b = (mt.next_u32() >> 6) as f64;
            (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)
        };
        for simd in Simd::available() {
            let mut ours = Mt19937 {
                simd,
                ..Mt19937::new(5489)
            };
            let mut theirs = Mt::new(5489);
            // Mixed sizes: within a block, exactly to its end, across one and several refills,
            // and single draws in between; an odd word count shifts the pair parity.
            let mut buf = vec![0.0; 2000];
            for (round, len) in [3usize, 309, 1, 312, 0, 700, 5, 1999, 2, 313]
                .iter()
                .enumerate()
            {
                ours.fill_res53(&mut buf[..*len]);
                for (k, x) in buf[..*len].iter().enumerate() {
                    assert_eq!(
                        x.to_bits(),
                        reference(&mut theirs).to_bits(),
                        "{simd:?} {round} {k}"
                    );
                }
                assert_eq!(ours.res53().to_bits(), reference(&mut theirs).to_bits());
                if round == 4 {
                    assert_eq!(ours.next_u32(), theirs.next_u32());
                }
            }
        }
    }
}
