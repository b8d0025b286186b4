//! The space distances are measured in: 2-D or 3-D, optionally periodic per axis.

use coflyers_abi::ArenaView;

/// How offsets and distances are measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Space {
    /// 2 (x, y only; z offsets are 0) or 3.
    dims: usize,
    /// Period per axis, m; 0 means the axis does not wrap.
    period_m: [f64; 3],
}

impl Space {
    /// Horizontal distances (x, y), no wrapping.
    pub const PLANAR: Space = Space {
        dims: 2,
        period_m: [0.0; 3],
    };
    /// 3-D distances, no wrapping.
    pub const SPATIAL: Space = Space {
        dims: 3,
        period_m: [0.0; 3],
    };

    /// [`Space::PLANAR`] for `dims == 2`, else [`Space::SPATIAL`].
    pub fn with_dims(dims: usize) -> Space {
        if dims == 2 {
            Self::PLANAR
        } else {
            Self::SPATIAL
        }
    }

    /// The same space with minimum-image offsets on the arena's periodic axes (period = range
    /// length, m). Axes with an empty or non-finite range do not wrap.
    pub fn periodic_in(self, arena: &ArenaView) -> Space {
        let mut period_m = [0.0; 3];
        for (k, p) in period_m.iter_mut().enumerate() {
            let len = arena.max_m[k] - arena.min_m[k];
            if arena.periodic_axes & (1 << k) != 0 && len.is_finite() && len > 0.0 {
                *p = len;
            }
        }
        Space { period_m, ..self }
    }

    /// True if some axis wraps.
    pub fn is_periodic(&self) -> bool {
        self.period_m.iter().any(|&p| p > 0.0)
    }

    /// Number of dimensions measured (2 or 3).
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// The vector from `from` to `to`, m: components beyond `dims` are 0 and periodic axes
    /// take the nearest image (`d − L·round(d/L)`).
    #[inline]
    pub fn offset(&self, from: [f64; 3], to: [f64; 3]) -> [f64; 3] {
        let mut d = [0.0; 3];
        for k in 0..self.dims {
            let mut x = to[k] - from[k];
            let l = self.period_m[k];
            if l > 0.0 {
                x -= l * (x / l).round();
            }
            d[k] = x;
        }
        d
    }

    /// Euclidean distance from `a` to `b`, m: `sqrt(dx² + dy² [+ dz²])`.
    #[inline]
    pub fn distance(&self, a: [f64; 3], b: [f64; 3]) -> f64 {
        norm(self.offset(a, b))
    }
}

/// Euclidean length of `v`.
#[inline]
pub(crate) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
