//! The control plane: a Unix-socket server in the commander and the client `coflyers ctl` uses.
//!
//! The protocol is JSON lines: one request object per line, one response object per line.
//! ```text
//! {"op":"status"}
//! {"op":"swap","plugin":"template","params":[["v_flock",1.0]],"handover":false}
//! {"op":"set_params","params":[["v_flock",1.0]]}
//! {"op":"flight","command":"land","drones":"all"}       drones: "all" | {"ids":[1,2]}
//! {"op":"shutdown"}
//! → {"ok":true,"result":…}  |  {"ok":false,"error":"…"}
//! ```
//! `status` returns an [`api::Status`], `swap` the new plugin generation, the others `null`.

pub mod api;
pub mod client;
pub mod private_dir;
pub mod server;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use api::{Drones, FlightCommand, PluginRequest};

pub use client::ControlClient;
pub use server::ControlServer;

/// Version of the JSON protocol on the control socket (core/commander/docs/control-protocol.md),
/// reported in every `status` reply. Raised when a request or a reply changes incompatibly.
pub const PROTOCOL_VERSION: u32 = 1;

/// Longest request or response line accepted, bytes.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// One control request.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum Request {
    Status,
    Swap(PluginRequest),
    SetParams {
        params: Vec<(String, f64)>,
    },
    Flight {
        command: FlightCommand,
        drones: Drones,
    },
    Shutdown,
}

/// One control response.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Response {
    pub ok: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<serde_json::Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl Response {
    /// A success carrying `result`.
    pub fn ok(result: serde_json::Value) -> Self {
        Self {
            ok: true,
            result: Some(result),
            error: None,
        }
    }

    /// A failure with a message.
    pub fn error(message: impl Into<String>) -> Self {
        Self {
            ok: false,
            result: None,
            error: Some(message.into()),
        }
    }
}

/// A control-plane failure, naming the socket path.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error("{path}: {op}")]
    Io {
        path: PathBuf,
        op: &'static str,
        source: std::io::Error,
    },
    #[error("{path}: a live commander is already listening on this socket")]
    InUse { path: PathBuf },
    #[error("{path}: exists and is not a socket; refusing to replace it")]
    NotASocket { path: PathBuf },
    #[error("{path}: {reason}")]
    Unsafe { path: PathBuf, reason: String },
    #[error("{path}: bad response: {message}")]
    BadResponse { path: PathBuf, message: String },
    #[error("{path}: the commander closed the connection")]
    Closed { path: PathBuf },
    #[error("{path}: commander refused: {message}")]
    Remote { path: PathBuf, message: String },
}

/// The default socket of commander `name`: `$XDG_RUNTIME_DIR/coflyers/<name>.sock`, or
/// `/tmp/coflyers-<uid>/<name>.sock` when `XDG_RUNTIME_DIR` is unset or empty.
pub fn default_socket_path(name: &str) -> PathBuf {
    let dir = match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => Path::new(&d).join("coflyers"),
        _ => {
            // SAFETY: getuid has no preconditions and cannot fail.
            let uid = unsafe { libc::getuid() };
            PathBuf::from(format!("/tmp/coflyers-{uid}"))
        }
    };
    dir.join(format!("{name}.sock"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_parse_from_the_documented_lines() {
        let r: Request = serde_json::from_str(
            r#"{"op":"swap","plugin":"template","params":[["k",1.0]],"handover":false}"#,
        )
        .unwrap();
        assert_eq!(
            r,
            Request::Swap(PluginRequest {
                plugin: "template".into(),
                params: vec![("k".into(), 1.0)],
                handover: false
            })
        );
        let r: Request =
            serde_json::from_str(r#"{"op":"flight","command":"land","drones":"all"}"#).unwrap();
        assert_eq!(
            r,
            Request::Flight {
                command: FlightCommand::Land,
                drones: Drones::All
            }
        );
        let r: Request =
            serde_json::from_str(r#"{"op":"flight","command":"hover","drones":{"ids":[1,2]}}"#)
                .unwrap();
        assert_eq!(
            r,
            Request::Flight {
                command: FlightCommand::Hover,
                drones: Drones::Ids(vec![1, 2])
            }
        );
        let r: Request = serde_json::from_str(r#"{"op":"swap","plugin":"x"}"#).unwrap();
        assert!(matches!(r, Request::Swap(p) if p.params.is_empty() && !p.handover));
        let line = serde_json::to_string(&Request::Status).unwrap();
        assert_eq!(line, r#"{"op":"status"}"#);
    }
}
