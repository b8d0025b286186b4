//! The element-wise PID of the original quadcopter controller (spec §4.3 step 2), a lane group
//! of agents at a time.

use super::lanes::Wide;

/// Gains and output bounds of one PID axis, splatted over the lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisGains {
    pub kp: Wide,
    pub ki: Wide,
    pub kd: Wide,
    /// 1 − c, with c the derivative low-pass coefficient: d_k = (1 − c)·d_{k−1} + Δe/T.
    pub keep: Wide,
    pub lb: Wide,
    pub ub: Wide,
}

/// Gains and output bounds of an `N`-axis PID.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains<const N: usize>(pub [AxisGains; N]);

impl<const N: usize> PidGains<N> {
    /// Gains from the parameter arrays (`cd_filter` = c).
    pub fn new(kp: [f64; N], ki: [f64; N], kd: [f64; N], cd_filter: f64, lb: [f64; N], ub: [f64; N]) -> Self {
        Self(std::array::from_fn(|k| AxisGains {
            kp: Wide::splat(kp[k]),
            ki: Wide::splat(ki[k]),
            kd: Wide::splat(kd[k]),
            keep: Wide::splat(1.0 - cd_filter),
            lb: Wide::splat(lb[k]),
            ub: Wide::splat(ub[k]),
        }))
    }
}

/// The PID time step T (the bottom period) with its derived constants, s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidClock {
    inv_t: Wide,
    half_t: Wide,
}

impl PidClock {
    /// Clock for a PID step of `t_s` seconds.
    pub fn new(t_s: f64) -> Self {
        Self { inv_t: Wide::splat(1.0 / t_s), half_t: Wide::splat(0.5 * t_s) }
    }
}

/// One axis of PID memory: previous error, filtered derivative, integral.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisMemory {
    e_prev: Wide,
    d: Wide,
    i: Wide,
}

impl AxisMemory {
    #[inline(always)]
    fn update(&mut self, g: &AxisGains, e: Wide, reset: bool, clock: &PidClock) -> Wide {
        if reset {
            *self = Self { e_prev: e, ..Self::default() };
        }
        let d = g.keep * self.d + (e - self.e_prev) * clock.inv_t;
        self.d = Wide::select(d.abs().lt(Wide::splat(f64::MIN_POSITIVE)), Wide::ZERO, d);
        self.i += (e + self.e_prev) * clock.half_t;
        self.e_prev = e;
        (g.kp * e + g.kd * self.d + g.ki * self.i).clamp(g.lb, g.ub)
    }
}

/// Per-agent PID memory of `N` axes.
///
/// Divergence (bug #13): the original keeps one memory shared by the whole swarm and sized
/// for the first mode group; here every agent owns its memory, which gives the same numbers
/// whenever the original's works (one mode group).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidMemory<const N: usize>([AxisMemory; N]);

impl<const N: usize> Default for PidMemory<N> {
    fn default() -> Self {
        Self([AxisMemory::default(); N])
    }
}

impl<const N: usize> PidMemory<N> {
    /// One PID update with error `e`, returning kp·e + kd·d + ki·i clamped to [lb, ub].
    ///
    /// `reset` (the original's t = 0 call) first sets e_prev = e, d = 0, i = 0 and then performs
    /// the normal update, so the reset call already integrates (e + e)/2·T (verified against
    /// the reference trace). Trapezoidal integral, no anti-windup. Δe/T is computed as Δe·(1/T)
    /// (within an ulp of the division).
    ///
    /// A derivative that has decayed below `f64::MIN_POSITIVE` (a constant error makes it decay
    /// geometrically) is set to 0: MATLAB would keep it as a subnormal forever (0.6 × the
    /// smallest subnormal rounds back to it), which costs ~100× per operation and changes
    /// nothing above 1e-307.
    #[inline(always)]
    pub fn update(&mut self, g: &PidGains<N>, e: [Wide; N], reset: bool, clock: &PidClock) -> [Wide; N] {
        let mut u = [Wide::ZERO; N];
        for k in 0..N {
            u[k] = self.0[k].update(&g.0[k], e[k], reset, clock);
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reset_integrates_once_and_derivative_filters() {
        let g = PidGains::new([1.0], [0.5], [0.1], 0.4, [-10.0], [10.0]);
        let clk = PidClock::new(0.5);
        let mut m = PidMemory::<1>::default();
        let s = |x: f64| [Wide::splat(x)];
        // Reset call: d = 0, i = e·T.
        assert_eq!(m.update(&g, s(2.0), true, &clk), s(2.0 + 0.5 * 1.0));
        // e: 2 → 3: d = 0.6·0 + 1/0.5 = 2; i = 1 + 2.5·0.5 = 2.25.
        let u = m.update(&g, s(3.0), false, &clk)[0].0[0];
        assert!((u - (3.0 + 0.1 * 2.0 + 0.5 * 2.25)).abs() < 1e-15);
        // e: 3 → 3: d = 0.6·2 = 1.2; i = 2.25 + 1.5 = 3.75.
        let u = m.update(&g, s(3.0), false, &clk)[0].0[0];
        assert!((u - (3.0 + 0.12 + 0.5 * 3.75)).abs() < 1e-15);
        // Clamped output.
        assert_eq!(m.update(&g, s(100.0), false, &clk), s(10.0));
        // A constant error: the derivative decays to exactly 0, never to a subnormal.
        let mut m = PidMemory::<1>::default();
        for _ in 0..2000 {
            m.update(&g, s(1.0), false, &clk);
            let d = m.0[0].d.0[0];
            assert!(d == 0.0 || d.abs() >= f64::MIN_POSITIVE);
        }
        assert_eq!(m.0[0].d, Wide::ZERO);
    }
}
