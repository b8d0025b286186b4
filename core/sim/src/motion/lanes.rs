//! Four `f64` lanes, one per agent, so that the quadcopter code is written once per agent and
//! compiled into SIMD over four agents.
//!
//! Every operation is the plain IEEE operation per lane (no fused multiply-add, no
//! reassociation), so a vectorised build gives bit-for-bit the results of a scalar one.

use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// Agents per SIMD group.
pub const LANES: usize = 4;

/// Four lanes of `f64`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [f64; LANES]);

/// Four lane conditions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct M4(pub [bool; LANES]);

#[inline(always)]
fn map(a: F4, f: impl Fn(f64) -> f64) -> F4 {
    F4([f(a.0[0]), f(a.0[1]), f(a.0[2]), f(a.0[3])])
}

#[inline(always)]
fn zip(a: F4, b: F4, f: impl Fn(f64, f64) -> f64) -> F4 {
    F4([f(a.0[0], b.0[0]), f(a.0[1], b.0[1]), f(a.0[2], b.0[2]), f(a.0[3], b.0[3])])
}

#[inline(always)]
fn cmp(a: F4, b: F4, f: impl Fn(f64, f64) -> bool) -> M4 {
    M4([f(a.0[0], b.0[0]), f(a.0[1], b.0[1]), f(a.0[2], b.0[2]), f(a.0[3], b.0[3])])
}

impl F4 {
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
    pub fn select(m: M4, a: Self, b: Self) -> Self {
        let s = |k: usize| if m.0[k] { a.0[k] } else { b.0[k] };
        Self([s(0), s(1), s(2), s(3)])
    }

    /// `self` where `keep`, else 0 (a masked-out row).
    #[inline(always)]
    pub fn keep(self, keep: M4) -> Self {
        Self::select(keep, self, Self::ZERO)
    }

    /// Clamps to [lo, hi] by comparisons (a NaN lane stays NaN).
    #[inline(always)]
    pub fn clamp(self, lo: Self, hi: Self) -> Self {
        let x = Self::select(self.lt(lo), lo, self);
        Self::select(x.gt(hi), hi, x)
    }

    #[inline(always)]
    pub fn lt(self, o: Self) -> M4 {
        cmp(self, o, |a, b| a < b)
    }

    #[inline(always)]
    pub fn gt(self, o: Self) -> M4 {
        cmp(self, o, |a, b| a > b)
    }

    #[inline(always)]
    pub fn le(self, o: Self) -> M4 {
        cmp(self, o, |a, b| a <= b)
    }

    #[inline(always)]
    pub fn eq(self, o: Self) -> M4 {
        cmp(self, o, |a, b| a == b)
    }

    /// Lanes whose sign bit is set (including −0 and negative NaNs).
    #[inline(always)]
    pub fn sign_negative(self) -> M4 {
        M4(self.0.map(f64::is_sign_negative))
    }
}

impl M4 {
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        Self([self.0[0] | o.0[0], self.0[1] | o.0[1], self.0[2] | o.0[2], self.0[3] | o.0[3]])
    }

    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        Self([self.0[0] & o.0[0], self.0[1] & o.0[1], self.0[2] & o.0[2], self.0[3] & o.0[3]])
    }

    #[inline(always)]
    pub fn not(self) -> Self {
        Self([!self.0[0], !self.0[1], !self.0[2], !self.0[3]])
    }

    /// True if any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        (self.0[0] | self.0[1]) | (self.0[2] | self.0[3])
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                zip(self, o, |a, b| a $op b)
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                map(self, |a| a $op o)
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                map(o, |b| self $op b)
            }
        }
        impl $atr for F4 {
            #[inline(always)]
            fn $af(&mut self, o: F4) {
                *self = *self $op o;
            }
        }
    };
}

binop!(Add, add, AddAssign, add_assign, +);
binop!(Sub, sub, SubAssign, sub_assign, -);
binop!(Mul, mul, MulAssign, mul_assign, *);
binop!(Div, div, DivAssign, div_assign, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        map(self, |a| -a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_ops() {
        let a = F4([1.0, -2.0, 3.0, f64::NAN]);
        let b = F4::splat(2.0);
        assert_eq!((a + b).0[..3], [3.0, 0.0, 5.0]);
        assert_eq!((a * 2.0).0[..3], [2.0, -4.0, 6.0]);
        assert_eq!((1.0 - a).0[..3], [0.0, 3.0, -2.0]);
        let c = a.clamp(F4::splat(-1.0), F4::splat(2.5));
        assert_eq!(c.0[..3], [1.0, -1.0, 2.5]);
        assert!(c.0[3].is_nan(), "clamp keeps NaN");
        assert_eq!(a.lt(b), M4([true, true, false, false]));
        assert_eq!(F4::select(M4([true, false, true, false]), a, b).0[..3], [1.0, 2.0, 3.0]);
        assert_eq!(a.keep(M4([false, true, false, false])).0[..2], [0.0, -2.0]);
        assert!(F4([0.0, -0.0, 1.0, -1.0]).sign_negative() == M4([false, true, false, true]));
        assert!(M4([false, false, true, false]).any() && !M4::default().any());
    }
}
