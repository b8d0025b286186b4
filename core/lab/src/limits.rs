//! The stated limits of batch and tuning files, checked before anything is sized by them.

/// Most points of a batch (one `linspace` axis, or the product of all axes, or a list).
pub const MAX_BATCH_POINTS: usize = 1_000_000;

/// Most runs of a batch (points × `repeats`): each keeps a result row until the CSV is written.
pub const MAX_BATCH_RUNS: usize = 10_000_000;

/// Most repeats per point (batch) or per candidate (tune).
pub const MAX_REPEATS: usize = 100_000;

/// Largest CMA-ES population (`population`): the sampler holds a λ × n matrix and every
/// generation runs λ × repeats flights.
pub const MAX_POPULATION: usize = 100_000;

/// Most CMA-ES generations (`max_generations`).
pub const MAX_GENERATIONS: usize = 10_000_000;
