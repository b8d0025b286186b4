//! `coflyers bridge <fleet kind>`: the bridge processes, built into the one binary so that a
//! fleet can be started without knowing where the bridge binaries live. Each runs on
//! `coflyers-bridge-runtime`; a new bridge is one line in the list below.

use std::process::ExitCode;

use clap::{Args, Subcommand};
use coflyers_bridge_runtime::{BridgeArgs as Common, Device, run_process};

/// Arguments of `coflyers bridge`.
#[derive(Args)]
pub struct BridgeArgs {
    #[command(subcommand)]
    pub kind: BridgeKind,
}

/// The registration list: `Variant => device type`, with its one-line help.
macro_rules! bridges {
    ($($(#[doc = $doc:literal])* $variant:ident => $device:ty,)*) => {
        /// Which bridge.
        #[derive(Subcommand)]
        pub enum BridgeKind {
            $($(#[doc = $doc])* $variant(Common<<$device as Device>::Args>),)*
        }

        /// Runs the bridge until SIGINT / SIGTERM (then it lands what flies).
        pub fn run(args: BridgeArgs) -> ExitCode {
            match args.kind {
                $(BridgeKind::$variant(a) => run_process::<$device>(&a),)*
            }
        }
    };
}

bridges! {
    /// Virtual drones flown by a coflyers-sim motion model in real time (= coflyers-bridge-sim).
    Sim => coflyers_bridge_sim::SimBridge,
    /// PX4 vehicles (SITL or real) over MAVLink offboard (= coflyers-bridge-px4).
    Px4 => coflyers_bridge_px4::Px4Bridge,
    /// Tello EDUs over the text SDK under motion capture (= coflyers-bridge-tello).
    Tello => coflyers_bridge_tello::TelloBridge,
    /// Crazyflies over CRTP: Crazyradio or UDP (CrazySim) (= coflyers-bridge-crazyflie).
    Crazyflie => coflyers_bridge_crazyflie::device::CrazyflieDevice,
}
