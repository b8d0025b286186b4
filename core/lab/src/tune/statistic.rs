//! The statistic of a candidate's repeated fitness values that CMA-ES minimises.

use serde::{Deserialize, Serialize};

/// How the K repeats of a candidate are reduced to one number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Statistic {
    /// Arithmetic mean (the original's `model_swarm_repeat`).
    #[default]
    Mean,
    /// Median (mean of the two middle values for even K).
    Median,
    /// Worst case.
    Max,
}

impl Statistic {
    /// The statistic of `values` (NaN if any value is NaN or there is none).
    pub fn of(self, values: &[f64]) -> f64 {
        if values.is_empty() || values.iter().any(|v| v.is_nan()) {
            return f64::NAN;
        }
        match self {
            Self::Mean => values.iter().sum::<f64>() / values.len() as f64,
            Self::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Self::Median => {
                let mut v = values.to_vec();
                v.sort_by(f64::total_cmp);
                let k = v.len() / 2;
                if v.len() % 2 == 1 {
                    v[k]
                } else {
                    0.5 * (v[k - 1] + v[k])
                }
            }
        }
    }

    /// Lower-case name, as in the TUNE file.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mean => "mean",
            Self::Median => "median",
            Self::Max => "max",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Statistic;

    #[test]
    fn statistics_of_a_sample() {
        let v = [3.0, 1.0, 4.0, 1.5];
        assert_eq!(Statistic::Mean.of(&v), 2.375);
        assert_eq!(Statistic::Median.of(&v), 2.25);
        assert_eq!(Statistic::Median.of(&v[..3]), 3.0);
        assert_eq!(Statistic::Max.of(&v), 4.0);
        assert!(Statistic::Mean.of(&[1.0, f64::NAN]).is_nan());
    }
}
