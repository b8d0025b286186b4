#![doc = include_str!("../README.md")]

mod cli;
mod counters;
mod device;
mod run;
mod settings;
mod signals;
mod watchdog;

pub use cli::{BridgeArgs, init_tracing, main, run, run_process};
pub use counters::{COUNTERS_PERIOD_NS, Counters};
pub use device::{Device, Now, OpenContext, Sources, Token, synthetic};
pub use run::{Runtime, StopReport};
pub use settings::{
    COMMON_KEYS, CommonArgs, DEFAULT_SILENCE_HOVER_S, DEFAULT_SILENCE_LAND_S,
    DEFAULT_STOP_TIMEOUT_S, RATE_RANGE_HZ, Settings,
};
pub use signals::{FORCED_EXIT_CODE, StopSignal};
pub use watchdog::{Action, Watchdog};
