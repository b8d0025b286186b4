//! The Crazyflie fleet as a bridge-runtime [`Device`]: one [`Drone`] per URI, the NatNet
//! source feeding extpos, every UDP socket registered with the loop.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use coflyers_bridge_runtime::{Device, Now, OpenContext, Sources};
use coflyers_mocap::{MocapSource, NatNetSource};
use coflyers_wire::fleet::BridgeKind;
use coflyers_wire::message::DroneState;

use crate::drone::{Drone, DroneConfig};
use crate::options::{CrazyflieOptions, KEYS};
use crate::session::SessionConfig;
use crate::transport::{Transport, UdpTransport};

/// The Crazyflie bridge's own arguments.
#[derive(Args, Debug, Clone, Default)]
pub struct CrazyflieArgs {
    /// A Crazyflie URI per drone in ascending drone id (repeat; replaces `bridge_options.uris`).
    #[arg(long = "uri")]
    pub uris: Vec<String>,
}

/// Every Crazyflie of one fleet.
pub struct CrazyflieDevice {
    drones: Vec<Drone<Box<dyn Transport>>>,
    ids: Vec<u32>,
    mocap: Option<NatNetSource>,
    description: String,
    /// `Instant` at monotonic ns `base_ns` (both clocks are CLOCK_MONOTONIC).
    base: (Instant, u64),
    #[cfg(feature = "radio")]
    _hub: Option<std::sync::Arc<crate::radio::RadioHub>>,
}

fn open_udp(uri: &str) -> Result<Box<dyn Transport>> {
    let addr = uri
        .trim_start_matches("udp://")
        .parse()
        .with_context(|| format!("`{uri}`: want udp://IP:PORT"))?;
    Ok(Box::new(UdpTransport::open(addr)?))
}

impl CrazyflieDevice {
    fn instant(&self, now: Now) -> Instant {
        self.base.0 + Duration::from_nanos(now.monotonic_ns.saturating_sub(self.base.1))
    }

    fn configs(o: &CrazyflieOptions, ids: &[u32]) -> Vec<DroneConfig> {
        let mut params = Vec::new();
        if let Some(e) = o.estimator {
            params.push(("stabilizer.estimator".to_string(), e as f64));
        }
        if let Some(c) = o.controller {
            params.push(("stabilizer.controller".to_string(), c as f64));
        }
        if let Some(s) = o.extpos_std_m {
            params.push(("locSrv.extPosStdDev".to_string(), s));
        }
        ids.iter()
            .map(|&id| DroneConfig {
                session: SessionConfig {
                    cache_dir: o.toc_cache.clone(),
                    params: params.clone(),
                    state_period_ms: (1000.0 / o.state_rate_hz).round() as u16,
                    phase_timeout: Duration::from_secs_f64(o.connect_timeout_s),
                    ..SessionConfig::default()
                },
                takeoff_speed_mps: o.takeoff_speed_mps,
                land_speed_mps: o.land_speed_mps,
                mocap_land_s: o.natnet.as_ref().map(|_| o.mocap_land_s),
                extpose: o.extpose,
                link_lost_s: o.link_lost_s,
                battery_land_v: o.battery_land_v,
                battery_samples: o.battery_samples,
                ..DroneConfig::new(id)
            })
            .collect()
    }
}

impl Device for CrazyflieDevice {
    type Args = CrazyflieArgs;
    const PROGRAM: &'static str = "coflyers-bridge-crazyflie";
    const KIND: BridgeKind = BridgeKind::Crazyflie;
    const DEFAULT_RATE_HZ: f64 = 100.0;
    const OPTION_KEYS: &'static [&'static str] = KEYS;

    fn open(ctx: &OpenContext<'_>, args: &Self::Args) -> Result<Self> {
        let o = CrazyflieOptions::from_entry(ctx.entry, ctx.base_dir, &args.uris, Self::PROGRAM)?;
        let ids = ctx.entry.drones.clone();
        let now = Instant::now();
        #[cfg(feature = "radio")]
        let mut hub = None;
        let mut drones = Vec::new();
        for (cfg, uri) in Self::configs(&o, &ids).into_iter().zip(&o.uris) {
            let link: Box<dyn Transport> = if uri.starts_with("udp://") {
                open_udp(uri)?
            } else {
                #[cfg(feature = "radio")]
                {
                    let h = match &hub {
                        Some(h) => std::sync::Arc::clone(h),
                        None => {
                            let h = crate::radio::RadioHub::new()?;
                            hub = Some(h.clone());
                            h
                        }
                    };
                    Box::new(h.open(uri, cfg.session.phase_timeout)?)
                }
                #[cfg(not(feature = "radio"))]
                anyhow::bail!(
                    "`{uri}`: this build has no Crazyradio support (build with --features radio)"
                )
            };
            drones.push(Drone::new(cfg, link, now));
        }
        let mocap = match &o.natnet {
            Some(c) => Some(NatNetSource::connect(c.clone())?),
            None => None,
        };
        let description = format!(
            "{} Crazyflies ({}), mocap {}",
            ids.len(),
            o.uris.join(", "),
            mocap.as_ref().map_or("none", |m| m.describe())
        );
        Ok(CrazyflieDevice {
            drones,
            ids,
            mocap,
            description,
            base: (now, coflyers_wire::clock::monotonic_ns()),
            #[cfg(feature = "radio")]
            _hub: hub,
        })
    }

    fn drone_ids(&self) -> &[u32] {
        &self.ids
    }

    fn describe(&self) -> String {
        self.description.clone()
    }

    fn register(&mut self, sources: &mut Sources<'_>) -> std::io::Result<()> {
        for d in &self.drones {
            if let Some(fd) = d.session().link().raw_fd() {
                sources.register(&mut mio::unix::SourceFd(&fd))?;
            }
        }
        Ok(())
    }

    fn poll_inputs(&mut self, now: Now) -> Result<()> {
        let t = self.instant(now);
        for d in &mut self.drones {
            d.poll_inputs(t);
        }
        if let Some(m) = &mut self.mocap {
            let drones = &mut self.drones;
            m.poll(now.monotonic_ns, &mut |s| {
                if let Some(d) = drones.iter_mut().find(|d| d.id() == s.drone) {
                    d.on_mocap(s, t);
                }
            })?;
        }
        Ok(())
    }

    fn apply(&mut self, command: &coflyers_wire::message::DroneCommand, now: Now) {
        let t = self.instant(now);
        if let Some(d) = self.drones.iter_mut().find(|d| d.id() == command.drone) {
            d.apply(command, t);
        }
    }

    fn update(&mut self, now: Now) -> Result<()> {
        let t = self.instant(now);
        for d in &mut self.drones {
            d.update(t);
        }
        Ok(())
    }

    fn publish(&mut self, now: Now, out: &mut [DroneState]) -> usize {
        let t = self.instant(now);
        let n = self.drones.len().min(out.len());
        for (o, d) in out.iter_mut().zip(&self.drones) {
            *o = d.publish(t, now.unix_ns);
        }
        n
    }

    fn write_counters(&self, out: &mut String) {
        use std::fmt::Write;
        for d in &self.drones {
            let s = d.session().counters();
            let c = d.counters();
            let _ = write!(
                out,
                "; cf{} rx {} tx {} setpoints {} extpos {} garbage {} foreign {} malformed {} bad_log {} ignored {} unsupported {}",
                d.id(),
                s.rx,
                s.tx,
                c.setpoints,
                c.extpos,
                s.garbage,
                s.foreign,
                s.malformed,
                s.bad_log,
                c.ignored,
                c.unsupported
            );
        }
        if let Some(m) = &self.mocap {
            let st = m.stats();
            let _ = write!(
                out,
                "; mocap frames {} malformed {} foreign {}",
                st.frames, st.malformed, st.foreign
            );
        }
    }
}
