//! `coflyers-bridge-sim`: flies one fleet's virtual drones in real time and talks to the
//! commander over the fleet's link (the same program as `coflyers bridge sim`).

fn main() -> std::process::ExitCode {
    coflyers_bridge_runtime::main::<coflyers_bridge_sim::SimBridge>()
}
