//! Parameters of the motion models, as in the original's `<motion>` module (same names).
//! Defaults are the values of the original's `parameters.xml`.

use serde::{Deserialize, Serialize};

/// `motion.point_mass`: double integrator with P position and velocity loops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PointMassParams {
    /// Acceleration cap (3-D norm), m/s².
    pub a_max: f64,
    /// Speed cap (3-D norm), m/s.
    pub v_max: f64,
    /// Position-loop time constant, s.
    #[serde(rename = "T_p")]
    pub t_p: f64,
    /// Velocity-loop time constant, s.
    #[serde(rename = "T_v")]
    pub t_v: f64,
}

impl Default for PointMassParams {
    fn default() -> Self {
        Self {
            a_max: 2.0,
            v_max: 1.5,
            t_p: 1.0,
            t_v: 1.0,
        }
    }
}

/// `motion.point_mass_rotation`: constant-speed agent with a turn-rate limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PointMassRotationParams {
    /// Speed cap, m/s.
    pub speed_max: f64,
    /// Turn-rate limit, rad/s.
    pub theta_max: f64,
    /// Position-loop time constant, s.
    #[serde(rename = "T_p")]
    pub t_p: f64,
}

impl Default for PointMassRotationParams {
    fn default() -> Self {
        Self {
            speed_max: 0.1,
            theta_max: 0.7,
            t_p: 0.1,
        }
    }
}

/// `motion.quadcopter`: rigid body, X mixer, first-order motors, cascaded PID + attitude PD.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadcopterParams {
    /// m/s² (used by the controller and, unlike the original, by the dynamics too).
    pub gravity: f64,
    /// Ixx, Iyy, Izz, kg·m².
    pub inertia: [f64; 3],
    /// kg.
    pub mass: f64,
    /// Arm length, m.
    pub len_arm: f64,
    /// Horizontal speed cap, m/s.
    pub v_max_h: f64,
    /// Vertical speed cap, m/s.
    pub v_max_v: f64,
    /// rad/s.
    pub yaw_rate_max: f64,
    /// Horizontal acceleration cap, m/s².
    pub a_max_h: f64,
    /// Vertical acceleration cap, m/s².
    pub a_max_v: f64,
    /// Roll/pitch command limit, rad.
    pub euler_max: f64,
    /// Total thrust limit, N.
    pub thrust_max: f64,
    /// Thrust coefficient, N/(rad/s)².
    pub ct: f64,
    /// Drag-torque coefficient, N·m/(rad/s)².
    pub cm: f64,
    /// Motor bandwidth, 1/s.
    #[serde(rename = "T_rotor_inverse")]
    pub t_rotor_inverse: f64,
    pub kp_att: [f64; 3],
    pub kd_att: [f64; 3],
    /// x, y, z, yaw.
    pub kp_pos: [f64; 4],
    pub ki_pos: [f64; 4],
    pub kd_pos: [f64; 4],
    pub cd_filter_pos: f64,
    pub lb_pos_pid: [f64; 4],
    pub ub_pos_pid: [f64; 4],
    pub kp_vel: [f64; 3],
    pub ki_vel: [f64; 3],
    pub kd_vel: [f64; 3],
    pub cd_filter_vel: f64,
    pub lb_vel_pid: [f64; 3],
    pub ub_vel_pid: [f64; 3],
    /// Gravity acts only above this height, m.
    pub h_ground: f64,
}

impl Default for QuadcopterParams {
    fn default() -> Self {
        Self {
            gravity: 9.81,
            inertia: [2.90833e-4, 2.90833e-4, 5.4e-4],
            mass: 0.092,
            len_arm: 0.06,
            v_max_h: 1.5,
            v_max_v: 1.0,
            yaw_rate_max: 0.5,
            a_max_h: 2.0,
            a_max_v: 2.0,
            euler_max: 15.0 * std::f64::consts::PI / 180.0,
            thrust_max: 2.2563,
            ct: 1.2220e-07,
            cm: 3.0000e-09,
            t_rotor_inverse: 20.0,
            kp_att: [0.08725, 0.08725, 0.16200],
            kd_att: [0.0175, 0.0175, 0.0324],
            kp_pos: [1.0, 1.0, 1.0, 0.1],
            ki_pos: [0.1, 0.1, 0.1, 0.01],
            kd_pos: [0.1, 0.1, 0.1, 0.01],
            cd_filter_pos: 0.4,
            lb_pos_pid: [-2.0; 4],
            ub_pos_pid: [2.0; 4],
            kp_vel: [2.2, 2.2, 1.0],
            ki_vel: [0.2, 0.2, 0.1],
            kd_vel: [0.2, 0.2, 0.1],
            cd_filter_vel: 0.4,
            lb_vel_pid: [-2.0; 3],
            ub_vel_pid: [2.0; 3],
            h_ground: -100000.0,
        }
    }
}

/// `motion`: the parameters of every model (only the selected one is used).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionParams {
    pub point_mass: PointMassParams,
    pub point_mass_rotation: PointMassRotationParams,
    pub quadcopter: QuadcopterParams,
}

/// Which motion model flies the agents (`motion_model_type`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionModelKind {
    PointMass,
    PointMassRotation,
    #[default]
    Quadcopter,
}

impl MotionModelKind {
    /// Config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::PointMass => "point_mass",
            Self::PointMassRotation => "point_mass_rotation",
            Self::Quadcopter => "quadcopter",
        }
    }
}
