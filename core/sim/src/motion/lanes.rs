//! Lane groups: the quadcopter keeps each quantity of [`LANES`] drones in one aligned array,
//! and its kernels are plain per-drone scalar code in loops over the lanes, which the compiler
//! vectorises (SIMD over the drones of a group).
//!
//! Per-lane code uses IEEE operations only (no fused multiply-add, no reassociation), so a
//! vectorised build computes bit-for-bit what a scalar one does. Sixteen lanes are two AVX-512
//! or four AVX2 registers per quantity: the independent registers hide the latency of the long
//! dependency chains (division, square root, series).

/// Drones per lane group.
pub const LANES: usize = 16;

/// One `f64` per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Wide(pub [f64; LANES]);

impl Wide {
    pub const ZERO: Self = Self([0.0; LANES]);
    pub const ONE: Self = Self([1.0; LANES]);
}

impl Default for Wide {
    fn default() -> Self {
        Self::ZERO
    }
}
