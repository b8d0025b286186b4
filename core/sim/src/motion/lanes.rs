//! [`LANES`] `f64` lanes, one per agent, so that the quadcopter code is written once per agent
//! and compiled into SIMD over a group of agents.
//!
//! Every operation is the plain IEEE operation per lane (no fused multiply-add, no
//! reassociation), so a vectorised build gives bit-for-bit the results of a scalar one. Sixteen
//! lanes are two AVX-512 or four AVX2 registers per value: the independent registers hide the
//! latency of the long dependency chains (division, square root, polynomials).

use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// Agents per SIMD group.
pub const LANES: usize = 16;

/// One `f64` per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Wide(pub [f64; LANES]);

/// One condition per lane.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WideMask(pub [bool; LANES]);

impl Default for Wide {
    fn default() -> Self {
        Self::ZERO
    }
}

#[inline(always)]
fn map(a: Wide, f: impl Fn(f64) -> f64) -> Wide {
    Wide(std::array::from_fn(|k| f(a.0[k])))
}

#[inline(always)]
fn zip(a: Wide, b: Wide, f: impl Fn(f64, f64) -> f64) -> Wide {
    Wide(std::array::from_fn(|k| f(a.0[k], b.0[k])))
}

#[inline(always)]
fn cmp(a: Wide, b: Wide, f: impl Fn(f64, f64) -> bool) -> WideMask {
    WideMask(std::array::from_fn(|k| f(a.0[k], b.0[k])))
}

impl Wide {
    pub const ZERO: Self = Self([0.0; LANES]);
    pub const ONE: Self = Self([1.0; LANES]);

    /// The same value in every lane.
    #[inline(always)]
    pub const fn splat(x: f64) -> Self {
        Self([x; LANES])
    }

    #[inline(always)]
    pub fn sqrt(self) -> Self {
        map(self, f64::sqrt)
    }

    #[inline(always)]
    pub fn abs(self) -> Self {
        map(self, f64::abs)
    }

    /// `self` with the sign bit of `sign`.
    #[inline(always)]
    pub fn copysign(self, sign: Self) -> Self {
        zip(self, sign, f64::copysign)
    }

    /// Lane-wise `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(m: WideMask, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|k| if m.0[k] { a.0[k] } else { b.0[k] }))
    }

    /// `self` where `keep`, else 0 (a masked-out row).
    #[inline(always)]
    pub fn keep(self, keep: WideMask) -> Self {
        Self::select(keep, self, Self::ZERO)
    }

    /// MATLAB's `min(max(x, lo), hi)`: a NaN lane gives `lo` (MATLAB's max ignores NaN).
    #[inline(always)]
    pub fn clamp(self, lo: Self, hi: Self) -> Self {
        let x = Self::select(self.gt(lo), self, lo);
        Self::select(x.lt(hi), x, hi)
    }

    #[inline(always)]
    pub fn lt(self, o: Self) -> WideMask {
        cmp(self, o, |a, b| a < b)
    }

    #[inline(always)]
    pub fn gt(self, o: Self) -> WideMask {
        cmp(self, o, |a, b| a > b)
    }

    #[inline(always)]
    pub fn le(self, o: Self) -> WideMask {
        cmp(self, o, |a, b| a <= b)
    }

    #[inline(always)]
    pub fn eq(self, o: Self) -> WideMask {
        cmp(self, o, |a, b| a == b)
    }

    /// Lanes whose sign bit is set (including −0 and negative NaNs).
    #[inline(always)]
    pub fn sign_negative(self) -> WideMask {
        WideMask(self.0.map(f64::is_sign_negative))
    }
}

impl WideMask {
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        Self(std::array::from_fn(|k| self.0[k] | o.0[k]))
    }

    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        Self(std::array::from_fn(|k| self.0[k] & o.0[k]))
    }

    #[inline(always)]
    pub fn not(self) -> Self {
        Self(self.0.map(|b| !b))
    }

    /// True if every lane is set.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().fold(true, |a, &b| a & b)
    }

    /// True if any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(false, |a, &b| a | b)
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for Wide {
            type Output = Wide;
            #[inline(always)]
            fn $f(self, o: Wide) -> Wide {
                zip(self, o, |a, b| a $op b)
            }
        }
        impl $tr<f64> for Wide {
            type Output = Wide;
            #[inline(always)]
            fn $f(self, o: f64) -> Wide {
                map(self, |a| a $op o)
            }
        }
        impl $tr<Wide> for f64 {
            type Output = Wide;
            #[inline(always)]
            fn $f(self, o: Wide) -> Wide {
                map(o, |b| self $op b)
            }
        }
        impl $atr for Wide {
            #[inline(always)]
            fn $af(&mut self, o: Wide) {
                *self = *self $op o;
            }
        }
    };
}

binop!(Add, add, AddAssign, add_assign, +);
binop!(Sub, sub, SubAssign, sub_assign, -);
binop!(Mul, mul, MulAssign, mul_assign, *);
binop!(Div, div, DivAssign, div_assign, /);

impl Neg for Wide {
    type Output = Wide;
    #[inline(always)]
    fn neg(self) -> Wide {
        map(self, |a| -a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(v: [f64; 4]) -> Wide {
        let mut x = Wide::ZERO;
        x.0[..4].copy_from_slice(&v);
        x
    }

    fn m(v: [bool; 4]) -> WideMask {
        let mut x = WideMask::default();
        x.0[..4].copy_from_slice(&v);
        x
    }

    #[test]
    fn lane_ops() {
        let a = w([1.0, -2.0, 3.0, f64::NAN]);
        let b = Wide::splat(2.0);
        assert_eq!((a + b).0[..3], [3.0, 0.0, 5.0]);
        assert_eq!((a * 2.0).0[..3], [2.0, -4.0, 6.0]);
        assert_eq!((1.0 - a).0[..3], [0.0, 3.0, -2.0]);
        let c = a.clamp(Wide::splat(-1.0), Wide::splat(2.5));
        assert_eq!(c.0[..4], [1.0, -1.0, 2.5, -1.0], "NaN → lo, as MATLAB's min(max(·))");
        assert_eq!(a.lt(b).0[..4], [true, true, false, false]);
        assert_eq!(Wide::select(m([true, false, true, false]), a, b).0[..3], [1.0, 2.0, 3.0]);
        assert_eq!(a.keep(m([false, true, false, false])).0[..2], [0.0, -2.0]);
        assert_eq!(w([0.0, -0.0, 1.0, -1.0]).sign_negative().0[..4], [false, true, false, true]);
        assert!(m([false, false, true, false]).any() && !WideMask::default().any());
        assert!(WideMask([true; LANES]).all() && !m([true; 4]).all());
    }
}
