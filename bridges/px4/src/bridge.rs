//! [`Px4Bridge`]: one [`Vehicle`] MAVLink session per drone as a bridge-runtime device; every
//! vehicle's socket is registered with the runtime's `mio::Poll`.

use anyhow::{Context, Result};
use coflyers_bridge_runtime::{Device, Now, OpenContext, Sources};
use coflyers_wire::fleet::BridgeKind;
use coflyers_wire::message::{DroneCommand, DroneState};
use tracing::{error, info, warn};

use crate::options::Px4Options;
use crate::resolve::{Px4BridgeArgs, vehicle_configs};
use crate::vehicle::Vehicle;

/// PX4 vehicles (SITL or real) in OFFBOARD over MAVLink UDP.
pub struct Px4Bridge {
    vehicles: Vec<Vehicle>,
    ids: Vec<u32>,
    describe: String,
}

impl Px4Bridge {
    /// The vehicles, in the fleet's drone order.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    fn vehicle(&mut self, drone: u32) -> Option<&mut Vehicle> {
        self.vehicles.iter_mut().find(|v| v.config().drone == drone)
    }

    fn label(v: &Vehicle) -> String {
        format!(
            "vehicle {} ({}, sysid {})",
            v.config().drone,
            v.config().address,
            v.config().target_system
        )
    }
}

impl Device for Px4Bridge {
    type Args = Px4BridgeArgs;
    const PROGRAM: &'static str = "coflyers-bridge-px4";
    const KIND: BridgeKind = BridgeKind::Px4;
    const DEFAULT_RATE_HZ: f64 = 50.0;
    const OPTION_KEYS: &'static [&'static str] = crate::options::KEYS;

    fn open(ctx: &OpenContext<'_>, args: &Px4BridgeArgs) -> Result<Self> {
        let options = Px4Options::from_entry(ctx.entry)?;
        let configs = vehicle_configs(ctx.entry, args, &options, ctx.base_dir)?;
        let now = coflyers_wire::clock::monotonic_ns();
        let mut vehicles = Vec::with_capacity(configs.len());
        for c in configs {
            vehicles.push(Vehicle::open(c, now)?);
        }
        let describe = format!(
            "{} vehicles {:?} on {}{}",
            vehicles.len(),
            ctx.entry.drones,
            vehicles
                .iter()
                .map(|v| format!(
                    "{} (sysid {})",
                    v.config().address,
                    v.config().target_system
                ))
                .collect::<Vec<_>>()
                .join(", "),
            if vehicles.iter().any(|v| v.config().signing.is_some()) {
                ", MAVLink 2 signed"
            } else {
                ""
            },
        );
        Ok(Self {
            ids: vehicles.iter().map(|v| v.config().drone).collect(),
            vehicles,
            describe,
        })
    }

    fn drone_ids(&self) -> &[u32] {
        &self.ids
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn register(&mut self, sources: &mut Sources<'_>) -> std::io::Result<()> {
        for v in &self.vehicles {
            sources
                .register_fd(v.socket())
                .with_context(|| Self::label(v))
                .map_err(|e| std::io::Error::other(format!("{e:#}")))?;
        }
        Ok(())
    }

    fn poll_inputs(&mut self, now: Now) -> Result<()> {
        for v in &mut self.vehicles {
            v.receive(now.monotonic_ns);
        }
        Ok(())
    }

    fn apply(&mut self, command: &DroneCommand, now: Now) {
        if let Some(v) = self.vehicle(command.drone) {
            v.apply(command, now.monotonic_ns);
        }
    }

    fn hold(&mut self, drone: u32, now: Now) {
        if let Some(v) = self.vehicle(drone) {
            warn!("{}: commander silent: holding position", Self::label(v));
            v.hold(now.monotonic_ns);
        }
    }

    fn land(&mut self, drone: u32, now: Now) {
        if let Some(v) = self.vehicle(drone) {
            warn!("{}: landing", Self::label(v));
            v.land(now.monotonic_ns);
        }
    }

    fn update(&mut self, now: Now) -> Result<()> {
        for v in &mut self.vehicles {
            v.poll(now.monotonic_ns);
            match v.take_outcome() {
                Some(Err(e)) => error!("{e}"),
                Some(Ok(what)) => info!("vehicle {}: {what} done", v.config().drone),
                None => {}
            }
            while let Some(note) = v.take_note() {
                warn!("{}: {note}", Self::label(v));
            }
        }
        Ok(())
    }

    fn publish(&mut self, now: Now, out: &mut [DroneState]) -> usize {
        let n = self.vehicles.len().min(out.len());
        for (o, v) in out.iter_mut().zip(&self.vehicles) {
            *o = v.state_at(now.monotonic_ns);
        }
        n
    }
}
