//! `coflyers-bridge-crazyflie`: flies the Crazyflies of one fleet (see the crate README).

fn main() -> std::process::ExitCode {
    coflyers_bridge_runtime::main::<coflyers_bridge_crazyflie::device::CrazyflieDevice>()
}
