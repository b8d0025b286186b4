//! The workspace's one CPU-feature dispatch: which compiled copy of a vector kernel runs.
//!
//! A kernel is plain scalar code (or explicit intrinsics) compiled several times: for the
//! baseline target, with AVX2 and with AVX-512 enabled. Every copy performs the same IEEE
//! operations (no fused multiply-add, no reassociation), so all give the same bits; tests run
//! every copy the CPU supports ([`Simd::available`]) against [`Simd::SCALAR`].
//!
//! A [`Simd`] value can only be made for an instruction set this CPU has ([`Simd::detect`],
//! [`Simd::available`], [`Simd::new`]), so code holding one may call the copy compiled for
//! [`Simd::level`] without checking again. [`multiversion!`](crate::multiversion) writes the
//! copies and the dispatch for a function.

/// An instruction set a kernel copy is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// The baseline target (SSE2 on x86_64, NEON or none elsewhere).
    Scalar,
    /// x86_64 with AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// x86_64 with AVX-512 F and DQ (every AVX-512 CPU since Skylake-SP has both; DQ converts
    /// 64-bit integers to and from doubles in vectors).
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Level {
    /// True if this CPU runs code compiled for the level.
    pub fn is_supported(self) -> bool {
        match self {
            Level::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
        }
    }
}

/// A kernel copy this CPU runs (made only for a supported [`Level`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Simd(Level);

impl Simd {
    /// The baseline copy, on every CPU.
    pub const SCALAR: Simd = Simd(Level::Scalar);

    /// Every level, narrowest first.
    const LEVELS: &[Level] = &[
        Level::Scalar,
        #[cfg(target_arch = "x86_64")]
        Level::Avx2,
        #[cfg(target_arch = "x86_64")]
        Level::Avx512,
    ];

    /// The copy for `level`, or `None` if this CPU cannot run it.
    pub fn new(level: Level) -> Option<Simd> {
        level.is_supported().then_some(Simd(level))
    }

    /// The widest copy this CPU runs.
    pub fn detect() -> Simd {
        Self::available().last().unwrap_or(Self::SCALAR)
    }

    /// Every copy this CPU runs, narrowest first (for tests comparing them).
    pub fn available() -> impl Iterator<Item = Simd> {
        Self::LEVELS.iter().filter_map(|&l| Self::new(l))
    }

    /// The instruction set of this copy (supported by this CPU).
    pub fn level(self) -> Level {
        self.0
    }
}

/// Defines `$name(simd, args…)` calling the `#[inline(always)]` function `$kernel(args…)`
/// through the copy compiled for `simd` (the arguments are passed through unchanged; const
/// generic parameters are forwarded).
///
/// ```
/// #[inline(always)]
/// fn add_kernel(a: &mut [f64], b: &[f64]) {
///     for (x, y) in a.iter_mut().zip(b) {
///         *x += *y;
///     }
/// }
/// coflyers_fastmath::multiversion! {
///     /// `a += b`, element-wise.
///     fn add(a: &mut [f64], b: &[f64]) => add_kernel
/// }
/// let mut a = [1.0, 2.0];
/// add(coflyers_fastmath::Simd::detect(), &mut a, &[0.5, 0.25]);
/// assert_eq!(a, [1.5, 2.25]);
/// ```
#[macro_export]
macro_rules! multiversion {
    ($(#[$doc:meta])* $vis:vis fn $name:ident $(<$(const $c:ident: $ct:ty),*>)? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $kernel:ident) => {
        $(#[$doc])*
        $vis fn $name $(<$(const $c: $ct),*>)? (simd: $crate::Simd, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2 $(<$(const $c: $ct),*>)? ($($arg: $ty),*) $(-> $ret)? {
                $kernel $(::<$($c),*>)? ($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512dq")]
            fn avx512 $(<$(const $c: $ct),*>)? ($($arg: $ty),*) $(-> $ret)? {
                $kernel $(::<$($c),*>)? ($($arg),*)
            }
            match simd.level() {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: a `Simd` of level Avx2 is only made when the CPU has AVX2.
                $crate::Level::Avx2 => unsafe { avx2 $(::<$($c),*>)? ($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: a `Simd` of level Avx512 is only made when the CPU has AVX-512 F and DQ.
                $crate::Level::Avx512 => unsafe { avx512 $(::<$($c),*>)? ($($arg),*) },
                $crate::Level::Scalar => $kernel $(::<$($c),*>)? ($($arg),*),
            }
        }
    };
}
