//! Declared parameters (the original's `<swarm><Couzin2002>`, same names; defaults from
//! `parameters_couzin2002_swarm.xml`), plus the compatibility switch.

use coflyers_abi::{ParamSpec, StepError};

/// Parameters in declaration order.
pub const PARAMS: [ParamSpec; 9] = [
    ParamSpec::new("v_flock", "m/s", 3.0, 0.0, 100.0, "commanded speed"),
    ParamSpec::new(
        "r_rep",
        "m",
        1.0,
        0.0,
        1.0e4,
        "radius of the zone of repulsion r_r",
    ),
    ParamSpec::new(
        "dro",
        "m",
        0.5,
        0.0,
        1.0e4,
        "width of the zone of orientation: r_o = r_rep + dro",
    ),
    ParamSpec::new(
        "dra",
        "m",
        10.0,
        0.0,
        1.0e4,
        "width of the zone of attraction: r_a = r_rep + dro + dra",
    ),
    ParamSpec::new(
        "alpha",
        "rad",
        135.0 / 180.0 * std::f64::consts::PI,
        0.0,
        std::f64::consts::PI,
        "half field of view (neighbours within this angle of the heading are seen)",
    ),
    ParamSpec::new(
        "sigma",
        "rad",
        1.0,
        0.0,
        10.0,
        "std of the rotational noise angle applied to the desired direction",
    ),
    ParamSpec::new(
        "dim",
        "1",
        3.0,
        2.0,
        3.0,
        "3: 3-D motion (velocity mode 6); 2: horizontal motion at constant height (mode 7)",
    ),
    ParamSpec::new(
        "height",
        "m",
        1.0,
        -1.0e4,
        1.0e4,
        "altitude held when dim = 2 (unused by the original, which holds the current z)",
    ),
    ParamSpec::new(
        "compat_original",
        "1",
        0.0,
        0.0,
        1.0,
        "1 reproduces the original's rules (spec bugs #21, #30): own heading outside the zone of \
         orientation, d_o, d_a and d not normalised, noise axis in the first octant, angle \
         drawn in degrees, 3-D rules and current z for dim = 2",
    ),
];

/// Parameter values by name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Commanded speed, m/s.
    pub v_flock: f64,
    /// Zone radii r_r ≤ r_o ≤ r_a, m.
    pub r_r: f64,
    pub r_o: f64,
    pub r_a: f64,
    /// Half field of view, rad.
    pub alpha: f64,
    /// Noise angle std, rad.
    pub sigma: f64,
    /// 2 or 3.
    pub dim: usize,
    /// Altitude for dim = 2, m.
    pub height: f64,
    /// Reproduce the original's rules.
    pub compat_original: bool,
}

impl Params {
    /// Reads and checks values in [`PARAMS`] order.
    pub fn from_values(v: &[f64]) -> Result<Self, StepError> {
        if v.len() != PARAMS.len() {
            return Err(StepError::invalid_input("couzin2002 takes 9 parameters"));
        }
        if !PARAMS.iter().zip(v).all(|(s, &x)| s.accepts(x)) {
            return Err(StepError::invalid_input(
                "a parameter is outside its declared range",
            ));
        }
        Ok(Self {
            v_flock: v[0],
            r_r: v[1],
            r_o: v[1] + v[2],
            r_a: v[1] + v[2] + v[3],
            alpha: v[4],
            sigma: v[5],
            dim: if v[6] >= 2.5 { 3 } else { 2 },
            height: v[7],
            compat_original: v[8] >= 0.5,
        })
    }

    /// The declared defaults, in order.
    pub fn default_values() -> Vec<f64> {
        PARAMS.iter().map(|s| s.default).collect()
    }
}
