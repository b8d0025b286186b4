//! The commanded headings of all agents at once, from the neighbour sums and the noise draws:
//! plain element-wise IEEE arithmetic (div, sqrt, mul, add) and fastmath's `sin_cos`, compiled
//! for AVX-512 and AVX2 as well so the loop vectorises; every path gives the scalar bits.

use coflyers_fastmath::multiversion;

/// Per-agent inputs (by agent index) of [`headings`].
pub(crate) struct Inputs<'a> {
    /// Neighbour velocity sums, m/s.
    pub(crate) mx: &'a [f64],
    pub(crate) my: &'a [f64],
    /// Uniform draws in [0, 1), one per agent.
    pub(crate) u: &'a [f64],
    /// Noise amplitude, rad.
    pub(crate) eta: f64,
}

/// Per-agent outputs (by agent index) of [`headings`].
pub(crate) struct Outputs<'a> {
    /// The unit heading (x, y), turned by the noise.
    pub(crate) hx: &'a mut [f64],
    pub(crate) hy: &'a mut [f64],
    /// Length of the velocity sum, m/s: where it is not > 0 (the velocities cancel exactly,
    /// or NaN) the heading is not defined and the caller uses the agent's own.
    pub(crate) len: &'a mut [f64],
}

multiversion! {
    /// Fills `out` for the first `inp.u.len()` agents, with the copy compiled for `simd`. The
    /// noise rotation runs only if some draw gives a non-zero angle (never for eta = 0 with
    /// finite draws).
    pub(crate) fn headings(inp: &Inputs<'_>, out: &mut Outputs<'_>) => headings_lanes
}

/// The body of [`headings`]: with or without the rotation pass.
#[inline(always)]
fn headings_lanes(inp: &Inputs<'_>, out: &mut Outputs<'_>) {
    // A zero eta turns no heading unless a draw is not finite (then the angle is NaN).
    let rotate = inp.eta != 0.0 || !inp.u.iter().fold(true, |ok, u| ok & u.is_finite());
    if rotate {
        lanes::<true>(inp, out);
    } else {
        lanes::<false>(inp, out);
    }
}

/// The original's `cos(atan2(y, x) + noise)`, `sin(…)` (of the mean velocity m/N) is the
/// normalised sum rotated by the noise angle, computed so without the angle: `u = m / |m|`, then `(c·ux − s·uy,
/// s·ux + c·uy)` with `(s, c) = sin_cos(noise)` where the noise is not 0 (an exactly zero
/// angle leaves `u` as it is). fastmath's `sin_cos` is within 1 ulp of std's correctly
/// rounded values on |noise| ≤ eta/2 ≤ π, and gives the same bits on every CPU.
#[inline(always)]
fn lanes<const ROTATE: bool>(inp: &Inputs<'_>, out: &mut Outputs<'_>) {
    let n = inp.u.len();
    let (mx, my, u) = (&inp.mx[..n], &inp.my[..n], inp.u);
    let (hx, hy, hl) = (&mut out.hx[..n], &mut out.hy[..n], &mut out.len[..n]);
    for i in 0..n {
        // m/N normalised is m normalised: the N cancels, so the sums are normalised directly
        // with one root and one division (the rounding differs from dividing by N first by
        // an ulp or so).
        let len = (mx[i] * mx[i] + my[i] * my[i]).sqrt();
        let inv = 1.0 / len;
        let (ux, uy) = (mx[i] * inv, my[i] * inv);
        hl[i] = len;
        if ROTATE {
            let noise_rad = (u[i] - 0.5) * inp.eta;
            let (s, c) = coflyers_fastmath::sin_cos(noise_rad);
            let turned = noise_rad != 0.0;
            hx[i] = if turned { c * ux - s * uy } else { ux };
            hy[i] = if turned { s * ux + c * uy } else { uy };
        } else {
            hx[i] = ux;
            hy[i] = uy;
        }
    }
}
