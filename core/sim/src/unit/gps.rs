//! Inner noise: robotsim's GPS error, a damped random walk in a quadratic potential around the
//! true state, stepped once per position refresh (`sensors.c`, `StepGPSNoises`).
//!
//! Per axis, with h = t_GPS, λ = 0.1 1/s and ξ ~ N(0, 1):
//! `v ← v + √(2λσh)·ξ − k·h·p − λ·h·v`, then `p ← p + h·v`, with the spring constant
//! `k = √(2λσ)/3` 1/s² (robotsim writes `√(2λσ)/300` with σ in cm²/s²; the same spring in SI).
//! In continuous time the stationary variances are ⟨v²⟩ = σ and ⟨p²⟩ = σ/k.
//!
//! robotsim scales the horizontal spring by |p_xy|/|p| (it normalises the 3-D error); we use the
//! plain quadratic potential its comment names. The two agree whenever the vertical error is 0,
//! as with its default `Sigma_GPS_Z = 0`.

use crate::math::V3;
use crate::rng::SimRng;

/// robotsim's damping of the GPS error, 1/s.
pub const LAMBDA_PER_S: f64 = 0.1;

/// One agent's GPS error: what is added to its true position and velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpsError {
    pub position_m: V3,
    pub velocity_mps: V3,
}

/// The per-axis coefficients of one refresh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpsStep {
    /// Noise sd per axis, m/s.
    kick_mps: V3,
    /// k·h per axis, 1/s.
    spring_per_s: V3,
    /// λ·h.
    damping: f64,
    h_s: f64,
}

impl GpsStep {
    /// Coefficients for strengths σ_xy, σ_z (m²/s²) and refresh period `h_s`.
    pub fn new(sigma_xy: f64, sigma_z: f64, h_s: f64) -> Self {
        let kick = |s: f64| (2.0 * LAMBDA_PER_S * s * h_s).sqrt();
        let spring = |s: f64| spring_constant(s) * h_s;
        Self {
            kick_mps: [kick(sigma_xy), kick(sigma_xy), kick(sigma_z)],
            spring_per_s: [spring(sigma_xy), spring(sigma_xy), spring(sigma_z)],
            damping: LAMBDA_PER_S * h_s,
            h_s,
        }
    }

    /// True if no axis has noise (nothing is drawn then).
    pub fn is_silent(&self) -> bool {
        self.kick_mps == [0.0; 3]
    }

    /// Advances `e` by one refresh, drawing three normals from `rng`.
    pub fn advance(&self, e: &mut GpsError, rng: &mut SimRng) {
        for k in 0..3 {
            let xi = rng.normal();
            let (p, v) = (e.position_m[k], e.velocity_mps[k]);
            let v = v + self.kick_mps[k] * xi - self.spring_per_s[k] * p - self.damping * v;
            e.velocity_mps[k] = v;
            e.position_m[k] = p + self.h_s * v;
        }
    }
}

/// The spring constant k = √(2λσ)/3 of the GPS potential, 1/s² (σ in m²/s²).
pub fn spring_constant(sigma_m2ps2: f64) -> f64 {
    (2.0 * LAMBDA_PER_S * sigma_m2ps2).sqrt() / 3.0
}
