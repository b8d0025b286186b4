//! Anything with a position, so selectors read agents and shills in place.

use coflyers_abi::{AgentObservation, ShillAgent};

/// A point in the world frame, m.
pub trait Position {
    /// The position (x, y, z), m; 2-D points report z = 0.
    fn position_m(&self) -> [f64; 3];
}

impl Position for AgentObservation {
    #[inline]
    fn position_m(&self) -> [f64; 3] {
        self.position_m
    }
}

impl Position for ShillAgent {
    #[inline]
    fn position_m(&self) -> [f64; 3] {
        self.position_m
    }
}

impl Position for [f64; 3] {
    #[inline]
    fn position_m(&self) -> [f64; 3] {
        *self
    }
}

impl Position for [f64; 2] {
    #[inline]
    fn position_m(&self) -> [f64; 3] {
        [self[0], self[1], 0.0]
    }
}
