//! The commander's configuration (`[commander]` in a flight config): rate, staleness limits,
//! flight modes, mission, safety limits and real-time settings, with defaults and validation.

use serde::{Deserialize, Serialize};

use crate::rt::RealtimeConfig;

/// A setting is out of range; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("commander config: {field} = {value}: {reason}")]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `safety.max_speed_horizontal_mps`.
    pub field: &'static str,
    pub value: String,
    pub reason: &'static str,
}

/// Lowest loop rate accepted, Hz.
pub const MIN_RATE_HZ: f64 = 10.0;
/// Highest loop rate accepted, Hz.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// Mode every drone starts in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialMode {
    /// On the ground, no command until an operator (or the mission) says so.
    #[default]
    Idle,
    /// Already airborne (e.g. virtual drones): the algorithm flies them from the first pose.
    Algorithm,
}

/// What a drone does after a plugin fault or a stale / lost pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackKind {
    /// Hold position.
    #[default]
    Hover,
    /// Land, then idle.
    Land,
}

/// An unattended flight: take off, fly the algorithm for a while, land.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionConfig {
    /// Take every idle drone off at the start (otherwise start with the algorithm at once).
    pub takeoff: bool,
    /// Land everyone this long after the algorithm took over, s.
    pub algorithm_s: f64,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            takeoff: true,
            algorithm_s: 30.0,
        }
    }
}

/// An axis-aligned box the drones must stay in, world frame ENU.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeofenceConfig {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

/// Limits of the safety filter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// Horizontal speed limit, m/s.
    pub max_speed_horizontal_mps: f64,
    /// Vertical speed limit, m/s.
    pub max_speed_vertical_mps: f64,
    /// Largest change of the commanded velocity (and largest commanded acceleration), m/s².
    pub max_accel_mps2: f64,
    /// The box; `None` = the scenario arena if it has one, else no fence.
    pub geofence: Option<GeofenceConfig>,
    /// Distance from a face inside which outward motion is removed, m.
    pub geofence_margin_m: f64,
    /// Speed at which a drone outside the box is sent back, m/s.
    pub return_speed_mps: f64,
    /// Closing motion towards a neighbour nearer than this is removed, m (0 = off).
    pub min_separation_m: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            max_speed_horizontal_mps: 2.0,
            max_speed_vertical_mps: 1.0,
            max_accel_mps2: 4.0,
            geofence: None,
            geofence_margin_m: 0.3,
            return_speed_mps: 0.3,
            min_separation_m: 0.3,
        }
    }
}

/// Everything the commander's loop needs besides the links, the plugin and the map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommanderConfig {
    /// Loop rate, Hz (10..=1000).
    pub rate_hz: f64,
    /// Seed of the plugin's random stream.
    pub seed: u64,
    /// A pose older than this is stale (flagged; the drone falls back), s.
    pub stale_after_s: f64,
    /// A pose older than this is lost (left out of the plugin input), s.
    pub lost_after_s: f64,
    pub initial_mode: InitialMode,
    pub fallback: FallbackKind,
    /// Height of a takeoff, m.
    pub takeoff_height_m: f64,
    /// Optional unattended flight: `coflyers fly` runs it as the built-in mission
    /// ([`crate::mission::Mission::builtin`]) and exits when it has landed.
    pub mission: Option<MissionConfig>,
    pub safety: SafetyConfig,
    pub realtime: RealtimeConfig,
    /// The status snapshot for the control plane is refreshed every this many ticks.
    pub status_every_ticks: u32,
    /// How long a control call waits for the loop to acknowledge, s.
    pub control_timeout_s: f64,
    /// Buffer for a plugin's saved state at a hand-over swap, bytes.
    pub handover_buffer_bytes: usize,
}

impl Default for CommanderConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            seed: 0,
            stale_after_s: 0.25,
            lost_after_s: 1.0,
            initial_mode: InitialMode::Idle,
            fallback: FallbackKind::Hover,
            takeoff_height_m: 0.7,
            mission: None,
            safety: SafetyConfig::default(),
            realtime: RealtimeConfig::default(),
            status_every_ticks: 10,
            control_timeout_s: 5.0,
            handover_buffer_bytes: 64 * 1024,
        }
    }
}

fn check(
    ok: bool,
    field: &'static str,
    value: f64,
    reason: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            value: value.to_string(),
            reason,
        })
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
    check(v.is_finite() && v > 0.0, field, v, "must be finite and > 0")
}

fn non_negative(field: &'static str, v: f64) -> Result<(), ConfigError> {
    check(
        v.is_finite() && v >= 0.0,
        field,
        v,
        "must be finite and >= 0",
    )
}

impl CommanderConfig {
    /// Loop period, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Loop period, ns.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.rate_hz.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&self.rate_hz),
            "rate_hz",
            self.rate_hz,
            "must be within 10..=1000 Hz",
        )?;
        positive("stale_after_s", self.stale_after_s)?;
        positive("lost_after_s", self.lost_after_s)?;
        check(
            self.lost_after_s >= self.stale_after_s,
            "lost_after_s",
            self.lost_after_s,
            "must be >= stale_after_s",
        )?;
        positive("takeoff_height_m", self.takeoff_height_m)?;
        if let Some(m) = &self.mission {
            non_negative("mission.algorithm_s", m.algorithm_s)?;
        }
        let s = &self.safety;
        positive(
            "safety.max_speed_horizontal_mps",
            s.max_speed_horizontal_mps,
        )?;
        positive("safety.max_speed_vertical_mps", s.max_speed_vertical_mps)?;
        positive("safety.max_accel_mps2", s.max_accel_mps2)?;
        non_negative("safety.geofence_margin_m", s.geofence_margin_m)?;
        positive("safety.return_speed_mps", s.return_speed_mps)?;
        non_negative("safety.min_separation_m", s.min_separation_m)?;
        if let Some(g) = &s.geofence {
            for k in 0..3 {
                check(
                    g.min_m[k].is_finite() && g.max_m[k].is_finite(),
                    "safety.geofence",
                    g.min_m[k],
                    "corners must be finite",
                )?;
                check(
                    g.max_m[k] - g.min_m[k] > 2.0 * s.geofence_margin_m,
                    "safety.geofence.max_m",
                    g.max_m[k],
                    "box must be wider than twice the margin on every axis",
                )?;
            }
        }
        let r = &self.realtime;
        check(
            (1..=99).contains(&r.priority),
            "realtime.priority",
            r.priority as f64,
            "must be within 1..=99",
        )?;
        check(
            (r.spin_us as u64) * 1000 < self.period_ns(),
            "realtime.spin_us",
            r.spin_us as f64,
            "must be shorter than the period",
        )?;
        check(
            self.status_every_ticks >= 1,
            "status_every_ticks",
            self.status_every_ticks as f64,
            "must be >= 1",
        )?;
        positive("control_timeout_s", self.control_timeout_s)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_fields_are_named() {
        CommanderConfig::default().validate().unwrap();
        for (rate, ok) in [
            (9.9, false),
            (10.0, true),
            (1000.0, true),
            (1000.5, false),
            (f64::NAN, false),
        ] {
            let c = CommanderConfig {
                rate_hz: rate,
                ..Default::default()
            };
            assert_eq!(c.validate().is_ok(), ok, "rate {rate}");
        }
        let mut c = CommanderConfig::default();
        c.safety.max_speed_horizontal_mps = -1.0;
        assert_eq!(
            c.validate().unwrap_err().field,
            "safety.max_speed_horizontal_mps"
        );
        let c = CommanderConfig {
            lost_after_s: 0.1,
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "lost_after_s");
        let mut c = CommanderConfig::default();
        c.realtime.spin_us = 20_000;
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "realtime.spin_us");
        assert!(e.to_string().contains("realtime.spin_us = 20000"), "{e}");
    }

    #[test]
    fn parses_from_json_with_defaults() {
        let c: CommanderConfig = serde_json::from_str(
            r#"{"rate_hz": 500, "fallback": "land", "mission": {"algorithm_s": 5},
                "safety": {"geofence": {"min_m": [-5, -5, 0], "max_m": [5, 5, 3]}},
                "realtime": {"policy": "require", "spin_us": 150}}"#,
        )
        .unwrap();
        assert_eq!(c.rate_hz, 500.0);
        assert_eq!(c.fallback, FallbackKind::Land);
        assert!(c.mission.as_ref().unwrap().takeoff);
        assert_eq!(c.realtime.policy, crate::rt::RealtimePolicy::Require);
        c.validate().unwrap();
        assert!(serde_json::from_str::<CommanderConfig>(r#"{"rate": 5}"#).is_err());
    }
}
