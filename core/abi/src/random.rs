//! Host-provided randomness, so a plugin's draws come from the scenario's seeded stream
//! (in the original's order of consumption) and replay is exact.

use core::ffi::c_void;

/// A host random stream handed to the plugin for the duration of one `step` call.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct RandomSource {
    pub ctx: *mut c_void,
    /// Uniform draw in [0, 1).
    pub uniform: Option<unsafe extern "C" fn(ctx: *mut c_void) -> f64>,
    /// Standard normal draw.
    pub normal: Option<unsafe extern "C" fn(ctx: *mut c_void) -> f64>,
}

impl RandomSource {
    /// A source with no generator; draws return 0.5 (uniform) and 0.0 (normal).
    pub const fn none() -> Self {
        Self {
            ctx: core::ptr::null_mut(),
            uniform: None,
            normal: None,
        }
    }

    /// Uniform draw in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        match self.uniform {
            // SAFETY: the host guarantees ctx matches the function for the call's duration.
            Some(f) => unsafe { f(self.ctx) },
            None => 0.5,
        }
    }

    /// Standard normal draw.
    pub fn normal(&mut self) -> f64 {
        match self.normal {
            // SAFETY: as above.
            Some(f) => unsafe { f(self.ctx) },
            None => 0.0,
        }
    }
}

/// A host generator that can be lent to a plugin as a [`RandomSource`].
pub trait RandomStream {
    /// Uniform draw in [0, 1).
    fn uniform(&mut self) -> f64;
    /// Standard normal draw.
    fn normal(&mut self) -> f64;
}

unsafe extern "C" fn uniform_tramp<R: RandomStream>(ctx: *mut c_void) -> f64 {
    // SAFETY: ctx was made from `&mut R` by `RandomSource::lend` and is live for the call.
    unsafe { (*(ctx as *mut R)).uniform() }
}

unsafe extern "C" fn normal_tramp<R: RandomStream>(ctx: *mut c_void) -> f64 {
    // SAFETY: as above.
    unsafe { (*(ctx as *mut R)).normal() }
}

impl RandomSource {
    /// Lends a host generator for one call; the source must not outlive `rng`.
    pub fn lend<R: RandomStream>(rng: &mut R) -> Self {
        Self {
            ctx: rng as *mut R as *mut c_void,
            uniform: Some(uniform_tramp::<R>),
            normal: Some(normal_tramp::<R>),
        }
    }
}
