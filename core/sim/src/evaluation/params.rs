//! Parameters of the evaluation metrics (`evaluation.<metric>`).

use serde::{Deserialize, Serialize};

/// `evaluation.evaluation_0` (Vásárhelyi-style order and safety metrics).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Evaluation0Params {
    /// Preferred flocking speed the velocity metric is normalised by, m/s.
    pub v_flock: f64,
    /// Collision distance, m (walls count within r_coll / 2).
    pub r_coll: f64,
    /// Tolerance of the collision and wall penalties.
    pub a_tol: f64,
}

impl Default for Evaluation0Params {
    fn default() -> Self {
        Self {
            v_flock: 0.2,
            r_coll: 0.4,
            a_tol: 3e-5,
        }
    }
}

/// `evaluation.vicsek1995_eva` (the Vicsek order parameter).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vicsek1995EvaParams {
    /// Speed the order parameter is normalised by, m/s (the algorithm's v_flock).
    pub v_flock: f64,
}

impl Default for Vicsek1995EvaParams {
    fn default() -> Self {
        Self { v_flock: 0.1 }
    }
}

/// `evaluation.couzin2002_eva` (no parameters).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Couzin2002EvaParams {}
