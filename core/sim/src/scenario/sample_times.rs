//! The effective control periods and their rates in motion steps (spec §4.5).

use super::Scenario;

/// Relative tolerance under which a period ratio counts as the integer it is close to.
pub(crate) const RATIO_TOLERANCE: f64 = 1e-9;

/// `ceil(period / dt)`, the number of motion steps per control period, as the original
/// computes it for its shipped values: a ratio within a relative 1e-9 of an integer counts as
/// that integer (so 0.1/0.0025 is 40 however the division rounds), otherwise it is rounded up
/// (0.091/0.0025 → 37). At least 1.
pub fn steps_per_period(period: f64, dt: f64) -> usize {
    let ratio = period / dt;
    let nearest = ratio.round();
    let steps = if (ratio - nearest).abs() <= RATIO_TOLERANCE * nearest.abs().max(1.0) {
        nearest
    } else {
        ratio.ceil()
    };
    steps.max(1.0) as usize
}

/// Number of whole `dt` steps in `span` (a float, so a huge count cannot wrap), as MATLAB's colon
/// sees it: a quotient that rounding put just below an integer (relative 1e-12, absolute 1e-9)
/// counts as that integer. At least 0.
pub(crate) fn whole_steps(span: f64, dt: f64) -> f64 {
    let q = span / dt;
    (q * (1.0 + 1e-12) + 1e-9).floor().max(0.0)
}

impl Scenario {
    /// `(upper, bottom, rate_upper, rate_bottom)`: the control periods raised to at least
    /// `sample_time_motion`, as the original's main loop does, and each in motion steps
    /// ([`steps_per_period`]). The upper control runs every `rate_upper` steps, the bottom
    /// control every `rate_bottom`.
    pub fn effective_sample_times(&self) -> (f64, f64, usize, usize) {
        let dt = self.sample_time_motion;
        let upper = self.sample_time_control_upper.max(dt);
        let bottom = self.sample_time_control_bottom.max(dt);
        (
            upper,
            bottom,
            steps_per_period(upper, dt),
            steps_per_period(bottom, dt),
        )
    }
}
