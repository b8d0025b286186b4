//! Writing a resolved scenario back as TOML.

use super::{Scenario, ranges};

impl Scenario {
    /// The resolved scenario as TOML: every default filled in and every expression replaced by
    /// its value, so that loading the text gives back an equal scenario (apart from `origin`).
    ///
    /// # Panics
    /// If `seed` exceeds `i64::MAX` (TOML integers are 64-bit signed); a loaded scenario never
    /// does.
    pub fn to_toml_string(&self) -> String {
        let mut table = toml::Table::try_from(self).expect("a scenario serializes to TOML");
        ranges::put_empty(self, &mut table);
        let body = toml::to_string(&table).expect("a TOML table serializes");
        format!("# Resolved scenario: defaults filled in, expressions evaluated.\n\n{body}")
    }
}
