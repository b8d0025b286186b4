//! The studio library through real sockets: the token rule, the API, a simulation streamed to
//! the end, and the GIF render decoded frame by frame.

mod api;
mod common;
mod render;
