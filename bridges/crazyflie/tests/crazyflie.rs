//! The Crazyflie crate's tests: the CRTP codec, the emulator checked by cflib from PyPI, and
//! the bridge's sessions against the emulator over real UDP sockets.

mod common;

mod cflib;
mod codec;
mod drone;
mod options;
mod session;
