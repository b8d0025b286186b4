//! `coflyers-bridge-px4`: flies one fleet's PX4 vehicles in OFFBOARD over MAVLink and talks to
//! the commander over the fleet's link (the same program as `coflyers bridge px4`).

fn main() -> std::process::ExitCode {
    coflyers_bridge_runtime::main::<coflyers_bridge_px4::Px4Bridge>()
}
