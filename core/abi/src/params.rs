//! Declared parameters of a plugin: what hosts validate configs against and tuners search.

use crate::text::StrRef;

/// One scalar parameter, passed to `create` in declaration order.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ParamSpec {
    pub name: StrRef,
    /// SI unit, e.g. `"m"`, `"m/s"`, `"1"`.
    pub unit: StrRef,
    pub doc: StrRef,
    pub default: f64,
    /// Inclusive lower bound.
    pub lower: f64,
    /// Inclusive upper bound.
    pub upper: f64,
}

impl ParamSpec {
    /// A `const` constructor for plugin tables.
    pub const fn new(
        name: &'static str,
        unit: &'static str,
        default: f64,
        lower: f64,
        upper: f64,
        doc: &'static str,
    ) -> Self {
        Self {
            name: StrRef::new(name),
            unit: StrRef::new(unit),
            doc: StrRef::new(doc),
            default,
            lower,
            upper,
        }
    }

    /// True if `v` is finite and inside the declared bounds.
    pub fn accepts(&self, v: f64) -> bool {
        v.is_finite() && v >= self.lower && v <= self.upper
    }
}
