//! The element-wise PID of the original quadcopter controller (spec §4.3 step 2), with one
//! memory per drone kept in lane groups.

use super::lanes::Wide;

/// Gains and output bounds of one PID axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// 1 − c, with c the derivative low-pass coefficient: d_k = (1 − c)·d_{k−1} + Δe/T.
    pub keep: f64,
    pub lb: f64,
    pub ub: f64,
}

/// Gains and output bounds of an `N`-axis PID.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains<const N: usize>(pub [AxisGains; N]);

impl<const N: usize> PidGains<N> {
    /// Gains from the parameter arrays (`cd_filter` = c).
    pub fn new(
        kp: [f64; N],
        ki: [f64; N],
        kd: [f64; N],
        cd_filter: f64,
        lb: [f64; N],
        ub: [f64; N],
    ) -> Self {
        Self(std::array::from_fn(|k| AxisGains {
            kp: kp[k],
            ki: ki[k],
            kd: kd[k],
            keep: 1.0 - cd_filter,
            lb: lb[k],
            ub: ub[k],
        }))
    }
}

/// The PID time step T (the bottom period) with its derived constants, s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidClock {
    inv_t: f64,
    half_t: f64,
}

impl PidClock {
    /// Clock for a PID step of `t_s` seconds.
    pub fn new(t_s: f64) -> Self {
        Self {
            inv_t: 1.0 / t_s,
            half_t: 0.5 * t_s,
        }
    }
}

/// MATLAB's `min(max(x, lo), hi)`: NaN gives `lo` (MATLAB's max ignores NaN).
#[inline(always)]
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x > lo { x } else { lo };
    if x < hi { x } else { hi }
}

/// One axis of PID memory for a lane group: previous error, filtered derivative, integral.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisMemory {
    e_prev: Wide,
    d: Wide,
    i: Wide,
}

impl AxisMemory {
    /// The update of lane `l` (see [`PidMemory::update`]).
    #[inline(always)]
    fn update(&mut self, l: usize, g: &AxisGains, e: f64, reset: bool, clock: &PidClock) -> f64 {
        let (e_prev, d_prev, i_prev) = if reset {
            (e, 0.0, 0.0)
        } else {
            (self.e_prev.0[l], self.d.0[l], self.i.0[l])
        };
        let d = g.keep * d_prev + (e - e_prev) * clock.inv_t;
        let d = if d.abs() < f64::MIN_POSITIVE { 0.0 } else { d };
        let i = i_prev + (e + e_prev) * clock.half_t;
        self.e_prev.0[l] = e;
        self.d.0[l] = d;
        self.i.0[l] = i;
        clamp(g.kp * e + g.kd * d + g.ki * i, g.lb, g.ub)
    }
}

/// Per-drone PID memory of `N` axes for a lane group.
///
/// Divergence (bug #13): the original keeps one memory shared by the whole swarm and sized
/// for the first mode group; here every drone owns its memory, which gives the same numbers
/// whenever the original's works (one mode group).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidMemory<const N: usize>([AxisMemory; N]);

impl<const N: usize> Default for PidMemory<N> {
    fn default() -> Self {
        Self([AxisMemory::default(); N])
    }
}

impl<const N: usize> PidMemory<N> {
    /// One PID update of lane `l` with error `e`, returning kp·e + kd·d + ki·i clamped to
    /// [lb, ub] (MATLAB's min/max).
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
    pub fn update(
        &mut self,
        l: usize,
        g: &PidGains<N>,
        e: [f64; N],
        reset: bool,
        clock: &PidClock,
    ) -> [f64; N] {
        let mut u = [0.0; N];
        for k in 0..N {
            u[k] = self.0[k].update(l, &g.0[k], e[k], reset, clock);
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
        // Reset call: d = 0, i = e·T.
        assert_eq!(m.update(3, &g, [2.0], true, &clk), [2.0 + 0.5 * 1.0]);
        // e: 2 → 3: d = 0.6·0 + 1/0.5 = 2; i = 1 + 2.5·0.5 = 2.25.
        let u = m.update(3, &g, [3.0], false, &clk)[0];
        assert!((u - (3.0 + 0.1 * 2.0 + 0.5 * 2.25)).abs() < 1e-15);
        // e: 3 → 3: d = 0.6·2 = 1.2; i = 2.25 + 1.5 = 3.75.
        let u = m.update(3, &g, [3.0], false, &clk)[0];
        assert!((u - (3.0 + 0.12 + 0.5 * 3.75)).abs() < 1e-15);
        // Clamped output; the other lanes are untouched.
        assert_eq!(m.update(3, &g, [100.0], false, &clk), [10.0]);
        assert_eq!(m.0[0].i.0[2], 0.0);
        // A constant error: the derivative decays to exactly 0, never to a subnormal.
        let mut m = PidMemory::<1>::default();
        for _ in 0..2000 {
            m.update(0, &g, [1.0], false, &clk);
            let d = m.0[0].d.0[0];
            assert!(d == 0.0 || d.abs() >= f64::MIN_POSITIVE);
        }
        assert_eq!(m.0[0].d.0[0], 0.0);
    }

    #[test]
    fn clamp_is_matlab_min_max() {
        assert_eq!(clamp(0.5, -1.0, 1.0), 0.5);
        assert_eq!(clamp(-3.0, -1.0, 1.0), -1.0);
        assert_eq!(clamp(3.0, -1.0, 1.0), 1.0);
        assert_eq!(clamp(f64::NAN, -1.0, 1.0), -1.0);
    }
}
