//! The search space: CMA-ES works in the unit box, each coordinate mapped to a parameter's
//! bounds. Coordinates outside [0, 1] are reflected back at the faces (a triangle wave), so
//! every sample is feasible and the map is continuous.

/// Reflects `u` into [0, 1]: 1.2 → 0.8, −0.1 → 0.1, 2.3 → 0.3.
pub fn reflect(u: f64) -> f64 {
    if !u.is_finite() {
        return 0.5;
    }
    let t = u.rem_euclid(2.0);
    if t > 1.0 { 2.0 - t } else { t }
}

/// The parameter value of unit coordinate `u` for bounds `[lower, upper]`.
pub fn to_value(u: f64, lower: f64, upper: f64) -> f64 {
    lower + reflect(u) * (upper - lower)
}

/// The unit coordinate of `value` for bounds `[lower, upper]`.
pub fn to_unit(value: f64, lower: f64, upper: f64) -> f64 {
    (value - lower) / (upper - lower)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_folds_into_the_box() {
        for (u, r) in [
            (0.25, 0.25),
            (1.2, 0.8),
            (-0.1, 0.1),
            (2.3, 0.3),
            (-1.5, 0.5),
        ] {
            assert!((reflect(u) - r).abs() < 1e-12, "{u}: {}", reflect(u));
        }
        assert_eq!(to_value(0.5, 2.0, 4.0), 3.0);
        assert_eq!(to_unit(3.0, 2.0, 4.0), 0.5);
    }
}
