//! Test support: a counting global allocator (per thread, so parallel test threads do not
//! disturb each other), SplitMix64 for reproducible inputs without an RNG crate, and [`python`]:
//! the interpreter for the Python test peers.
//!
//! A test binary installs the allocator with
//! `#[global_allocator] static A: coflyers_testkit::CountingAllocator = coflyers_testkit::CountingAllocator;`
//! and measures with [`allocations`]. A `cdylib` plugin has its own allocator, so this only sees
//! code linked into the test binary (statically linked plugins included).

pub mod python;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// Counts allocations and reallocations of the calling thread, then defers to the system.
pub struct CountingAllocator;

fn count() {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to `System`, only adding a thread-local counter (const-initialised, no
// allocation of its own).
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made by this thread so far (only meaningful with [`CountingAllocator`] installed).
pub fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// Steps `plugin` `ticks` times (the agents following their commands through `advance`) and
/// returns how many allocations the steps made on this thread (after a first, uncounted step).
pub fn step_allocations<A: coflyers_abi::SwarmAlgorithm>(
    plugin: &mut A,
    agents: &mut [coflyers_abi::AgentObservation],
    env: coflyers_abi::Env<'_>,
    ticks: usize,
    dt_s: f64,
    advance: impl Fn(&mut coflyers_abi::AgentObservation, &coflyers_abi::UpperCommand),
) -> usize {
    use coflyers_abi::{Input, RandomSource, UpperCommand};
    let mut out = vec![UpperCommand::default(); agents.len()];
    let mut before = 0;
    for t in 0..=ticks {
        if t == 1 {
            before = allocations();
        }
        let input = Input {
            time_s: t as f64 * dt_s,
            dt_s,
            agents,
            own: &[],
            heard: None,
            env,
            lidar: None,
        };
        plugin
            .step(&input, &mut RandomSource::none(), &mut out)
            .expect("step");
        assert!(
            out.iter().all(|c| c.is_finite()),
            "non-finite command at tick {t}"
        );
        for (a, c) in agents.iter_mut().zip(&out) {
            advance(a, c);
        }
    }
    allocations() - before
}

/// SplitMix64: a small, fast, seeded generator for test inputs.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}
