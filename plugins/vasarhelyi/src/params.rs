//! Declared parameters (the original's `<swarm><Vasarhelyi>` module, same names and defaults).

use coflyers_abi::{ParamSpec, StepError};

use crate::braking::braking_distance;

const BIG: f64 = 1.0e4;

/// Parameters in declaration order; defaults are the original's `parameters.xml`.
pub const PARAMS: [ParamSpec; 17] = [
    ParamSpec::new(
        "r_com",
        "m",
        8.0,
        0.0,
        BIG,
        "communication radius (horizontal); also the shill interaction radius",
    ),
    ParamSpec::new(
        "v_flock",
        "m/s",
        0.2,
        0.0,
        100.0,
        "preferred flocking speed",
    ),
    ParamSpec::new("r_rep_0", "m", 1.68958, 0.0, BIG, "repulsion range"),
    ParamSpec::new("p_rep", "1/s", 0.95398, 0.0, BIG, "repulsion gain"),
    ParamSpec::new(
        "r_frict_0",
        "m",
        5.6507,
        0.0,
        BIG,
        "alignment stopping-point offset",
    ),
    ParamSpec::new("c_frict", "1", 0.31105, 0.0, BIG, "alignment gain"),
    ParamSpec::new(
        "v_frict",
        "m/s",
        0.05056,
        0.0,
        100.0,
        "smallest allowed velocity difference",
    ),
    ParamSpec::new(
        "p_frict",
        "1/s",
        2.6554,
        1e-9,
        BIG,
        "alignment braking-curve gain",
    ),
    ParamSpec::new(
        "a_frict",
        "m/s^2",
        0.28243,
        1e-9,
        BIG,
        "alignment braking-curve acceleration",
    ),
    ParamSpec::new(
        "r_shill_0",
        "m",
        0.31146,
        0.0,
        BIG,
        "wall stopping-point offset",
    ),
    ParamSpec::new("v_shill", "m/s", 0.60997, 0.0, 100.0, "shill agent speed"),
    ParamSpec::new(
        "p_shill",
        "1/s",
        9.4705,
        1e-9,
        BIG,
        "wall braking-curve gain",
    ),
    ParamSpec::new(
        "a_shill",
        "m/s^2",
        0.45071,
        1e-9,
        BIG,
        "wall braking-curve acceleration",
    ),
    ParamSpec::new(
        "v_max",
        "m/s",
        0.24,
        0.0,
        100.0,
        "output speed cap (the original derives it as 1.2 * v_flock)",
    ),
    ParamSpec::new(
        "dim",
        "1",
        2.0,
        2.0,
        3.0,
        "2: horizontal flight at `height`; 3: 3-D flocking (robotsim's Dim = 3; the original crashes)",
    ),
    ParamSpec::new("height", "m", 0.7, -BIG, 1.0e5, "commanded flight altitude"),
    ParamSpec::new(
        "dr_shill",
        "m",
        0.1,
        1e-6,
        BIG,
        "shill spacing; read by the host's shill generator (map.shill.spacing_m)",
    ),
];

/// Typed parameter values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub r_com: f64,
    pub v_flock: f64,
    pub r_rep_0: f64,
    pub p_rep: f64,
    pub r_frict_0: f64,
    pub c_frict: f64,
    pub v_frict: f64,
    pub p_frict: f64,
    pub a_frict: f64,
    pub r_shill_0: f64,
    pub v_shill: f64,
    pub p_shill: f64,
    pub a_shill: f64,
    pub v_max: f64,
    pub height: f64,
    /// `dim = 3`: distances, velocities and the command are 3-D.
    pub dim3: bool,
}

impl Params {
    /// Reads values in [`PARAMS`] order, checking count and bounds.
    pub fn from_values(v: &[f64]) -> Result<Self, StepError> {
        if v.len() != PARAMS.len() {
            return Err(StepError::invalid_input("vasarhelyi takes 17 parameters"));
        }
        for (spec, &x) in PARAMS.iter().zip(v) {
            if !spec.accepts(x) {
                return Err(StepError::invalid_input(
                    "a parameter is outside its declared range",
                ));
            }
        }
        if v[14] != 2.0 && v[14] != 3.0 {
            return Err(StepError::invalid_input("dim must be 2 or 3"));
        }
        Ok(Self {
            r_com: v[0],
            v_flock: v[1],
            r_rep_0: v[2],
            p_rep: v[3],
            r_frict_0: v[4],
            c_frict: v[5],
            v_frict: v[6],
            p_frict: v[7],
            a_frict: v[8],
            r_shill_0: v[9],
            v_shill: v[10],
            p_shill: v[11],
            a_shill: v[12],
            v_max: v[13],
            height: v[15],
            dim3: v[14] == 3.0,
        })
    }

    /// The defaults as a value vector.
    pub fn default_values() -> [f64; 17] {
        PARAMS.map(|p| p.default)
    }

    /// Distance beyond which neighbour j cannot contribute to agent i, given |v_i| and an upper
    /// bound of |v_j|: repulsion ends at `r_rep_0`; alignment needs |v_ij| > D(d − r_frict_0).
    pub fn neighbour_cutoff(&self, speed_i: f64, speed_max: f64) -> f64 {
        let frict = self.r_frict_0
            + braking_distance(speed_i + speed_max, self.a_frict, self.p_frict).max(0.0);
        self.r_com.min(self.r_rep_0.max(frict))
    }

    /// Distance beyond which a shill cannot act on an agent of speed `speed_i`
    /// (|v_i − v_shill·e| ≤ |v_i| + v_shill must exceed D(d − r_shill_0)).
    pub fn shill_cutoff(&self, speed_i: f64) -> f64 {
        let r =
            self.r_shill_0 + braking_distance(speed_i + self.v_shill, self.a_shill, self.p_shill);
        self.r_com.min(r)
    }
}
