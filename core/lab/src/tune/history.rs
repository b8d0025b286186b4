//! What a tuning run has evaluated so far: every candidate of every generation.

/// One evaluated candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// 0-based generation.
    pub generation: usize,
    /// 0-based index in its generation.
    pub index: usize,
    /// Parameter values, in the TUNE file's order.
    pub params: Vec<f64>,
    /// The fitness of each repeat.
    pub fitness: Vec<f64>,
    /// The statistic of `fitness` that the optimiser minimised.
    pub statistic: f64,
}

/// Every generation so far, in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    pub generations: Vec<Vec<Candidate>>,
}

impl History {
    /// All candidates in evaluation order.
    pub fn candidates(&self) -> impl Iterator<Item = &Candidate> {
        self.generations.iter().flatten()
    }

    /// The candidate with the lowest statistic (the earliest among equals; NaN never wins).
    pub fn best(&self) -> Option<&Candidate> {
        self.candidates().filter(|c| !c.statistic.is_nan()).fold(
            None,
            |best: Option<&Candidate>, c| match best {
                Some(b) if b.statistic <= c.statistic => Some(b),
                _ => Some(c),
            },
        )
    }

    /// Number of simulations run (candidates × repeats).
    pub fn evaluations(&self) -> usize {
        self.candidates().map(|c| c.fitness.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(index: usize, statistic: f64) -> Candidate {
        Candidate {
            generation: 0,
            index,
            params: vec![],
            fitness: vec![statistic],
            statistic,
        }
    }

    #[test]
    fn best_is_the_first_lowest_and_skips_nan() {
        let h = History {
            generations: vec![vec![
                cand(0, f64::NAN),
                cand(1, 2.0),
                cand(2, 1.0),
                cand(3, 1.0),
            ]],
        };
        assert_eq!(h.best().unwrap().index, 2);
        assert_eq!(h.evaluations(), 4);
    }
}
