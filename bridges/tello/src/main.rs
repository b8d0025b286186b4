//! `coflyers-bridge-tello`: flies one fleet's Tello EDUs over the text SDK under motion capture
//! and talks to the commander over the fleet's link (the same program as `coflyers bridge tello`).

fn main() -> std::process::ExitCode {
    coflyers_bridge_runtime::main::<coflyers_bridge_tello::TelloBridge>()
}
