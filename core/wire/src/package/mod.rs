//! The original CoFlyers UDP package (spec §1): codec, per-drone ports, and links that an unmodified CoFlyers bridge can talk to.
//!
//! * [`codec`]: byte-exact, strictly validated encode / decode of one package.
//! * [`convert`]: packages to and from [`crate::message`] records, with per-link units.
//! * [`ports`]: the original's per-drone port formulas with configurable bases.
//! * [`link`]: [`CoflyersCommanderLink`] and [`CoflyersBridgeLink`] over mio UDP.
//! * [`window`]: the replay rule (sequence window anchored on the newest accepted package,
//!   its timestamp, resynchronisation on consistent evidence) and its limits.

pub mod codec;
pub mod convert;
pub mod link;
pub mod ports;
pub mod window;

pub use codec::{Component, MessageType, Package, PackageError, decode, encode};
pub use convert::{AngleUnit, BatteryUnit, ConvertError, Units};
pub use link::{CoflyersBridgeLink, CoflyersCommanderLink, CoflyersUdpConfig};
pub use ports::{PortError, PortPlan};
