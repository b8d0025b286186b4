//! `[unit]`: robotsim's realistic unit model (its `parameters/unitparams.dat`, in SI units).
//!
//! ```toml
//! [unit]
//! activate = true
//! t_del_s = 1.0               # communication delay (a multiple of the upper period)
//! t_gps_s = 0.2               # position refresh period (a multiple of the upper period)
//! sigma_gps_xy = 0.005        # inner (GPS) noise, m²/s²  (robotsim: 50 cm²/s²)
//! sigma_gps_z = 0.0
//! sigma_outer_xy = 0.2        # outer noise on the velocity, m²/s³ (robotsim: 2000 cm²/s³)
//! sigma_outer_z = 0.0
//! r_c_m = 100.0               # communication range
//! packet_loss_ratio = 0.0     # loss probability ratio · (d / packet_loss_distance_m)²
//! packet_loss_distance_m = 80.0
//! a_max_mps2 = 6.0            # point_mass only: replaces motion.point_mass.a_max
//! tau_v_s = 1.0               # point_mass only: replaces motion.point_mass.T_v
//! ```

use serde::{Deserialize, Serialize};

use super::Scenario;
use super::error::ConfigError;
use super::places::Places;
use crate::motion::params::{MotionModelKind, MotionParams};

/// The deepest delay ring accepted, in upper ticks.
pub const MAX_DELAY_TICKS: usize = 1 << 16;
/// The most (observer, neighbour) pairs the unit model holds (`number · (number − 1)`).
pub const MAX_PAIRS: usize = 1 << 24;
/// The most stored agent states in the delay ring (`number · (delay ticks + 1)`).
pub const MAX_RING_STATES: usize = 1 << 24;

/// `unit`: the realistic unit model, off by default; the other defaults are robotsim's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UnitParams {
    /// Degrade what the swarm algorithm sees (and add outer noise to the motion).
    pub activate: bool,
    /// Communication delay, s: the neighbours' states as they were this long ago.
    pub t_del_s: f64,
    /// Position refresh period, s: neighbour set, GPS errors and the algorithm's target are
    /// held between refreshes.
    pub t_gps_s: f64,
    /// Inner (GPS) noise strength, horizontal axes, m²/s² (the stationary variance of the
    /// velocity error).
    pub sigma_gps_xy: f64,
    /// Inner noise strength, vertical axis, m²/s².
    pub sigma_gps_z: f64,
    /// Outer noise, horizontal axes, m²/s³: white noise of sd √(2σ·dt) on each velocity
    /// component every motion step.
    pub sigma_outer_xy: f64,
    /// Outer noise, vertical axis, m²/s³.
    pub sigma_outer_z: f64,
    /// Communication range (3-D distance), m.
    pub r_c_m: f64,
    /// A neighbour at distance d is lost with probability ratio · (d / distance)² at each
    /// refresh, independently per observer.
    pub packet_loss_ratio: f64,
    /// The distance of the packet loss law, m.
    pub packet_loss_distance_m: f64,
    /// robotsim's `a_max`: the acceleration cap of the point-mass dynamics, m/s².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a_max_mps2: Option<f64>,
    /// robotsim's `tau_PID`: the velocity relaxation time of the point-mass dynamics, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_v_s: Option<f64>,
}

impl Default for UnitParams {
    fn default() -> Self {
        Self {
            activate: false,
            t_del_s: 1.0,
            t_gps_s: 0.2,
            sigma_gps_xy: 0.005,
            sigma_gps_z: 0.0,
            sigma_outer_xy: 0.2,
            sigma_outer_z: 0.0,
            r_c_m: 100.0,
            packet_loss_ratio: 0.0,
            packet_loss_distance_m: 80.0,
            a_max_mps2: None,
            tau_v_s: None,
        }
    }
}

impl UnitParams {
    /// The motion parameters flown: with the model on, `a_max_mps2` and `tau_v_s` (when
    /// given) replace the point mass's acceleration cap and velocity-loop time constant.
    pub fn motion_params(&self, m: &MotionParams) -> MotionParams {
        let mut m = m.clone();
        if self.activate {
            if let Some(a) = self.a_max_mps2 {
                m.point_mass.a_max = a;
            }
            if let Some(t) = self.tau_v_s {
                m.point_mass.t_v = t;
            }
        }
        m
    }
}

/// `period / tick` when it is a whole number (relative 1e-9), else `None`.
pub fn whole_ticks(period_s: f64, tick_s: f64) -> Option<usize> {
    let ratio = period_s / tick_s;
    let nearest = ratio.round();
    ((ratio - nearest).abs() <= 1e-9 * nearest.max(1.0) && nearest >= 0.0)
        .then_some(nearest as usize)
}

/// Checks the `[unit]` values when it is on, naming the file, line and key of a bad one.
pub(crate) fn check(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    let p = &s.unit;
    if !p.activate {
        return Ok(());
    }
    let bad = |key: &str, message: String| {
        Err(ConfigError::invalid(
            places.place(&format!("unit.{key}")),
            message,
        ))
    };
    let (upper_s, ..) = s.effective_sample_times();
    let non_negative = [
        ("t_del_s", p.t_del_s),
        ("sigma_gps_xy", p.sigma_gps_xy),
        ("sigma_gps_z", p.sigma_gps_z),
        ("sigma_outer_xy", p.sigma_outer_xy),
        ("sigma_outer_z", p.sigma_outer_z),
    ];
    for (key, x) in non_negative {
        if x.is_nan() || x < 0.0 {
            return bad(key, format!("must be at least 0, found {x}"));
        }
    }
    let positive = [
        ("t_gps_s", Some(p.t_gps_s)),
        ("r_c_m", Some(p.r_c_m)),
        ("packet_loss_distance_m", Some(p.packet_loss_distance_m)),
        ("a_max_mps2", p.a_max_mps2),
        ("tau_v_s", p.tau_v_s),
    ];
    for (key, x) in positive {
        if let Some(x) = x
            && (x.is_nan() || x <= 0.0)
        {
            return bad(key, format!("must be greater than 0, found {x}"));
        }
    }
    if !(0.0..=1.0).contains(&p.packet_loss_ratio) {
        return bad(
            "packet_loss_ratio",
            format!("must be in [0, 1], found {}", p.packet_loss_ratio),
        );
    }
    for (key, x) in [("t_gps_s", p.t_gps_s), ("t_del_s", p.t_del_s)] {
        if whole_ticks(x, upper_s).is_none_or(|k| k > MAX_DELAY_TICKS) {
            return bad(
                key,
                format!(
                    "{x} s must be a whole number (at most {MAX_DELAY_TICKS}) of upper periods \
                     (sample_time_control_upper = {upper_s} s)"
                ),
            );
        }
    }
    let ticks = whole_ticks(p.t_del_s, upper_s).unwrap_or(0);
    if s.number.saturating_mul(ticks + 1) > MAX_RING_STATES {
        return bad(
            "t_del_s",
            format!(
                "{} agents × {} delayed upper ticks exceed the {MAX_RING_STATES} states the delay \
                 ring may hold",
                s.number,
                ticks + 1
            ),
        );
    }
    if s.number.saturating_mul(s.number.saturating_sub(1)) > MAX_PAIRS {
        return bad(
            "activate",
            format!(
                "{} agents: the unit model holds at most {MAX_PAIRS} observer pairs",
                s.number
            ),
        );
    }
    let point_mass = s.motion_model_type == MotionModelKind::PointMass;
    for (key, x) in [("a_max_mps2", p.a_max_mps2), ("tau_v_s", p.tau_v_s)] {
        if x.is_some() && !point_mass {
            return bad(
                key,
                "applies to motion_model_type = \"point_mass\" only (robotsim's unit dynamics); \
                 the other models have their own"
                    .into(),
            );
        }
    }
    let outer = p.sigma_outer_xy > 0.0 || p.sigma_outer_z > 0.0;
    if outer && s.motion_model_type == MotionModelKind::PointMassRotation {
        return bad(
            "sigma_outer_xy",
            "outer noise needs a free velocity state; point_mass_rotation's follows from its \
             heading (set sigma_outer_xy = sigma_outer_z = 0)"
                .into(),
        );
    }
    Ok(())
}
