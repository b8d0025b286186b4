//! [`SimBridge`]: the virtual fleet as a bridge-runtime device (no sockets: the motion model
//! is advanced to each tick's time).

use std::path::PathBuf;

use anyhow::{Result, bail};
use coflyers_bridge_runtime::{Device, Now, OpenContext};
use coflyers_sim::scenario::{Override, load_file};
use coflyers_wire::fleet::BridgeKind;
use coflyers_wire::message::{DroneCommand, DroneState};

use crate::{BridgeOptions, VirtualFleet, VirtualFleetConfig};

/// The sim bridge's own arguments.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SimBridgeArgs {
    /// Scenario (motion model, parameters, initial positions); default: the fleet's
    /// `bridge_options.scenario`.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Start in the air at the scenario's initial heights instead of on the ground.
    #[arg(long)]
    pub airborne: bool,
    /// Scenario override `key=value` (repeatable), after the fleet's `bridge_options.set`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Virtual drones flown by a coflyers-sim motion model in real time.
pub struct SimBridge {
    fleet: VirtualFleet,
    describe: String,
}

impl SimBridge {
    /// The program name.
    pub const PROGRAM_NAME: &'static str = "coflyers-bridge-sim";

    /// The virtual fleet.
    pub fn fleet(&self) -> &VirtualFleet {
        &self.fleet
    }
}

impl Device for SimBridge {
    type Args = SimBridgeArgs;
    const PROGRAM: &'static str = Self::PROGRAM_NAME;
    const KIND: BridgeKind = BridgeKind::Sim;
    const STANDS_IN_FOR_ANY_KIND: bool = true;
    const OPTION_KEYS: &'static [&'static str] = crate::options::KEYS;

    fn open(ctx: &OpenContext<'_>, args: &SimBridgeArgs) -> Result<Self> {
        let entry = ctx.entry;
        let options = BridgeOptions::from_entry(entry, ctx.base_dir)?;
        let scenario_path = match (&args.scenario, &options.scenario) {
            (Some(p), _) => p.clone(),
            (None, Some(p)) => p.clone(),
            (None, None) => bail!(
                "no scenario: give --scenario or bridge_options.scenario ({})",
                entry.place("bridge_options")
            ),
        };
        let overrides = options
            .set
            .iter()
            .chain(&args.set)
            .map(|s| Override::parse(s))
            .collect::<Result<Vec<_>, _>>()?;
        let scenario = load_file(&scenario_path, &overrides)?;
        let mut config = VirtualFleetConfig::new(entry.drones.clone());
        config.airborne = args.airborne || options.airborne.unwrap_or(false);
        if let Some(x) = options.battery_flight_s {
            config.battery_flight_s = x;
        }
        let fleet = VirtualFleet::new(&scenario, &config, coflyers_wire::clock::monotonic_ns())?;
        let describe = format!(
            "{} virtual drones {:?}, {} from {}",
            fleet.drone_ids().len(),
            fleet.drone_ids(),
            scenario.motion_model_type.as_str(),
            scenario_path.display()
        );
        Ok(Self { fleet, describe })
    }

    fn drone_ids(&self) -> &[u32] {
        self.fleet.drone_ids()
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn apply(&mut self, command: &DroneCommand, _now: Now) {
        self.fleet.apply(command);
    }

    fn update(&mut self, now: Now) -> Result<()> {
        self.fleet.advance(now.monotonic_ns);
        Ok(())
    }

    fn publish(&mut self, now: Now, out: &mut [DroneState]) -> usize {
        self.fleet.states(out, now.unix_ns)
    }

    fn write_counters(&self, out: &mut String) {
        use std::fmt::Write;
        let (landed, flying, falling) = self.fleet.phase_counts();
        let c = self.fleet.counters();
        let _ = write!(
            out,
            " | sim landed {landed} flying {flying} falling {falling} battery-failsafe {} | cmds {} unknown {} invalid {} ignored {} unsupported {} | takeoffs {} landings {} skipped steps {}",
            self.fleet.failsafe_count(),
            c.commands,
            c.unknown_drone,
            c.invalid,
            c.ignored,
            c.unsupported,
            c.takeoffs,
            c.landings,
            c.skipped_steps,
        );
    }
}
