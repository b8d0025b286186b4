//! The braking curve D(r, a, p) of Vásárhelyi et al. 2018 and its inverse.

/// Maximum allowed velocity difference at distance `r` for acceleration `a` and gain `p`:
/// 0 for r ≤ 0, linear `r·p` up to `a/p²`, then `sqrt(2·a·r − a²/p²)`.
#[inline]
pub fn braking_speed(r: f64, a: f64, p: f64) -> f64 {
    if r <= 0.0 {
        0.0
    } else if r < a / (p * p) {
        r * p
    } else {
        (2.0 * a * r - a * a / (p * p)).sqrt()
    }
}

/// Smallest distance r at which `braking_speed(r, a, p) ≥ v`, enlarged by a relative 1e-9 and
/// 1e-9 m so that rounding can never make a cutoff drop a term that the definition keeps.
#[inline]
pub fn braking_distance(v: f64, a: f64, p: f64) -> f64 {
    let r = if v <= 0.0 {
        0.0
    } else if v < a / p {
        v / p
    } else {
        (v * v + a * a / (p * p)) / (2.0 * a)
    };
    r * (1.0 + 1e-9) + 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_is_continuous_at_the_threshold() {
        let (a, p) = (0.28243, 2.6554);
        let r0 = a / (p * p);
        let below = braking_speed(r0 * (1.0 - 1e-12), a, p);
        let above = braking_speed(r0 * (1.0 + 1e-12), a, p);
        assert!((below - above).abs() < 1e-9, "{below} vs {above}");
        assert_eq!(braking_speed(-1.0, a, p), 0.0);
        assert_eq!(braking_speed(0.0, a, p), 0.0);
    }

    #[test]
    fn inverse_bounds_the_curve() {
        let (a, p) = (0.45071, 9.4705);
        for k in 0..2000 {
            let v = k as f64 * 0.003;
            let r = braking_distance(v, a, p);
            assert!(braking_speed(r, a, p) >= v, "v={v} r={r}");
            // and it is tight: a little closer the curve is below v
            if v > 0.0 {
                assert!(braking_speed(r * 0.999 - 1e-6, a, p) < v, "v={v}");
            }
        }
    }
}
