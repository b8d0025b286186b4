//! The agents' initial positions, for every [`InitialPositions`] kind.

use super::error::{ConfigError, Place};
use super::expr::{Expr, ExprValue};
use super::resolve::evaluate_with;
use super::{InitialPositions, Scenario};

impl Scenario {
    /// The initial position of each agent, m.
    ///
    /// `uniform` yields U(0, 1) draws; it is called only for [`InitialPositions::Uniform`]:
    /// `number` draws for x, then `number` for y, then for z, each mapped as MATLAB's
    /// `rand(1,N)*(b-a)+a`; an axis with `a == b` takes no draws. Formulas are evaluated per agent with `k` (0-based) and `number`,
    /// plus references to the scenario's values (e.g. `map.x_range[0]`).
    pub fn initial_positions(
        &self,
        uniform: &mut dyn FnMut() -> f64,
    ) -> Result<Vec<[f64; 3]>, ConfigError> {
        self.initial_positions_at(uniform, &|key| self.origin.place(key))
    }

    /// [`Self::initial_positions`], naming places through `place`.
    pub(crate) fn initial_positions_at(
        &self,
        uniform: &mut dyn FnMut() -> f64,
        place: &dyn Fn(&str) -> Place,
    ) -> Result<Vec<[f64; 3]>, ConfigError> {
        let n = self.number;
        Ok(match &self.initial {
            InitialPositions::Grid {
                columns,
                spacing_m,
                origin_m,
            } => {
                if *columns == 0 {
                    return Err(ConfigError::invalid(
                        place("initial.columns"),
                        "must be at least 1",
                    ));
                }
                (0..n)
                    .map(|k| {
                        let (col, row) = ((k % columns) as f64, (k / columns) as f64);
                        [
                            origin_m[0] + col * spacing_m,
                            origin_m[1] + row * spacing_m,
                            origin_m[2],
                        ]
                    })
                    .collect()
            }
            InitialPositions::Formula { x, y, z } => {
                let table = toml::Table::try_from(self).map_err(|e| {
                    ConfigError::invalid(
                        place("initial"),
                        format!("cannot read the scenario's values: {e}"),
                    )
                })?;
                let mut out = vec![[0.0; 3]; n];
                for (axis, (key, text)) in [("initial.x", x), ("initial.y", y), ("initial.z", z)]
                    .into_iter()
                    .enumerate()
                {
                    let values = formula(text, n, &table, &|| place(key))?;
                    for (p, v) in out.iter_mut().zip(values) {
                        p[axis] = v;
                    }
                }
                out
            }
            InitialPositions::Uniform { min_m, max_m } => {
                let mut out = vec![[0.0; 3]; n];
                for axis in 0..3 {
                    let (a, b) = (min_m[axis], max_m[axis]);
                    if a == b {
                        // A fixed coordinate (e.g. z = 1): no draws, so the stream stays
                        // aligned with the original's `zeros(1,N)+1` row.
                        for p in out.iter_mut() {
                            p[axis] = a;
                        }
                        continue;
                    }
                    for p in out.iter_mut() {
                        p[axis] = uniform() * (b - a) + a;
                    }
                }
                out
            }
            InitialPositions::Explicit { positions_m } => {
                if positions_m.len() != n {
                    let message =
                        format!("{} positions for {n} agents (`number`)", positions_m.len());
                    return Err(ConfigError::invalid(place("initial.positions_m"), message));
                }
                positions_m.clone()
            }
        })
    }
}

/// One axis: `text` evaluated for k = 0..n.
fn formula(
    text: &str,
    n: usize,
    table: &toml::Table,
    place: &dyn Fn() -> Place,
) -> Result<Vec<f64>, ConfigError> {
    let bad = |message: String| ConfigError::Expression {
        place: place(),
        expr: text.to_string(),
        message,
    };
    let expr =
        Expr::parse(text.strip_prefix('=').unwrap_or(text)).map_err(|e| bad(e.to_string()))?;
    let number = n as f64;
    (0..n)
        .map(|k| {
            let kf = k as f64;
            let vars = |name: &str| match name {
                "k" => Some(kf),
                "number" => Some(number),
                _ => None,
            };
            match evaluate_with(&expr, table, &vars).map_err(&bad)? {
                ExprValue::Scalar(v) if v.is_finite() => Ok(v),
                ExprValue::Scalar(v) => Err(bad(format!("agent {k}: not finite ({v})"))),
                ExprValue::Array(_) => Err(bad(format!("agent {k}: an array, expected a number"))),
            }
        })
        .collect()
}
