//! Size, step-count, position and physical checks of a scenario, against [`super::limits`].

use super::error::ConfigError;
use super::limits::{MAX_AGENTS, MAX_MOTION_STEPS, MAX_POSITION_M, MAX_RECORDED_STATES};
use super::places::Places;
use super::sample_times::{RATIO_TOLERANCE, whole_steps};
use super::{InitialPositions, Scenario};

/// Runs every check of this module (after the basic positivity checks of `validate`).
pub(crate) fn check(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    let bad = |key: &str, message: String| Err(ConfigError::invalid(places.place(key), message));
    let steps = whole_steps(s.time_max, s.sample_time_motion);
    if steps < 1.0 {
        return bad(
            "time_max",
            format!(
                "{} s is shorter than one motion step (sample_time_motion = {} s): the run would take no step",
                show(s.time_max),
                show(s.sample_time_motion)
            ),
        );
    }
    if steps > MAX_MOTION_STEPS as f64 {
        return bad(
            "time_max",
            format!(
                "{} s in steps of sample_time_motion = {} s is {steps:.3e} motion steps, above the limit of {MAX_MOTION_STEPS:.0e}",
                show(s.time_max),
                show(s.sample_time_motion)
            ),
        );
    }
    let frames =
        (steps / whole_steps(s.time_interval_save, s.sample_time_motion).max(1.0)).floor() + 2.0;
    let states = frames * s.number as f64;
    if states > MAX_RECORDED_STATES as f64 {
        return bad(
            "time_interval_save",
            format!(
                "{} agents × {frames:.0} recorded frames = {states:.3e} states, above the limit of {MAX_RECORDED_STATES:.0e}: record less often",
                s.number
            ),
        );
    }
    control_periods(s, places)?;
    motion(s, places)?;
    initial_positions(s, places)
}

/// `number` within [`MAX_AGENTS`]: checked first, before anything is sized by it.
pub(crate) fn agents(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    if s.number > MAX_AGENTS {
        return Err(ConfigError::invalid(
            places.place("number"),
            format!("{} agents, above the limit of {MAX_AGENTS}", s.number),
        ));
    }
    Ok(())
}

/// Each control period is a whole number of motion steps (at least one): the loop can only
/// run a controller on a step, so any other period would silently become a different one.
fn control_periods(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    let dt = s.sample_time_motion;
    for key in ["sample_time_control_upper", "sample_time_control_bottom"] {
        let period = if key.ends_with("upper") {
            s.sample_time_control_upper
        } else {
            s.sample_time_control_bottom
        };
        let ratio = period / dt;
        let nearest = ratio.round();
        if nearest >= 1.0 && (ratio - nearest).abs() <= RATIO_TOLERANCE * nearest {
            continue;
        }
        let (below, above) = (ratio.floor().max(1.0) * dt, ratio.ceil().max(1.0) * dt);
        let hint = if below == above {
            format!("use {below}")
        } else {
            format!("use {below} or {above}")
        };
        return Err(ConfigError::invalid(
            places.place(key),
            format!(
                "{period} s is not a whole number of motion steps (sample_time_motion = {dt} s): {hint}"
            ),
        ));
    }
    Ok(())
}

/// Physical parameters that must be positive (a division or a mass) or not negative (a cap).
fn motion(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    let m = &s.motion;
    let q = &m.quadcopter;
    let positive = [
        ("motion.point_mass.T_p", m.point_mass.t_p),
        ("motion.point_mass.T_v", m.point_mass.t_v),
        ("motion.point_mass_rotation.T_p", m.point_mass_rotation.t_p),
        ("motion.quadcopter.mass", q.mass),
        ("motion.quadcopter.inertia[0]", q.inertia[0]),
        ("motion.quadcopter.inertia[1]", q.inertia[1]),
        ("motion.quadcopter.inertia[2]", q.inertia[2]),
        ("motion.quadcopter.len_arm", q.len_arm),
        ("motion.quadcopter.thrust_max", q.thrust_max),
        ("motion.quadcopter.ct", q.ct),
        ("motion.quadcopter.T_rotor_inverse", q.t_rotor_inverse),
    ];
    for (key, x) in positive {
        if x.is_nan() || x <= 0.0 {
            return Err(ConfigError::invalid(
                places.place(key),
                format!("must be greater than 0, found {x}"),
            ));
        }
    }
    let not_negative = [
        ("motion.point_mass.a_max", m.point_mass.a_max),
        ("motion.point_mass.v_max", m.point_mass.v_max),
        (
            "motion.point_mass_rotation.speed_max",
            m.point_mass_rotation.speed_max,
        ),
        (
            "motion.point_mass_rotation.theta_max",
            m.point_mass_rotation.theta_max,
        ),
        ("motion.quadcopter.gravity", q.gravity),
        ("motion.quadcopter.cm", q.cm),
        ("motion.quadcopter.v_max_h", q.v_max_h),
        ("motion.quadcopter.v_max_v", q.v_max_v),
        ("motion.quadcopter.a_max_h", q.a_max_h),
        ("motion.quadcopter.a_max_v", q.a_max_v),
    ];
    for (key, x) in not_negative {
        if x.is_nan() || x < 0.0 {
            return Err(ConfigError::invalid(
                places.place(key),
                format!("must not be negative, found {x}"),
            ));
        }
    }
    Ok(())
}

/// Every initial coordinate within ±[`MAX_POSITION_M`]; uniform boxes by their corners.
fn initial_positions(s: &Scenario, places: &Places) -> Result<(), ConfigError> {
    let too_far = |x: f64| x.is_nan() || x.abs() > MAX_POSITION_M;
    let message = |x: f64| {
        format!(
            "{} m is beyond the limit of ±{MAX_POSITION_M:.0e} m",
            show(x)
        )
    };
    match &s.initial {
        InitialPositions::Uniform { min_m, max_m } => {
            for (name, corner) in [("min_m", min_m), ("max_m", max_m)] {
                if let Some(a) = (0..3).find(|&a| too_far(corner[a])) {
                    return Err(ConfigError::invalid(
                        places.place(&format!("initial.{name}[{a}]")),
                        message(corner[a]),
                    ));
                }
            }
            Ok(())
        }
        kind => {
            let positions = s.initial_positions_at(&mut || 0.5, &|key| places.place(key))?;
            let Some((k, a)) = (0..positions.len())
                .flat_map(|k| (0..3).map(move |a| (k, a)))
                .find(|&(k, a)| too_far(positions[k][a]))
            else {
                return Ok(());
            };
            let key = match kind {
                InitialPositions::Explicit { .. } => format!("initial.positions_m[{k}][{a}]"),
                InitialPositions::Formula { .. } => format!("initial.{}", ["x", "y", "z"][a]),
                _ => "initial".to_string(),
            };
            Err(ConfigError::invalid(
                places.place(&key),
                format!("agent {k}: {}", message(positions[k][a])),
            ))
        }
    }
}

/// `x` as Rust prints it, in scientific notation when that is shorter (1e21, not 22 digits).
fn show(x: f64) -> String {
    let plain = x.to_string();
    let sci = format!("{x:e}");
    if plain.len() > 12 && sci.len() < plain.len() {
        sci
    } else {
        plain
    }
}
