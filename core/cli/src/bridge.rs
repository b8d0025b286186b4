//! `coflyers bridge <fleet kind>`: the bridge processes, built into the one binary so that a
//! fleet can be started without knowing where the bridge binaries live.

use anyhow::Result;
use clap::{Args, Subcommand};

/// Arguments of `coflyers bridge`.
#[derive(Args)]
pub struct BridgeArgs {
    #[command(subcommand)]
    pub kind: BridgeKind,
}

/// Which bridge.
#[derive(Subcommand)]
pub enum BridgeKind {
    /// Virtual drones flown by a coflyers-sim motion model in real time (= coflyers-bridge-sim).
    Sim(coflyers_bridge_sim::cli::SimBridgeArgs),
    /// PX4 vehicles (SITL or real) over MAVLink offboard (= coflyers-bridge-px4).
    Px4(coflyers_bridge_px4::cli::Px4BridgeArgs),
    /// Tello EDUs over the text SDK under motion capture (= coflyers-bridge-tello).
    Tello(coflyers_bridge_tello::cli::TelloBridgeArgs),
    /// Crazyflies over CRTP: Crazyradio or UDP (CrazySim) (= coflyers-bridge-crazyflie).
    Crazyflie(
        coflyers_bridge_runtime::BridgeArgs<coflyers_bridge_crazyflie::device::CrazyflieArgs>,
    ),
}

/// Runs the bridge until SIGINT / SIGTERM.
pub fn run(args: BridgeArgs) -> Result<()> {
    match args.kind {
        BridgeKind::Sim(a) => coflyers_bridge_sim::cli::run(&a),
        BridgeKind::Px4(a) => coflyers_bridge_px4::cli::run(&a),
        BridgeKind::Tello(a) => coflyers_bridge_tello::cli::run(&a),
        BridgeKind::Crazyflie(a) => {
            run_on_runtime::<coflyers_bridge_crazyflie::device::CrazyflieDevice>(&a)
        }
    }
}

/// A bridge built on coflyers-bridge-runtime, in this process.
fn run_on_runtime<D: coflyers_bridge_runtime::Device>(
    a: &coflyers_bridge_runtime::BridgeArgs<D::Args>,
) -> Result<()> {
    coflyers_bridge_runtime::init_tracing(a.common.quiet);
    let stop = coflyers_bridge_runtime::StopSignal::install()?;
    coflyers_bridge_runtime::run::<D>(a, &stop).map(|_| ())
}
