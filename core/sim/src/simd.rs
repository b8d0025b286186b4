//! Which compiled copy of a vector kernel runs on this CPU.
//!
//! The per-step kernels of the world (motion, random blocks, metrics) are plain scalar loops
//! compiled three times: for any x86_64 / other CPU, with AVX2 and with AVX-512F enabled. The
//! compiler vectorises the enabled copies; every copy performs the same IEEE operations (no
//! fused multiply-add, no reassociation), so all give the same bits. Tests run each copy the CPU
//! supports against the scalar one.

/// A kernel copy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Simd {
    /// The baseline target (SSE2 on x86_64, NEON or none elsewhere).
    Scalar,
    /// Compiled with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// Compiled with AVX-512F enabled.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Simd {
    /// The widest copy this CPU runs.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Scalar
    }

    /// Every copy this CPU runs (for tests comparing them).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Self> {
        let mut v = vec![Self::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(Self::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(Self::Avx512);
            }
        }
        v
    }
}

/// Defines `$name` calling the `#[inline(always)]` kernel `$kernel` through the copy compiled
/// for `simd` (the arguments are passed through unchanged).
macro_rules! multiversion {
    ($(#[$doc:meta])* $vis:vis fn $name:ident $(<$(const $c:ident: $ct:ty),*>)? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $kernel:ident) => {
        $(#[$doc])*
        $vis fn $name $(<$(const $c: $ct),*>)? (simd: $crate::simd::Simd, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2 $(<$(const $c: $ct),*>)? ($($arg: $ty),*) $(-> $ret)? {
                $kernel $(::<$($c),*>)? ($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            fn avx512 $(<$(const $c: $ct),*>)? ($($arg: $ty),*) $(-> $ret)? {
                $kernel $(::<$($c),*>)? ($($arg),*)
            }
            match simd {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Simd::Avx2` is only made when the CPU has AVX2.
                $crate::simd::Simd::Avx2 => unsafe { avx2 $(::<$($c),*>)? ($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Simd::Avx512` is only made when the CPU has AVX-512F.
                $crate::simd::Simd::Avx512 => unsafe { avx512 $(::<$($c),*>)? ($($arg),*) },
                $crate::simd::Simd::Scalar => $kernel $(::<$($c),*>)? ($($arg),*),
            }
        }
    };
}
pub(crate) use multiversion;
