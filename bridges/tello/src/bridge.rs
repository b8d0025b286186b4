//! [`TelloBridge`]: the fleet's Tellos (one shared SDK socket) and the NatNet client as a
//! bridge-runtime device; both sockets are registered with the runtime's `mio::Poll`.

use anyhow::{Context, Result};
use coflyers_bridge_runtime::{Device, Now, OpenContext, Sources};
use coflyers_mocap::{MocapSource, NatNetSource};
use coflyers_wire::fleet::BridgeKind;
use coflyers_wire::message::{DroneCommand, DroneState};
use tracing::{info, warn};

use crate::drone::Event;
use crate::fleet::TelloFleet;
use crate::resolve::{TelloBridgeArgs, resolve};
use crate::sdk::Outcome;

/// Tello EDUs over the text SDK under motion capture.
pub struct TelloBridge {
    fleet: TelloFleet,
    mocap: Option<NatNetSource>,
    ids: Vec<u32>,
    describe: String,
    mocap_errors: u64,
}

impl TelloBridge {
    /// The Tellos.
    pub fn fleet(&self) -> &TelloFleet {
        &self.fleet
    }

    fn report_events(&mut self) {
        for d in self.fleet.drones_mut() {
            let id = d.config().drone;
            while let Some(e) = d.take_event() {
                report(id, e);
            }
        }
    }
}

impl Device for TelloBridge {
    type Args = TelloBridgeArgs;
    const PROGRAM: &'static str = "coflyers-bridge-tello";
    const KIND: BridgeKind = BridgeKind::Tello;
    const OPTION_KEYS: &'static [&'static str] = crate::options::KEYS;

    fn open(ctx: &OpenContext<'_>, args: &TelloBridgeArgs) -> Result<Self> {
        let r = resolve(args, ctx.entry, ctx.base_dir, ctx.rate_hz)?;
        let fleet = TelloFleet::open(r.local, r.drones.clone())?;
        let mocap = match &r.natnet {
            Some(c) => Some(NatNetSource::connect(c.clone()).context("mocap")?),
            None => None,
        };
        let describe = format!(
            "{} Tellos {:?} at {:?} from {}, mocap {}",
            r.drones.len(),
            ctx.entry.drones,
            r.drones.iter().map(|d| d.tello_addr).collect::<Vec<_>>(),
            fleet.local_addr().map_or(r.local, |a| a),
            mocap.as_ref().map_or("none", |m| m.describe()),
        );
        Ok(Self {
            ids: r.drones.iter().map(|d| d.drone).collect(),
            fleet,
            mocap,
            describe,
            mocap_errors: 0,
        })
    }

    fn drone_ids(&self) -> &[u32] {
        &self.ids
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn register(&mut self, sources: &mut Sources<'_>) -> std::io::Result<()> {
        sources.register_fd(self.fleet.socket())?;
        if let Some(m) = &self.mocap {
            for s in m.sockets() {
                sources.register_fd(s)?;
            }
        }
        Ok(())
    }

    fn poll_inputs(&mut self, now: Now) -> Result<()> {
        self.fleet.receive(now.monotonic_ns)?;
        if let Some(m) = self.mocap.as_mut() {
            let fleet = &mut self.fleet;
            if let Err(e) = m.poll(now.monotonic_ns, &mut |s| fleet.on_mocap(s)) {
                self.mocap_errors += 1;
                if self.mocap_errors == 1 || self.mocap_errors.is_multiple_of(1000) {
                    warn!("mocap ({} errors): {e}", self.mocap_errors);
                }
            }
        }
        Ok(())
    }

    fn apply(&mut self, command: &DroneCommand, now: Now) {
        self.fleet.apply(command, now.monotonic_ns);
    }

    fn hold(&mut self, drone: u32, _now: Now) {
        if let Some(d) = self.fleet.drone_mut(drone) {
            d.silence_hold();
        }
    }

    fn land(&mut self, drone: u32, _now: Now) {
        if let Some(d) = self.fleet.drone_mut(drone) {
            d.silence_land();
        }
    }

    fn update(&mut self, now: Now) -> Result<()> {
        self.fleet.poll(now.monotonic_ns);
        self.report_events();
        Ok(())
    }

    fn publish(&mut self, now: Now, out: &mut [DroneState]) -> usize {
        let n = self.ids.len().min(out.len());
        self.fleet
            .states(now.monotonic_ns, now.unix_ns, &mut out[..n]);
        n
    }

    fn write_counters(&self, out: &mut String) {
        out.push_str(" | ");
        out.push_str(&summary(&self.fleet, self.mocap.as_ref()));
    }

    fn stop(&mut self, _now: Now) {
        self.report_events();
    }
}

fn report(drone: u32, e: Event) {
    match e {
        Event::Request(Outcome::Ok(r, _)) => info!("drone {drone}: `{}` ok", r.text()),
        Event::Request(Outcome::Error(r)) => warn!("drone {drone}: `{}` answered error", r.text()),
        Event::Request(Outcome::TimedOut(r)) => warn!(
            "drone {drone}: `{}` not answered (timed out after every attempt)",
            r.text()
        ),
        Event::Failsafe(f) => warn!("drone {drone}: failsafe: {}", f.name()),
        Event::Refused(k) => warn!(
            "drone {drone}: command `{}` is not flown by the Tello bridge (refused)",
            k.name()
        ),
        Event::Lost => warn!("drone {drone}: Tello not answering: reported lost"),
        Event::Found => info!("drone {drone}: Tello answering"),
        Event::Emergency => warn!("drone {drone}: emergency sent"),
    }
}

/// The fleet's counters (SDK traffic summed over the Tellos, the shared socket, the mocap
/// source): what was received, and what was dropped as garbage or foreign.
fn summary(fleet: &TelloFleet, mocap: Option<&NatNetSource>) -> String {
    let sock = fleet.stats();
    let mut sdk = crate::sdk::SdkStats::default();
    for d in fleet.drones() {
        let s = d.sdk_stats();
        sdk.states += s.states;
        sdk.replies += s.replies;
        sdk.rc_sent += s.rc_sent;
        sdk.retries += s.retries;
        sdk.garbled += s.garbled;
        sdk.unexpected_replies += s.unexpected_replies;
    }
    let mut line = format!(
        "tello: states {}, replies {}, rc {}, retries {}, garbled {}, unexpected replies {}, foreign {}",
        sdk.states,
        sdk.replies,
        sdk.rc_sent,
        sdk.retries,
        sdk.garbled,
        sdk.unexpected_replies,
        sock.foreign
    );
    if let Some(m) = mocap {
        let m = m.stats();
        line += &format!(
            "; mocap: frames {}, malformed {}, foreign {}, untracked {}, unmapped {}, invalid {}",
            m.frames, m.malformed, m.foreign, m.untracked, m.unmapped, m.invalid
        );
    }
    line
}
