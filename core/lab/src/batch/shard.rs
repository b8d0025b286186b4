//! `--shard K/N`: the runs whose index `r` has `r mod N == K − 1` (K is 1-based).

use std::fmt;
use std::str::FromStr;

use super::error::BatchError;

/// Slice K of N of a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1-based, `1 ≤ index ≤ count`.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole batch (1/1).
    pub const ALL: Self = Self { index: 1, count: 1 };

    /// Whether run `r` belongs to this shard.
    pub fn contains(&self, run: usize) -> bool {
        run % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = BatchError;
    fn from_str(spec: &str) -> Result<Self, BatchError> {
        let bad = |message: &str| BatchError::Shard {
            spec: spec.to_string(),
            message: message.to_string(),
        };
        let (k, n) = spec
            .split_once('/')
            .ok_or_else(|| bad("expected K/N, e.g. 2/8"))?;
        let k: usize = k.trim().parse().map_err(|_| bad("K is not a number"))?;
        let n: usize = n.trim().parse().map_err(|_| bad("N is not a number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(bad("need 1 ≤ K ≤ N"));
        }
        Ok(Self { index: k, count: n })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::Shard;

    #[test]
    fn parses_and_slices() {
        let s: Shard = "2/3".parse().unwrap();
        assert_eq!(
            (0..7).filter(|&r| s.contains(r)).collect::<Vec<_>>(),
            [1, 4]
        );
        for bad in ["0/3", "4/3", "1", "a/2", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
