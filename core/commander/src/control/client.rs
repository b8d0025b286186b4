//! The control client: one connection, one JSON-line request and response at a time.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::api::{Drones, FlightCommand, PluginRequest, Status};
use super::private_dir::{check_private_dir, check_socket_file};
use super::{ControlError, MAX_LINE_BYTES, Request, Response};

/// How long a call waits for its response by default (a swap loads a library first).
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(30);

/// A connection to a commander's control socket.
pub struct ControlClient {
    path: PathBuf,
    reader: BufReader<UnixStream>,
    writer: UnixStream,
    line: Vec<u8>,
}

impl ControlClient {
    /// Connects to the socket at `path`, with [`DEFAULT_TIMEOUT`] per call. Refuses a socket,
    /// or a socket directory, that another user owns or can write (it may not lead to our
    /// commander at all).
    pub fn connect(path: &Path) -> Result<Self, ControlError> {
        let io = |op| {
            let path = path.to_path_buf();
            move |source| ControlError::Io { path, op, source }
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            check_private_dir(dir)?;
        }
        let meta = std::fs::symlink_metadata(path).map_err(io("connect"))?;
        check_socket_file(path, &meta)?;
        let stream = UnixStream::connect(path).map_err(io("connect"))?;
        stream
            .set_read_timeout(Some(DEFAULT_TIMEOUT))
            .map_err(io("set timeout"))?;
        let writer = stream.try_clone().map_err(io("clone socket"))?;
        Ok(Self {
            path: path.to_path_buf(),
            reader: BufReader::new(stream),
            writer,
            line: Vec::new(),
        })
    }

    /// Changes how long a call waits for its response (`None`: forever).
    pub fn set_timeout(&mut self, timeout: Option<Duration>) -> Result<(), ControlError> {
        self.reader
            .get_ref()
            .set_read_timeout(timeout)
            .map_err(|source| ControlError::Io {
                path: self.path.clone(),
                op: "set timeout",
                source,
            })
    }

    /// Sends one request and waits for its response (which may say `ok: false`).
    pub fn call(&mut self, request: &Request) -> Result<Response, ControlError> {
        let mut bytes = serde_json::to_vec(request).map_err(|e| ControlError::BadResponse {
            path: self.path.clone(),
            message: format!("cannot encode request: {e}"),
        })?;
        bytes.push(b'\n');
        self.send_raw(&bytes)?;
        self.read_response()
    }

    /// Sends raw bytes as they are (for tools and tests of the protocol).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), ControlError> {
        self.writer
            .write_all(bytes)
            .map_err(|source| ControlError::Io {
                path: self.path.clone(),
                op: "send",
                source,
            })
    }

    /// Reads the next response line.
    pub fn read_response(&mut self) -> Result<Response, ControlError> {
        self.line.clear();
        let n = (&mut self.reader)
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut self.line)
            .map_err(|source| ControlError::Io {
                path: self.path.clone(),
                op: "receive",
                source,
            })?;
        if n == 0 || self.line.last() != Some(&b'\n') {
            return Err(ControlError::Closed {
                path: self.path.clone(),
            });
        }
        serde_json::from_slice(&self.line).map_err(|e| ControlError::BadResponse {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    fn result(&mut self, request: &Request) -> Result<serde_json::Value, ControlError> {
        let r = self.call(request)?;
        if r.ok {
            Ok(r.result.unwrap_or(serde_json::Value::Null))
        } else {
            Err(ControlError::Remote {
                path: self.path.clone(),
                message: r.error.unwrap_or_default(),
            })
        }
    }

    fn typed<T: serde::de::DeserializeOwned>(
        &mut self,
        request: &Request,
    ) -> Result<T, ControlError> {
        let v = self.result(request)?;
        serde_json::from_value(v).map_err(|e| ControlError::BadResponse {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// The commander's status.
    pub fn status(&mut self) -> Result<Status, ControlError> {
        self.typed(&Request::Status)
    }

    /// Swaps the plugin; returns the new generation.
    pub fn swap(&mut self, request: &PluginRequest) -> Result<u32, ControlError> {
        self.typed(&Request::Swap(request.clone()))
    }

    /// Sets parameters of the running plugin by name.
    pub fn set_params(&mut self, params: &[(String, f64)]) -> Result<(), ControlError> {
        self.result(&Request::SetParams {
            params: params.to_vec(),
        })
        .map(|_| ())
    }

    /// Sends a flight command to some drones.
    pub fn flight(&mut self, command: FlightCommand, drones: &Drones) -> Result<(), ControlError> {
        self.result(&Request::Flight {
            command,
            drones: drones.clone(),
        })
        .map(|_| ())
    }

    /// Asks the commander to stop.
    pub fn shutdown(&mut self) -> Result<(), ControlError> {
        self.result(&Request::Shutdown).map(|_| ())
    }
}
