//! What crosses a process boundary between the commander and its bridges.
//!
//! * [`message`]: the plain, fixed-size state and command records every transport carries
//!   (ENU world frame, SI units, UNIX-epoch nanosecond stamps).
//! * [`link`]: one [`link::CommanderLink`] / [`link::BridgeLink`] pair of traits over every
//!   transport, so the commander cannot tell a shared-memory fleet from a UDP one.
//! * [`package`]: the original CoFlyers UDP package, byte-compatible, strictly validated.
//! * [`frame`]: our own framing for our bridges (postcard, sequence, timestamp, keyed MAC).
//! * [`udp`], [`shm`]: the transports (mio UDP, iceoryx2 publish-subscribe).
//! * [`fleet`]: the fleet file: which drone ids live behind which bridge, over which link.
//! * [`clock`]: the wall clock used for stamps on the wire, absolute-deadline sleeps.
//! * [`timer`]: the absolute-deadline periodic timer of the commander's and the bridges' loops.
//! * [`stop`]: the SIGINT / SIGTERM stop request of commander and bridge processes.

pub mod clock;
pub mod fleet;
pub mod frame;
pub mod link;
pub mod message;
pub mod package;
pub mod shm;
pub mod stop;
pub mod timer;
pub mod udp;
