//! The desired direction of one agent from its zones (spec §2.3 steps 1–5).
//!
//! [`direction`] is the definition, one agent at a time, neighbours in index order. [`Blocks`]
//! gives bit-identical results faster, because of two choices made in the definition:
//!
//! * **Exact sums.** Every summand (a unit offset r̂ or a heading V̂, each component within
//!   [−1.01, 1.01]) is rounded to an integer multiple m·δ of a quantum δ = 2^(e−52), 2^e ≥ n
//!   (see [`Quantum`]), and the sums are sums of the integers m (i64), converted to f64 once at
//!   the end. They are exact, hence independent of their order (and the multiples of δ below
//!   2^53·δ are exact f64 values). The rounding costs ≤ δ/2 per term, 1.4e-14 for n = 100;
//!   an f64 sum in index order has rounding errors of the same size.
//! * **Symmetric pair quantities.** For the pair (i, j), r_ji = −r_ij and d²_ji = d²_ij
//!   exactly, so r̂_ji = −r̂_ij, m(r̂_ji) = −m(r̂_ij) (rounding to nearest is odd-symmetric)
//!   and r̂_ji·V̂_j = −(r̂_ij·V̂_j) exactly. [`Blocks`] therefore evaluates each unordered pair
//!   once and adds its terms to both agents.
//!
//! The geometry avoids f64 sqrt and division: zones compare d² with r², 1/d comes from
//! [`rsqrt_mid`] (an f32 estimate refined by two f64 Newton steps, IEEE operations only), and
//! the field of view is the division-free form (r·V̂_i)/d > cos(alpha)·|V̂_i| of the spec's
//! arccos(r·V̂_i / (d·|V̂_i|)) < alpha. Against the spec's `d < r` and arccos tests these
//! differ only for pairs within a rounding error of a zone boundary or of the field-of-view
//! cone (a rounding-level change), and pairs closer than 1e-15 m count as coincident (unseen,
//! as the spec's 0/0 makes them at distance 0).
//!
//! [`Blocks`] runs one row per agent i over its partners j > i, vectorised over j by the
//! compiler (compiled for AVX-512 and AVX2 as well, picked at run time): i's terms are
//! reductions in registers, j's terms go to per-agent arrays.

use coflyers_abi::AgentObservation;
use coflyers_fastmath::{RSQRT_MID_MAX, RSQRT_MID_MIN, Simd, multiversion, rsqrt_mid};
use coflyers_neighbours::Space;

use crate::params::Params;
use crate::vec3::{V3, add, norm, scale, unit_or_zero};

/// Row lengths are padded to multiples of this (eight f64 fill an AVX-512 register).
const LANES: usize = 8;

/// Agent arrays hold a multiple of [`LANES`] entries, so rows starting at a multiple of
/// [`LANES`] are whole vectors (no scalar remainder).
fn padded_len(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// Pairs with d² below this (d < 1e-15 m) are coincident: not seen. With d < r_a ≤ 3e4 m
/// (the parameters' ranges) this keeps d² in the domain of [`rsqrt_mid`].
const D2_MIN_M2: f64 = 1e-30;
const _: () = assert!(D2_MIN_M2 >= RSQRT_MID_MIN && 3e4 * 3e4 <= RSQRT_MID_MAX);

/// Fixed-point rounding to multiples of δ = 2^(e−52), 2^e ≥ max(n, 4). With s = 1.5·2^e and
/// |x| ≤ 1.01, x + s lies in [2^e, 2^(e+1)), where consecutive f64 are δ apart and s is an
/// even multiple of δ: the addition rounds x to m·δ (nearest, ties to even, so m(−x) =
/// −m(x)), and the bit pattern of x + s minus that of s is m (same exponent). A sum of at most
/// n − 1 terms stays below 2^(e+1) = 2^53·δ in magnitude, so converting it back is exact.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Quantum {
    shift: f64,
    delta: f64,
}

impl Quantum {
    /// The quantum for sums of at most `n − 1` terms.
    pub(crate) fn for_agents(n: usize) -> Self {
        let pow2 = n.max(4).next_power_of_two() as f64;
        Self {
            shift: 1.5 * pow2,
            delta: pow2 * f64::EPSILON,
        }
    }

    /// m with `x` ≈ m·δ (for |x| ≤ 1.01; other inputs give some integer, never a panic).
    #[inline(always)]
    pub(crate) fn fixed(self, x: f64) -> i64 {
        ((x + self.shift).to_bits() as i64).wrapping_sub(self.shift.to_bits() as i64)
    }

    /// Componentwise [`Self::fixed`].
    #[inline(always)]
    fn fixed3(self, v: V3) -> [i64; 3] {
        [self.fixed(v[0]), self.fixed(v[1]), self.fixed(v[2])]
    }

    /// The value m·δ of a sum of fixed-point terms (exact for |m| ≤ 2^53).
    #[inline(always)]
    pub(crate) fn value(self, m: i64) -> f64 {
        m as f64 * self.delta
    }

    /// Componentwise [`Self::value`].
    fn value3(self, m: [i64; 3]) -> V3 {
        [self.value(m[0]), self.value(m[1]), self.value(m[2])]
    }
}

/// Componentwise sum of fixed-point 3-vectors.
#[inline(always)]
fn add_fixed(a: [i64; 3], b: [i64; 3]) -> [i64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Per-step constants shared by the definition and the kernels.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Consts {
    r_r2: f64,
    r_o2: f64,
    r_a2: f64,
    cos_alpha: f64,
    quantum: Quantum,
}

impl Consts {
    /// The constants for `n` agents.
    pub(crate) fn new(p: &Params, n: usize) -> Self {
        Self {
            r_r2: p.r_r * p.r_r,
            r_o2: p.r_o * p.r_o,
            r_a2: p.r_a * p.r_a,
            cos_alpha: p.alpha.cos(),
            quantum: Quantum::for_agents(n),
        }
    }

    /// The field-of-view threshold of an agent with heading `h`: cos(alpha)·|h|.
    #[inline(always)]
    fn fov(&self, h: V3) -> f64 {
        self.cos_alpha * norm(h)
    }

    /// A pair at squared distance `d2` can be a zone neighbour (not coincident, d < r_a).
    /// (`&` rather than `&&` here and in the kernel: both sides are cheap, and branch-free
    /// code vectorises.)
    #[inline(always)]
    fn in_range(&self, d2: f64) -> bool {
        (d2 >= D2_MIN_M2) & (d2 < self.r_a2)
    }
}

/// The zone a neighbour at squared distance `d2` (in range) falls in.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Zone {
    Repulsion,
    Orientation,
    Attraction,
}

#[inline(always)]
fn zone(k: &Consts, d2: f64) -> Zone {
    if d2 < k.r_r2 {
        Zone::Repulsion
    } else if d2 < k.r_o2 {
        Zone::Orientation
    } else {
        Zone::Attraction
    }
}

/// d², 1/d and the unit offset r̂ = r·(1/d) of the offset `r` (1/d by [`rsqrt_mid`], valid
/// when [`Consts::in_range`] holds).
#[inline(always)]
fn unit_offset(r: V3) -> (f64, f64, V3) {
    let d2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let inv = rsqrt_mid(d2);
    (d2, inv, [r[0] * inv, r[1] * inv, r[2] * inv])
}

/// The field-of-view cosine times |h|: (r·h)·(1/d). Computed from r rather than r̂ so that
/// the dot product runs in parallel with 1/d (a shorter dependency chain in the kernel).
#[inline(always)]
fn view(r: V3, inv: f64, h: V3) -> f64 {
    (r[0] * h[0] + r[1] * h[1] + r[2] * h[2]) * inv
}

/// The zone sums of one agent.
#[derive(Clone, Copy, Default)]
struct Sums {
    d_r: V3,
    d_o: V3,
    d_a: V3,
    n_r: bool,
    n_o: bool,
    n_a: bool,
}

/// The zone of `j` as seen by agent `i` with the unit offset to `j`, or `None` if `j` is out of
/// range, coincident or outside the field of view.
#[inline(always)]
fn neighbour(
    k: &Consts,
    space: &Space,
    agents: &[AgentObservation],
    i: usize,
    j: usize,
    h_i: V3,
    fov_i: f64,
) -> Option<(Zone, V3)> {
    let r = space.offset(agents[i].position_m, agents[j].position_m);
    let (d2, inv, u) = unit_offset(r);
    if !k.in_range(d2) {
        return None;
    }
    let seen = view(r, inv, h_i) > fov_i;
    seen.then(|| (zone(k, d2), u))
}

/// Desired direction of agent `i` before noise. `headings[j]` = V̂_j = v_j/(|v_j| + 1e-8).
///
/// Zones need visibility ((r·V̂_i)·(1/d) > cos(alpha)·|V̂_i|): repulsion `d² < r_r²`, orientation
/// `r_r² ≤ d² < r_o²`, attraction `r_o² ≤ d² < r_a²`; the agent is in none of them. The sums
/// d_r = −Σ r̂, d_o = Σ V̂_j, d_a = Σ r̂ are exact sums of the terms rounded to multiples of δ
/// (see the module doc). Repulsion wins; otherwise orientation, attraction or their mean; no
/// neighbour keeps V̂_i. With `compat_original` the sums are used raw (as the original);
/// otherwise the orientation sum includes V̂_i (as in the paper), d_o and d_a are normalised
/// before averaging, and the result is a unit vector.
pub(crate) fn direction(
    p: &Params,
    space: &Space,
    agents: &[AgentObservation],
    headings: &[V3],
    i: usize,
) -> V3 {
    let k = Consts::new(p, agents.len());
    let q = k.quantum;
    let h_i = headings[i];
    let fov_i = k.fov(h_i);
    let (mut d_r, mut d_o, mut d_a) = ([0i64; 3], [0i64; 3], [0i64; 3]);
    let (mut n_r, mut n_o, mut n_a) = (false, false, false);
    for j in (0..agents.len()).filter(|&j| j != i) {
        match neighbour(&k, space, agents, i, j, h_i, fov_i) {
            Some((Zone::Repulsion, u)) => {
                d_r = add_fixed(d_r, q.fixed3(scale(u, -1.0)));
                n_r = true;
            }
            Some((Zone::Orientation, _)) => {
                d_o = add_fixed(d_o, q.fixed3(headings[j]));
                n_o = true;
            }
            Some((Zone::Attraction, u)) => {
                d_a = add_fixed(d_a, q.fixed3(u));
                n_a = true;
            }
            None => {}
        }
    }
    let s = Sums {
        d_r: q.value3(d_r),
        d_o: q.value3(d_o),
        d_a: q.value3(d_a),
        n_r,
        n_o,
        n_a,
    };
    finish(p.compat_original, &s, h_i)
}

/// The direction from the zone sums (spec §2.3 steps 4–5). Written without branches (every
/// candidate is computed, then selected), so that a loop over agents vectorises and gives the
/// bits of the one-agent call.
#[inline(always)]
fn finish(compat: bool, s: &Sums, h_i: V3) -> V3 {
    if compat {
        let mean = scale(add(s.d_o, s.d_a), 0.5);
        return pick(s, s.d_o, s.d_a, mean, h_i);
    }
    let o = add(s.d_o, h_i);
    let mean = scale(add(unit_or_zero(o), unit_or_zero(s.d_a)), 0.5);
    let d = pick(s, o, s.d_a, mean, h_i);
    // d/|d|, or the own heading's direction when d = 0.
    let len = norm(d);
    let unit = scale(d, 1.0 / len);
    let own = unit_or_zero(h_i);
    let sel = |c: usize| if len > 0.0 { unit[c] } else { own[c] };
    [sel(0), sel(1), sel(2)]
}

/// The candidate the zones choose: d_r if any repulsion neighbour, else `mean` if both
/// orientation and attraction, else `o` or `a` for one of them, else `none`.
#[inline(always)]
fn pick(s: &Sums, o: V3, a: V3, mean: V3, none: V3) -> V3 {
    let sel = |c: usize| {
        if s.n_r {
            s.d_r[c]
        } else if s.n_o & s.n_a {
            mean[c]
        } else if s.n_o {
            o[c]
        } else if s.n_a {
            a[c]
        } else {
            none[c]
        }
    };
    [sel(0), sel(1), sel(2)]
}

/// Flag bits of the kernels: a neighbour seen in the zone of repulsion, orientation,
/// attraction.
const SEEN_R: u64 = 1;
const SEEN_O: u64 = 2;
const SEEN_A: u64 = 4;

/// The SEEN_* bits of a pair seen in the zone of repulsion, orientation or attraction.
#[inline(always)]
fn flag_bits(rep: bool, ori: bool, att: bool) -> u64 {
    ((rep as u64) * SEEN_R) | ((ori as u64) * SEEN_O) | ((att as u64) * SEEN_A)
}

/// Number of fixed-point sums per agent: d_r, d_o, d_a (x, y, z each).
const SUMS: usize = 9;

/// Fixed-point sums of one agent (d_r x, y, z, d_o x, y, z, d_a x, y, z), then the SEEN_*
/// flags.
type RowSums = ([i64; SUMS], u64);

/// The per-agent arrays the kernel reads (structure of arrays).
struct Soa<'a> {
    px: &'a [f64],
    py: &'a [f64],
    pz: &'a [f64],
    hx: &'a [f64],
    hy: &'a [f64],
    hz: &'a [f64],
    fov_neg: &'a [f64],
    /// Fixed-point headings m(V̂).
    qx: &'a [i64],
    qy: &'a [i64],
    qz: &'a [i64],
}

/// The per-agent sums the kernel adds the mirrored terms to (j's terms from partners i < j).
struct Mirrored<'a> {
    sums: [&'a mut [i64]; SUMS],
    flags: &'a mut [u64],
}

/// Structure-of-arrays copies and per-step accumulators for the pair kernel, sized at create.
pub(crate) struct Blocks {
    /// Positions (z = 0 when planar), headings V̂, negated thresholds −cos(alpha)·|V̂|,
    /// fixed-point headings.
    px: Vec<f64>,
    py: Vec<f64>,
    pz: Vec<f64>,
    hx: Vec<f64>,
    hy: Vec<f64>,
    hz: Vec<f64>,
    fov_neg: Vec<f64>,
    qx: Vec<i64>,
    qy: Vec<i64>,
    qz: Vec<i64>,
    /// Per agent: fixed-point d_r, d_o and d_a (x, y, z each) from the partners evaluated so
    /// far, and the SEEN_* flags.
    sums: [Vec<i64>; SUMS],
    flags: Vec<u64>,
    /// The directions x, y, z.
    out: [Vec<f64>; 3],
    /// The kernel copy for this CPU (detected once): AVX-512 F + DQ (eight lanes in one
    /// register; DQ converts the i64 sums to f64 in vectors), AVX2 or scalar.
    simd: Simd,
}

impl Blocks {
    /// Buffers for up to `n` agents (padded, see [`padded_len`]).
    pub(crate) fn with_capacity(n: usize) -> Self {
        let n = padded_len(n);
        Self {
            px: vec![0.0; n],
            py: vec![0.0; n],
            pz: vec![0.0; n],
            hx: vec![0.0; n],
            hy: vec![0.0; n],
            hz: vec![0.0; n],
            fov_neg: vec![0.0; n],
            qx: vec![0; n],
            qy: vec![0; n],
            qz: vec![0; n],
            sums: std::array::from_fn(|_| vec![0; n]),
            flags: vec![0; n],
            out: std::array::from_fn(|_| vec![0.0; n]),
            simd: Simd::detect(),
        }
    }

    /// Writes [`direction`] of every agent into `out` (length ≥ agents), bit for bit.
    /// `space` is [`Space::PLANAR`] or [`Space::SPATIAL`] (a periodic space uses the
    /// definition).
    pub(crate) fn directions(
        &mut self,
        p: &Params,
        space: &Space,
        agents: &[AgentObservation],
        headings: &[V3],
        out: &mut [V3],
    ) {
        let n = agents.len();
        if space.is_periodic() || padded_len(n) > self.px.len() {
            for (i, o) in out.iter_mut().enumerate().take(n) {
                *o = direction(p, space, agents, headings, i);
            }
            return;
        }
        let k = Consts::new(p, n);
        let padded = self.load(&k, space, agents, headings);
        self.evaluate(&k, p.compat_original, n, padded);
        for (i, o) in out.iter_mut().enumerate().take(n) {
            *o = [self.out[0][i], self.out[1][i], self.out[2][i]];
        }
    }

    /// Fills the structure-of-arrays copies (padding agents up to [`padded_len`] at NaN
    /// positions, never in range) and clears the accumulators; returns the padded count.
    fn load(
        &mut self,
        k: &Consts,
        space: &Space,
        agents: &[AgentObservation],
        headings: &[V3],
    ) -> usize {
        let planar = space.dims() == 2;
        let padded = padded_len(agents.len());
        for j in 0..padded {
            let (c, h) = match agents.get(j).zip(headings.get(j)) {
                // A planar offset has z = 0: 0 − 0 gives the same +0.0.
                Some((a, &h)) if planar => ([a.position_m[0], a.position_m[1], 0.0], h),
                Some((a, &h)) => (a.position_m, h),
                None => ([f64::NAN; 3], [0.0; 3]),
            };
            (self.px[j], self.py[j], self.pz[j]) = (c[0], c[1], c[2]);
            (self.hx[j], self.hy[j], self.hz[j]) = (h[0], h[1], h[2]);
            let q = k.quantum.fixed3(h);
            (self.qx[j], self.qy[j], self.qz[j]) = (q[0], q[1], q[2]);
            // Negated: the kernel tests j's view as view(r_ij) < −fov_j (see `row_lanes`).
            self.fov_neg[j] = -k.fov(h);
        }
        for s in &mut self.sums {
            s[..padded].fill(0);
        }
        self.flags[..padded].fill(0);
        padded
    }

    /// Every unordered pair of the `n` agents once (rows over the `padded` arrays), then the
    /// directions into `out`, with the kernels compiled for the CPU's best instruction set.
    fn evaluate(&mut self, k: &Consts, compat: bool, n: usize, padded: usize) {
        let soa = Soa {
            px: &self.px[..padded],
            py: &self.py[..padded],
            pz: &self.pz[..padded],
            hx: &self.hx[..padded],
            hy: &self.hy[..padded],
            hz: &self.hz[..padded],
            fov_neg: &self.fov_neg[..padded],
            qx: &self.qx[..padded],
            qy: &self.qy[..padded],
            qz: &self.qz[..padded],
        };
        let mut mir = Mirrored {
            sums: self.sums.each_mut().map(|s| &mut s[..padded]),
            flags: &mut self.flags[..padded],
        };
        let [ox, oy, oz] = &mut self.out;
        let out = [&mut ox[..n], &mut oy[..n], &mut oz[..n]];
        kernels_simd(self.simd, k, compat, n, &soa, &mut mir, out)
    }
}

multiversion! {
    /// [`kernels`] through the copy compiled for `simd`.
    fn kernels_simd(
        k: &Consts,
        compat: bool,
        n: usize,
        soa: &Soa<'_>,
        mir: &mut Mirrored<'_>,
        out: [&mut [f64]; 3],
    ) => kernels
}

/// The pair kernel, then [`finish`] for every agent.
#[inline(always)]
fn kernels(
    k: &Consts,
    compat: bool,
    n: usize,
    soa: &Soa<'_>,
    mir: &mut Mirrored<'_>,
    [ox, oy, oz]: [&mut [f64]; 3],
) {
    pairs_rows(k, n, soa, mir);
    if compat {
        finish_rows(k, true, soa, mir, ox, oy, oz);
    } else {
        finish_rows(k, false, soa, mir, ox, oy, oz);
    }
}

/// [`finish`] for the agents 0..out.len() from their fixed-point sums and flags (one loop with
/// the mode fixed, which the compiler vectorises over agents).
#[inline(always)]
fn finish_rows(
    k: &Consts,
    compat: bool,
    soa: &Soa<'_>,
    mir: &Mirrored<'_>,
    ox: &mut [f64],
    oy: &mut [f64],
    oz: &mut [f64],
) {
    let q = k.quantum;
    let n = ox.len();
    let (oy, oz) = (&mut oy[..n], &mut oz[..n]);
    let [s0, s1, s2, s3, s4, s5, s6, s7, s8] = &mir.sums;
    let (s0, s1, s2) = (&s0[..n], &s1[..n], &s2[..n]);
    let (s3, s4, s5) = (&s3[..n], &s4[..n], &s5[..n]);
    let (s6, s7, s8) = (&s6[..n], &s7[..n], &s8[..n]);
    let (hx, hy, hz, flags) = (&soa.hx[..n], &soa.hy[..n], &soa.hz[..n], &mir.flags[..n]);
    for i in 0..n {
        let s = Sums {
            d_r: [q.value(s0[i]), q.value(s1[i]), q.value(s2[i])],
            d_o: [q.value(s3[i]), q.value(s4[i]), q.value(s5[i])],
            d_a: [q.value(s6[i]), q.value(s7[i]), q.value(s8[i])],
            n_r: flags[i] & SEEN_R != 0,
            n_o: flags[i] & SEEN_O != 0,
            n_a: flags[i] & SEEN_A != 0,
        };
        let d = finish(compat, &s, [hx[i], hy[i], hz[i]]);
        (ox[i], oy[i], oz[i]) = (d[0], d[1], d[2]);
    }
}

/// Each of the `n` agents i against its partners j > i: i's terms summed in a row, j's
/// mirrored terms added to j's sums (which already hold i's own row when the row of j comes).
#[inline(always)]
fn pairs_rows(k: &Consts, n: usize, soa: &Soa<'_>, mir: &mut Mirrored<'_>) {
    for i in 0..n {
        let (own, flags) = row(k, soa, mir, i);
        for (c, &m) in own.iter().enumerate() {
            mir.sums[c][i] += m;
        }
        mir.flags[i] |= flags;
    }
}

/// Agent i against every partner j > i, one j per vector lane (see [`row_lanes`]).
#[inline(always)]
fn row(k: &Consts, soa: &Soa<'_>, mir: &mut Mirrored<'_>, i: usize) -> RowSums {
    // The row runs from the multiple of LANES at or below i + 1 to the padded end, so its
    // length is a multiple of LANES (see `padded_len`); lanes j ≤ i are masked out.
    let start = (i + 1) / LANES * LANES;
    let r = start..soa.px.len();
    let [m0, m1, m2, m3, m4, m5, m6, m7, m8] = &mut mir.sums;
    row_lanes(
        k,
        soa,
        i,
        start,
        &mut m0[r.clone()],
        &mut m1[r.clone()],
        &mut m2[r.clone()],
        &mut m3[r.clone()],
        &mut m4[r.clone()],
        &mut m5[r.clone()],
        &mut m6[r.clone()],
        &mut m7[r.clone()],
        &mut m8[r.clone()],
        &mut mir.flags[r],
    )
}

/// The row of agent i over partners j = start + t, with the mirrored d_r, d_o, d_a sums and
/// flags of those partners (the compiler vectorises the loop over t: the mutable slices are
/// separate reference arguments, so it knows they alias nothing else and needs no run-time
/// overlap checks; integer sums and flags are
/// reductions it may reorder; the f64 operations are those of [`neighbour`], and no fused
/// multiply-add is formed, whatever the target features).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row_lanes(
    k: &Consts,
    soa: &Soa<'_>,
    i: usize,
    start: usize,
    mr0: &mut [i64],
    mr1: &mut [i64],
    mr2: &mut [i64],
    mo0: &mut [i64],
    mo1: &mut [i64],
    mo2: &mut [i64],
    ma0: &mut [i64],
    ma1: &mut [i64],
    ma2: &mut [i64],
    mf: &mut [u64],
) -> RowSums {
    let (cx, cy, cz) = (soa.px[i], soa.py[i], soa.pz[i]);
    let (hx, hy, hz) = (soa.hx[i], soa.hy[i], soa.hz[i]);
    let fov_i = -soa.fov_neg[i];
    let (qix, qiy, qiz) = (soa.qx[i], soa.qy[i], soa.qz[i]);
    let q = k.quantum;
    // Slices of one length, so the loop has no bounds checks.
    let len = mf.len();
    let r = start..start + len;
    let (px, py, pz) = (&soa.px[r.clone()], &soa.py[r.clone()], &soa.pz[r.clone()]);
    let (gx, gy, gz) = (&soa.hx[r.clone()], &soa.hy[r.clone()], &soa.hz[r.clone()]);
    let fov_neg = &soa.fov_neg[r.clone()];
    let (qx, qy, qz) = (&soa.qx[r.clone()], &soa.qy[r.clone()], &soa.qz[r]);
    let (mr0, mr1, mr2) = (&mut mr0[..len], &mut mr1[..len], &mut mr2[..len]);
    let (mo0, mo1, mo2) = (&mut mo0[..len], &mut mo1[..len], &mut mo2[..len]);
    let (ma0, ma1, ma2) = (&mut ma0[..len], &mut ma1[..len], &mut ma2[..len]);
    let mut own = [0i64; SUMS];
    let mut own_flags = 0u64;
    for t in 0..len {
        let rx = px[t] - cx;
        let ry = py[t] - cy;
        let rz = pz[t] - cz;
        let r = [rx, ry, rz];
        let (d2, inv, u) = unit_offset(r);
        let valid = (start + t > i) & k.in_range(d2);
        // i sees j; j sees i along r̂_ji = −r̂_ij: r̂_ji·V̂_j = −(r̂_ij·V̂_j) exactly.
        let seen_i = valid & (view(r, inv, [hx, hy, hz]) > fov_i);
        // j's view along r_ji = −r_ij is −view(r_ij) exactly (negation is exact), and
        // −x > fov_j ⇔ x < −fov_j.
        let seen_j = valid & (view(r, inv, [gx[t], gy[t], gz[t]]) < fov_neg[t]);
        let rep = d2 < k.r_r2;
        let ori = !rep & (d2 < k.r_o2);
        let att = !rep & !ori;
        // m(r̂_ij); i adds −m for repulsion and +m for attraction, j the opposite.
        let qu = q.fixed3(u);
        let (ri, oi, ai) = (seen_i & rep, seen_i & ori, seen_i & att);
        let (rj, oj, aj) = (seen_j & rep, seen_j & ori, seen_j & att);
        own[0] -= if ri { qu[0] } else { 0 };
        own[1] -= if ri { qu[1] } else { 0 };
        own[2] -= if ri { qu[2] } else { 0 };
        own[3] += if oi { qx[t] } else { 0 };
        own[4] += if oi { qy[t] } else { 0 };
        own[5] += if oi { qz[t] } else { 0 };
        own[6] += if ai { qu[0] } else { 0 };
        own[7] += if ai { qu[1] } else { 0 };
        own[8] += if ai { qu[2] } else { 0 };
        mr0[t] += if rj { qu[0] } else { 0 };
        mr1[t] += if rj { qu[1] } else { 0 };
        mr2[t] += if rj { qu[2] } else { 0 };
        mo0[t] += if oj { qix } else { 0 };
        mo1[t] += if oj { qiy } else { 0 };
        mo2[t] += if oj { qiz } else { 0 };
        ma0[t] -= if aj { qu[0] } else { 0 };
        ma1[t] -= if aj { qu[1] } else { 0 };
        ma2[t] -= if aj { qu[2] } else { 0 };
        // The pair's zone bit (the zones exclude each other), kept where it is seen.
        let zone_bit = flag_bits(rep, ori, att);
        own_flags |= if seen_i { zone_bit } else { 0 };
        mf[t] |= if seen_j { zone_bit } else { 0 };
    }
    (own, own_flags)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Clustered agents with exact duplicates, a resting agent, and offsets along the heading
    /// at exactly the field-of-view angle (the boundary cases).
    fn swarm(n: usize, seed: u64, alpha: f64) -> (Vec<AgentObservation>, Vec<V3>) {
        let mut s = seed;
        let mut agents: Vec<AgentObservation> = (0..n)
            .map(|_| AgentObservation {
                position_m: [rng(&mut s) * 6.0, rng(&mut s) * 6.0, rng(&mut s) * 3.0],
                velocity_mps: [
                    rng(&mut s) * 2.0 - 1.0,
                    rng(&mut s) * 2.0 - 1.0,
                    rng(&mut s) - 0.5,
                ],
                ..Default::default()
            })
            .collect();
        agents[3].position_m = agents[2].position_m;
        agents[5].velocity_mps = [0.0; 3];
        agents[7].velocity_mps = [1.0, 0.0, 0.0];
        agents[8].position_m = [
            agents[7].position_m[0] + 2.0 * alpha.cos(),
            agents[7].position_m[1] + 2.0 * alpha.sin(),
            agents[7].position_m[2],
        ];
        let headings = agents
            .iter()
            .map(|a| scale(a.velocity_mps, 1.0 / (norm(a.velocity_mps) + 1e-8)))
            .collect();
        (agents, headings)
    }

    #[test]
    fn blocks_equal_the_definition_bit_for_bit() {
        for (k, (dro, alpha, dim, compat)) in [
            (3.0, 135.0f64.to_radians(), 3.0, 0.0),
            (0.5, 135.0f64.to_radians(), 3.0, 1.0),
            (1.0, 90.0f64.to_radians(), 2.0, 0.0),
            (2.0, 30.0f64.to_radians(), 2.0, 1.0),
            (2.0, std::f64::consts::PI, 3.0, 0.0),
            (2.0, 0.0, 3.0, 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            let p =
                Params::from_values(&[3.0, 1.0, dro, 4.0, alpha, 1.0, dim, 1.0, compat]).unwrap();
            let planar = p.dim == 2 && !p.compat_original;
            let space = if planar {
                Space::PLANAR
            } else {
                Space::SPATIAL
            };
            for n in [9, 16, 37, 100, 130] {
                let (agents, headings) = swarm(n, 11 + k as u64, alpha);
                let mut blocks = Blocks::with_capacity(n + 3);
                let mut out = vec![[0.0; 3]; n];
                // With every kernel copy the CPU has.
                for variant in Simd::available() {
                    blocks.simd = variant;
                    blocks.directions(&p, &space, &agents, &headings, &mut out);
                    for (i, o) in out.iter().enumerate() {
                        let want = direction(&p, &space, &agents, &headings, i);
                        assert_eq!(
                            o.map(f64::to_bits),
                            want.map(f64::to_bits),
                            "case {k} n {n} i {i} ({variant:?})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn fixed_point_terms_are_odd_symmetric_and_fine() {
        let q = Quantum::for_agents(100);
        // δ = 128·2^-52 = 2^-45: each term is within δ/2 of its value.
        assert_eq!(q.delta, 2f64.powi(-45));
        let mut s = 5u64;
        for _ in 0..10_000 {
            let x = rng(&mut s) * 2.02 - 1.01;
            let m = q.fixed(x);
            assert_eq!(q.fixed(-x), -m);
            assert!((q.value(m) - x).abs() <= q.delta / 2.0, "{x}");
        }
        // The sum of 99 extreme terms converts back exactly.
        let big = 99 * q.fixed(1.01);
        assert_eq!(q.value(big), 99.0 * q.value(q.fixed(1.01)));
    }
}
