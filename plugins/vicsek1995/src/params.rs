//! Declared parameters (the original's `<swarm><Vicsek1995>`, same names; defaults from
//! `parameters_vicsek95_h_d_l_n.xml`).

use coflyers_abi::{ParamSpec, StepError};

/// Parameters in declaration order.
pub const PARAMS: [ParamSpec; 4] = [
    ParamSpec::new(
        "r_com",
        "m",
        1.0,
        0.0,
        1.0e4,
        "interaction radius (horizontal, strict d < r_com, the agent itself included)",
    ),
    ParamSpec::new("v_flock", "m/s", 0.1, 0.0, 100.0, "commanded speed"),
    ParamSpec::new(
        "eta",
        "rad",
        0.0,
        0.0,
        std::f64::consts::TAU,
        "noise amplitude: the heading gets a uniform offset in [-eta/2, eta/2)",
    ),
    ParamSpec::new(
        "periodic_neighbours",
        "1",
        0.0,
        0.0,
        1.0,
        "1: measure distances by the minimum image on the arena's periodic axes; 0: plain \
         distances, as the original (spec bug #22)",
    ),
];

/// Parameter values by name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Interaction radius, m.
    pub r_com: f64,
    /// Commanded speed, m/s.
    pub v_flock: f64,
    /// Noise amplitude, rad.
    pub eta: f64,
    /// Minimum-image distances on periodic axes.
    pub periodic_neighbours: bool,
}

impl Params {
    /// Reads and checks values in [`PARAMS`] order.
    pub fn from_values(v: &[f64]) -> Result<Self, StepError> {
        if v.len() != PARAMS.len() {
            return Err(StepError::invalid_input("vicsek1995 takes 4 parameters"));
        }
        if !PARAMS.iter().zip(v).all(|(s, &x)| s.accepts(x)) {
            return Err(StepError::invalid_input(
                "a parameter is outside its declared range",
            ));
        }
        Ok(Self {
            r_com: v[0],
            v_flock: v[1],
            eta: v[2],
            periodic_neighbours: v[3] >= 0.5,
        })
    }

    /// The declared defaults, in order.
    pub fn default_values() -> Vec<f64> {
        PARAMS.iter().map(|s| s.default).collect()
    }
}
