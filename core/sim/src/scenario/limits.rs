//! The stated limits of a scenario, checked when it is loaded so that nothing is allocated or
//! looped over before its size is known to be sane.

/// Most agents (`number`) a scenario may declare. Per-agent state is allocated up front (about
/// 1 KB per agent before recording), and the swarm plugins size their buffers by it.
pub const MAX_AGENTS: usize = 100_000;

/// Most motion steps of one run (`time_max / sample_time_motion`): 5·10⁷ is 34.7 h of
/// simulated flight at the default 2.5 ms step. The metric series is allocated for the whole run
/// up front (8 bytes per metric and upper tick).
pub const MAX_MOTION_STEPS: u64 = 50_000_000;

/// Most recorded agent states of one run (`number × (time_max / time_interval_save)`): 2·10⁷
/// states take about 2.1 GB (104 bytes each). Raise `time_interval_save` to record less often.
pub const MAX_RECORDED_STATES: u64 = 20_000_000;

/// Largest magnitude of any initial coordinate, m (10 000 km). Beyond it a position is a typo
/// or an attack, not an arena: the neighbour grids and the ranges of the metrics lose meaning.
pub const MAX_POSITION_M: f64 = 1e7;

/// Deepest nesting of an expression (parentheses, brackets, calls and chained unary signs
/// together), in scenario values, per-agent formulas and imported MATLAB values. The parsers
/// and evaluators recurse once per level; 256 keeps them far from the stack's end.
pub const MAX_EXPRESSION_DEPTH: usize = 256;
