//! One simulation as the lab's evaluation callback: scenario text + overrides + seed in,
//! averages out. Each call builds its own `World` (a world is single-threaded), so calls run
//! in parallel on rayon's threads; the built-in plugin vtables are `Sync`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use coflyers_lab::tune::ParamProblem;
use coflyers_sim::record::Averages;
use coflyers_sim::scenario::{ConfigError, Override, Scenario, load_str};
use coflyers_sim::world::World;

use crate::registry::Choice;
use crate::sim::build_world;

/// Motion steps between two looks at the stop request (Ctrl-C / SIGTERM).
pub const STOP_CHECK_STEPS: u64 = 1024;

/// Steps `world` to its end; a stop request ends it within [`STOP_CHECK_STEPS`] steps with an
/// error, so that a batch or a tuning run stops promptly (every later run fails at once).
pub fn run_interruptible(world: &mut World) -> Result<(), String> {
    if crate::interrupt::requested() {
        return Err("interrupted before the run".into());
    }
    while world.step().map_err(|e| e.to_string())? {
        if world.steps_done().is_multiple_of(STOP_CHECK_STEPS) && crate::interrupt::requested() {
            return Err(format!("interrupted at t = {} s", world.time_s()));
        }
    }
    Ok(())
}

/// A scenario read once, simulated many times.
pub struct Evaluator {
    path: PathBuf,
    text: String,
}

impl Evaluator {
    /// Reads the scenario at `path`.
    pub fn new(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the scenario", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            text,
        })
    }

    /// The scenario with `overrides` applied.
    pub fn load(&self, overrides: &[Override]) -> Result<Scenario, String> {
        load_str(&self.text, Some(&self.path), overrides).map_err(|e| e.to_string())
    }

    /// Runs the scenario with `overrides` and scenario seed `seed` (no trajectory recorded).
    pub fn evaluate(&self, overrides: &[Override], seed: u64) -> Result<Averages, String> {
        let mut all = overrides.to_vec();
        all.push(Override::new("seed", seed as i64));
        let scenario = self.load(&all)?;
        let plugin =
            Choice::resolve(&scenario.swarm_algorithm_type, None).map_err(|e| format!("{e:#}"))?;
        let mut world = build_world(&scenario, &plugin).map_err(|e| format!("{e:#}"))?;
        world.set_record_trajectory(false);
        run_interruptible(&mut world)?;
        Ok(world.averages())
    }

    /// Checks that `name` can take `value` on top of `base`: the scenario loads with it and,
    /// for a parameter of the scenario's plugin, the plugin declares it and its range holds it.
    pub fn check(&self, base: &[Override], name: &str, value: f64) -> Result<(), String> {
        let mut all = base.to_vec();
        all.push(Override::new(
            name,
            coflyers_lab::tune::place::number(value),
        ));
        let scenario = self.load(&all)?;
        let parts: Vec<&str> = name.split('.').collect();
        if parts.len() == 3 && parts[0] == "swarm" {
            if parts[1] != scenario.swarm_algorithm_type {
                return Err(format!(
                    "the scenario flies `{}`, so `{name}` has no effect",
                    scenario.swarm_algorithm_type
                ));
            }
            let plugin = Choice::resolve(parts[1], None).map_err(|e| format!("{e:#}"))?;
            coflyers_sim::world::plugin_values(&scenario, parts[1], &plugin.params())
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// [`Evaluator::check`] of a tuned parameter's bounds, naming the key that fails: the name
    /// (unknown setting, not a parameter of the scenario's plugin) or the bound.
    pub fn check_bounds(
        &self,
        base: &[Override],
        name: &str,
        lower: f64,
        upper: f64,
    ) -> Result<(), ParamProblem> {
        self.check_name(base, name, lower)
            .map_err(ParamProblem::Name)?;
        self.check(base, name, lower).map_err(ParamProblem::Lower)?;
        self.check(base, name, upper).map_err(ParamProblem::Upper)
    }

    /// Whether `name` is a setting of the scenario or a declared parameter of its plugin
    /// (`value` is any value to try it with).
    fn check_name(&self, base: &[Override], name: &str, value: f64) -> Result<(), String> {
        let parts: Vec<&str> = name.split('.').collect();
        if parts.len() == 3 && parts[0] == "swarm" {
            let scenario = self.load(base)?;
            if parts[1] != scenario.swarm_algorithm_type {
                return Err(format!(
                    "the scenario flies `{}`, so `{name}` has no effect",
                    scenario.swarm_algorithm_type
                ));
            }
            let plugin = Choice::resolve(parts[1], None).map_err(|e| format!("{e:#}"))?;
            let known: Vec<String> = plugin
                .params()
                .iter()
                .map(|p| {
                    // SAFETY: built-in plugin strings are 'static.
                    unsafe { p.name.as_str() }.to_string()
                })
                .collect();
            if !known.iter().any(|k| k == parts[2]) {
                return Err(format!(
                    "plugin `{}` has no parameter `{}` (it has: {})",
                    parts[1],
                    parts[2],
                    known.join(", ")
                ));
            }
            return Ok(());
        }
        let mut all = base.to_vec();
        all.push(Override::new(
            name,
            coflyers_lab::tune::place::number(value),
        ));
        match load_str(&self.text, Some(&self.path), &all) {
            Err(e @ ConfigError::Override { .. }) => Err(e.to_string()),
            _ => Ok(()),
        }
    }
}
