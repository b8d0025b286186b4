//! The element-wise PID of the original quadcopter controller (spec §4.3 step 2).

/// Gains and output bounds of an `N`-axis PID.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains<const N: usize> {
    pub kp: [f64; N],
    pub ki: [f64; N],
    pub kd: [f64; N],
    /// Derivative low-pass coefficient c: d_k = (1 − c)·d_{k−1} + Δe/T.
    pub cd_filter: f64,
    pub lb: [f64; N],
    pub ub: [f64; N],
}

/// Per-agent PID memory: previous error, filtered derivative, integral.
///
/// Divergence (bug #13): the original keeps one memory shared by the whole swarm and sized
/// for the first mode group; here every agent owns its memory, which gives the same numbers
/// whenever the original's works (one mode group).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidMemory<const N: usize> {
    e_prev: [f64; N],
    d: [f64; N],
    i: [f64; N],
}

impl<const N: usize> Default for PidMemory<N> {
    fn default() -> Self {
        Self { e_prev: [0.0; N], d: [0.0; N], i: [0.0; N] }
    }
}

impl<const N: usize> PidMemory<N> {
    /// One PID update with error `e` and time step `t_s` (the bottom period), returning
    /// kp·e + kd·d + ki·i clamped to [lb, ub].
    ///
    /// `reset` (the original's t = 0 call) first sets e_prev = e, d = 0, i = 0 and then performs
    /// the normal update, so the reset call already integrates (e + e)/2·T (verified against
    /// the reference trace). Trapezoidal integral, no anti-windup.
    ///
    /// A derivative that has decayed below `f64::MIN_POSITIVE` (a constant error makes it decay
    /// geometrically) is set to 0: MATLAB would keep it as a subnormal forever (0.6 × the
    /// smallest subnormal rounds back to it), which costs ~100× per operation and changes
    /// nothing above 1e-307.
    #[inline]
    pub fn update(&mut self, g: &PidGains<N>, e: [f64; N], reset: bool, t_s: f64) -> [f64; N] {
        if reset {
            *self = Self { e_prev: e, ..Self::default() };
        }
        let keep = 1.0 - g.cd_filter;
        let mut u = [0.0; N];
        for k in 0..N {
            let d = keep * self.d[k] + (e[k] - self.e_prev[k]) / t_s;
            self.d[k] = if d.abs() < f64::MIN_POSITIVE { 0.0 } else { d };
            self.i[k] += (e[k] + self.e_prev[k]) / 2.0 * t_s;
            let raw = g.kp[k] * e[k] + g.kd[k] * self.d[k] + g.ki[k] * self.i[k];
            u[k] = raw.max(g.lb[k]).min(g.ub[k]);
        }
        self.e_prev = e;
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: PidGains<1> =
        PidGains { kp: [1.0], ki: [0.5], kd: [0.1], cd_filter: 0.4, lb: [-10.0], ub: [10.0] };

    #[test]
    fn reset_integrates_once_and_derivative_filters() {
        let mut m = PidMemory::<1>::default();
        // Reset call: d = 0, i = e·T.
        assert_eq!(m.update(&G, [2.0], true, 0.5), [2.0 + 0.5 * 1.0]);
        // e: 2 → 3: d = 0.6·0 + 1/0.5 = 2; i = 1 + 2.5·0.5 = 2.25.
        let u = m.update(&G, [3.0], false, 0.5)[0];
        assert!((u - (3.0 + 0.1 * 2.0 + 0.5 * 2.25)).abs() < 1e-15);
        // e: 3 → 3: d = 0.6·2 = 1.2; i = 2.25 + 1.5 = 3.75.
        let u = m.update(&G, [3.0], false, 0.5)[0];
        assert!((u - (3.0 + 0.12 + 0.5 * 3.75)).abs() < 1e-15);
        // Clamped output.
        assert_eq!(m.update(&G, [100.0], false, 0.5), [10.0]);
    }
}
