//! Deterministic math kernels for the plugins' hot loops: built from IEEE add, sub, mul, div
//! and sqrt only (no libm, no approximate hardware instructions), so scalar and vectorised
//! code give the same bits on every CPU.
