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
    /// `len` uniform draws into `out`, the same numbers in the same order as `len` calls of
    /// `uniform` (one call instead of one per draw).
    pub fill_uniform: Option<unsafe extern "C" fn(ctx: *mut c_void, out: *mut f64, len: usize)>,
    /// `len` normal draws into `out`, as `len` calls of `normal`.
    pub fill_normal: Option<unsafe extern "C" fn(ctx: *mut c_void, out: *mut f64, len: usize)>,
}

impl RandomSource {
    /// A source with no generator; draws return 0.5 (uniform) and 0.0 (normal).
    pub const fn none() -> Self {
        Self {
            ctx: core::ptr::null_mut(),
            uniform: None,
            normal: None,
            fill_uniform: None,
            fill_normal: None,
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

    /// Fills `out` with uniform draws, exactly as `out.len()` calls of [`Self::uniform`].
    pub fn fill_uniform(&mut self, out: &mut [f64]) {
        match self.fill_uniform {
            // SAFETY: as above; `out` is valid for `out.len()` writes.
            Some(f) => unsafe { f(self.ctx, out.as_mut_ptr(), out.len()) },
            None => out.iter_mut().for_each(|u| *u = self.uniform()),
        }
    }

    /// Fills `out` with standard normal draws, exactly as `out.len()` calls of [`Self::normal`].
    pub fn fill_normal(&mut self, out: &mut [f64]) {
        match self.fill_normal {
            // SAFETY: as above.
            Some(f) => unsafe { f(self.ctx, out.as_mut_ptr(), out.len()) },
            None => out.iter_mut().for_each(|z| *z = self.normal()),
        }
    }
}

/// A host generator that can be lent to a plugin as a [`RandomSource`].
pub trait RandomStream {
    /// Uniform draw in [0, 1).
    fn uniform(&mut self) -> f64;
    /// Standard normal draw.
    fn normal(&mut self) -> f64;
    /// Fills `out` with uniform draws, the same as calling [`Self::uniform`] for each in order
    /// (override with a faster equivalent).
    fn fill_uniform(&mut self, out: &mut [f64]) {
        out.iter_mut().for_each(|u| *u = self.uniform());
    }
    /// Fills `out` with normal draws, the same as calling [`Self::normal`] for each in order.
    fn fill_normal(&mut self, out: &mut [f64]) {
        out.iter_mut().for_each(|z| *z = self.normal());
    }
}

unsafe extern "C" fn uniform_tramp<R: RandomStream>(ctx: *mut c_void) -> f64 {
    // SAFETY: ctx was made from `&mut R` by `RandomSource::lend` and is live for the call.
    unsafe { (*(ctx as *mut R)).uniform() }
}

unsafe extern "C" fn normal_tramp<R: RandomStream>(ctx: *mut c_void) -> f64 {
    // SAFETY: as above.
    unsafe { (*(ctx as *mut R)).normal() }
}

unsafe extern "C" fn fill_uniform_tramp<R: RandomStream>(
    ctx: *mut c_void,
    out: *mut f64,
    len: usize,
) {
    if len == 0 || out.is_null() {
        return;
    }
    // SAFETY: as above; the caller passes `len` writable f64s at `out`.
    unsafe { (*(ctx as *mut R)).fill_uniform(core::slice::from_raw_parts_mut(out, len)) }
}

unsafe extern "C" fn fill_normal_tramp<R: RandomStream>(
    ctx: *mut c_void,
    out: *mut f64,
    len: usize,
) {
    if len == 0 || out.is_null() {
        return;
    }
    // SAFETY: as above.
    unsafe { (*(ctx as *mut R)).fill_normal(core::slice::from_raw_parts_mut(out, len)) }
}

impl RandomSource {
    /// Lends a host generator for one call; the source must not outlive `rng`.
    pub fn lend<R: RandomStream>(rng: &mut R) -> Self {
        Self {
            ctx: rng as *mut R as *mut c_void,
            uniform: Some(uniform_tramp::<R>),
            normal: Some(normal_tramp::<R>),
            fill_uniform: Some(fill_uniform_tramp::<R>),
            fill_normal: Some(fill_normal_tramp::<R>),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts up, so the order of draws is visible.
    struct Counter(f64);

    impl RandomStream for Counter {
        fn uniform(&mut self) -> f64 {
            self.0 += 1.0;
            self.0
        }
        fn normal(&mut self) -> f64 {
            self.0 -= 1.0;
            self.0
        }
    }

    #[test]
    fn fills_draw_what_single_calls_draw_and_continue_the_stream() {
        let (mut a, mut b) = (Counter(0.0), Counter(0.0));
        let mut lent = RandomSource::lend(&mut a);
        let mut buf = [0.0; 5];
        lent.fill_uniform(&mut buf);
        let next = lent.uniform();
        let mut singles = [0.0; 6];
        singles.iter_mut().for_each(|u| *u = b.uniform());
        assert_eq!(&buf[..], &singles[..5]);
        assert_eq!(next, singles[5]);
        lent.fill_normal(&mut buf[..2]);
        assert_eq!(buf[..2], [b.normal(), b.normal()]);
        // Without fill functions (an older host's source), the single calls are used.
        let mut c = Counter(0.0);
        let mut partial = RandomSource {
            fill_uniform: None,
            fill_normal: None,
            ..RandomSource::lend(&mut c)
        };
        partial.fill_uniform(&mut buf[..3]);
        assert_eq!(buf[..3], [1.0, 2.0, 3.0]);
        RandomSource::none().fill_uniform(&mut buf[..1]);
        assert_eq!(buf[0], 0.5);
    }
}
