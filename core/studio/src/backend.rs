//! What the studio needs from the program that embeds it: the plugins it links, how to build a
//! world, and how a finished run is written (the CLI's `sim` code, so a studio run directory
//! is the same as `coflyers sim`'s).

use std::path::{Path, PathBuf};

use coflyers_sim::scenario::Scenario;
use coflyers_sim::world::World;
use serde::Serialize;

/// One declared plugin parameter, for a form.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ParamInfo {
    pub name: String,
    pub unit: String,
    pub doc: String,
    pub default: f64,
    pub lower: f64,
    pub upper: f64,
}

impl From<&coflyers_abi::ParamSpec> for ParamInfo {
    /// The form's view of a declared parameter (one conversion for every backend).
    fn from(p: &coflyers_abi::ParamSpec) -> Self {
        // SAFETY: a ParamSpec's strings are 'static in the image that declared them, which its
        // caller keeps loaded (built-in plugins are linked in).
        let s = |r: &coflyers_abi::StrRef| unsafe { r.as_str() }.to_string();
        Self {
            name: s(&p.name),
            unit: s(&p.unit),
            doc: s(&p.doc),
            default: p.default,
            lower: p.lower,
            upper: p.upper,
        }
    }
}

/// A plugin the studio can fly.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PluginInfo {
    pub name: String,
    pub params: Vec<ParamInfo>,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RunEnd {
    Completed,
    Stopped { time_s: f64 },
    Fault(String),
}

/// The embedding program's side (implemented by `coflyers studio`).
pub trait Backend: Send + Sync + 'static {
    /// The plugins that can be flown, with their declared parameters.
    fn plugins(&self) -> Vec<PluginInfo>;
    /// Builds the world of `scenario` with its `swarm_algorithm_type` plugin; the message of an
    /// error is the one `coflyers sim` prints.
    fn build_world(&self, scenario: &Scenario) -> Result<World, String>;
    /// Writes the run directory under `out` as `coflyers sim` does; returns its path.
    fn write_run(
        &self,
        out: &Path,
        scenario: &Scenario,
        world: &World,
        wall_s: f64,
        end: &RunEnd,
    ) -> Result<PathBuf, String>;
}
