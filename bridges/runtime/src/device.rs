//! The contract between the runtime and one fleet's devices (the only code a bridge writes).

use std::io;
use std::os::fd::AsRawFd;
use std::path::Path;

use coflyers_wire::fleet::{BridgeKind, FleetEntry};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};
pub use mio::Token;

/// The clocks of one call: `CLOCK_MONOTONIC` for durations inside the process, UNIX time for
/// stamps on the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Now {
    /// `CLOCK_MONOTONIC`, ns.
    pub monotonic_ns: u64,
    /// UNIX epoch (`CLOCK_REALTIME`), ns.
    pub unix_ns: u64,
}

impl Now {
    /// Both clocks, read now.
    pub fn read() -> Self {
        Self {
            monotonic_ns: coflyers_wire::clock::monotonic_ns(),
            unix_ns: coflyers_wire::clock::unix_ns(),
        }
    }
}

/// What a device is opened with: its fleet (from the fleet file) and the settings the runtime
/// resolved.
#[derive(Clone, Copy, Debug)]
pub struct OpenContext<'a> {
    /// The fleet's entry (drones, link, `bridge_options`).
    pub entry: &'a FleetEntry,
    /// The fleet file's directory (relative paths in `bridge_options` are resolved against it).
    pub base_dir: &'a Path,
    /// The loop rate, Hz (already validated).
    pub rate_hz: f64,
    /// Fewer messages (`--quiet`): only warnings and errors.
    pub quiet: bool,
}

/// Hands out [`Token`]s and registers a device's sockets with the loop's `mio::Poll`, for
/// readable readiness. Readiness is edge-triggered: a device drains a ready socket until it
/// would block (or up to a bound, the next tick drains the rest).
pub struct Sources<'a> {
    registry: &'a mio::Registry,
    next: usize,
}

impl<'a> Sources<'a> {
    /// Tokens from `first` on.
    pub(crate) fn new(registry: &'a mio::Registry, first: usize) -> Self {
        Self {
            registry,
            next: first,
        }
    }

    /// Registers any mio source (e.g. a `mio::net::UdpSocket`); returns its token.
    pub fn register(&mut self, source: &mut impl mio::event::Source) -> io::Result<Token> {
        let token = Token(self.next);
        self.registry
            .register(source, token, mio::Interest::READABLE)
            .map_err(|e| {
                io::Error::new(e.kind(), format!("registering a socket with the loop: {e}"))
            })?;
        self.next += 1;
        Ok(token)
    }

    /// Registers a socket by its file descriptor (a `std::net::UdpSocket`, or a clone of the
    /// socket a library owns: the clone shares its readiness). The socket must outlive the
    /// loop.
    pub fn register_fd(&mut self, socket: &impl AsRawFd) -> io::Result<Token> {
        let fd = socket.as_raw_fd();
        self.register(&mut mio::unix::SourceFd(&fd))
    }
}

/// One fleet's devices, driven by [`crate::run`] through a fixed lifecycle in the spirit of
/// copper-rs tasks:
///
/// 1. [`Device::open`]: read `bridge_options`, open sockets (nothing flies yet);
/// 2. [`Device::register`]: register every socket with the loop's `mio::Poll`;
/// 3. [`Device::start`]: once, just before the first tick;
/// 4. every tick at an absolute deadline: [`Device::poll_inputs`] (drain every socket),
///    [`Device::apply`] for each command the commander sent, [`Device::hold`] /
///    [`Device::land`] from the silence watchdog or the stop policy, [`Device::update`]
///    (control, protocol traffic due now), [`Device::publish`] (the states the runtime sends);
///    between ticks, [`Device::on_ready`] when a registered socket becomes readable;
/// 5. [`Device::stop`]: once, after the stop policy has landed what flies (or gave up).
///
/// The runtime owns the commander-silence watchdog, `FLAG_FAILSAFE` for it, the stop policy,
/// the counters line and the link; a device keeps only its own failsafes (mocap loss, battery,
/// a vehicle's own). Calls in step 4 must not block or allocate.
pub trait Device: Sized {
    /// The bridge's own command-line arguments, flattened after [`crate::CommonArgs`].
    type Args: clap::Args + std::fmt::Debug + Clone + Send + Sync + 'static;
    /// The program name in messages, e.g. `coflyers-bridge-sim`.
    const PROGRAM: &'static str;
    /// The fleet kind (`bridge = "..."`) this bridge flies.
    const KIND: BridgeKind;
    /// The loop rate when neither the command line nor the fleet file gives one, Hz.
    const DEFAULT_RATE_HZ: f64 = 100.0;
    /// A bridge that may stand in for a fleet of any kind (the virtual fleet); others refuse
    /// a fleet of another kind.
    const STANDS_IN_FOR_ANY_KIND: bool = false;
    /// Keys of `[fleet.bridge_options]` the device reads (the runtime's own are
    /// [`crate::COMMON_KEYS`]); any other key is an error naming its place.
    const OPTION_KEYS: &'static [&'static str];

    /// Opens the fleet's devices.
    fn open(ctx: &OpenContext<'_>, args: &Self::Args) -> anyhow::Result<Self>;
    /// The drones served, in the order [`Device::publish`] writes them.
    fn drone_ids(&self) -> &[u32];
    /// One line for the start-up message (drones, addresses, mocap, ...).
    fn describe(&self) -> String;
    /// Registers every socket the device owns (default: none).
    fn register(&mut self, _sources: &mut Sources<'_>) -> io::Result<()> {
        Ok(())
    }
    /// Called once before the first tick.
    fn start(&mut self, _now: Now) -> anyhow::Result<()> {
        Ok(())
    }
    /// Drains every input (sockets, mocap) without blocking.
    fn poll_inputs(&mut self, _now: Now) -> anyhow::Result<()> {
        Ok(())
    }
    /// A registered socket became readable between ticks (default: [`Device::poll_inputs`]).
    fn on_ready(&mut self, _token: Token, now: Now) -> anyhow::Result<()> {
        self.poll_inputs(now)
    }
    /// One command the commander sent (for one of [`Device::drone_ids`]; any kind, NONE
    /// included; validity is the device's to check).
    fn apply(&mut self, command: &DroneCommand, now: Now);
    /// Holds `drone` where it is (the watchdog's silence hover). Default: a HOVER command.
    fn hold(&mut self, drone: u32, now: Now) {
        self.apply(&synthetic(drone, CommandKind::HOVER, now), now);
    }
    /// Lands `drone` (the watchdog's silence land, the stop policy). Default: LAND to 0 m.
    fn land(&mut self, drone: u32, now: Now) {
        self.apply(&synthetic(drone, CommandKind::LAND, now), now);
    }
    /// Control and protocol work due now, after this tick's commands.
    fn update(&mut self, _now: Now) -> anyhow::Result<()> {
        Ok(())
    }
    /// Writes the newest state of each drone into `out` (in [`Device::drone_ids`] order);
    /// returns how many. `FLAG_FLYING` must be set exactly while a drone is in the air (the
    /// watchdog and the stop policy read it: a landing is confirmed when it clears).
    fn publish(&mut self, now: Now, out: &mut [DroneState]) -> usize;
    /// Appends the device's counters to the counters line (e.g. `"; sdk replies 12"`).
    fn write_counters(&self, _out: &mut String) {}
    /// Called once when the loop ends.
    fn stop(&mut self, _now: Now) {}
}

/// A command the runtime itself issues for `drone` (zero payload, stamped now).
pub fn synthetic(drone: u32, kind: CommandKind, now: Now) -> DroneCommand {
    DroneCommand {
        drone,
        kind,
        tick: 0,
        stamp_ns: now.unix_ns,
        values: [0.0; 16],
    }
}
