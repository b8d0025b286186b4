//! The control server: an accept thread on a Unix socket and one thread per client (at most
//! [`MAX_CLIENTS`] at once, each closed after [`IDLE_TIMEOUT`] without a request), each
//! reading JSON-line requests and answering them through a [`ControlApi`].
//!
//! A malformed request gets an error response naming what is wrong; it never stops the
//! server. The socket's directory must be private (see [`super::private_dir`]: created 0700,
//! an existing one owned by us and writable by nobody else); the socket file is made mode
//! 0600; a stale socket of ours left by a dead process is replaced, a live one is refused.
//! The accept thread waits in `poll` on the listener and a wake-up pipe, so shutdown never
//! depends on the socket file still being there.

use std::fs;
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{Value, json};

use super::api::ControlApi;
use super::private_dir::{check_socket_file, ensure_private_dir};
use super::{ControlError, MAX_LINE_BYTES, Request, Response};

/// Most control connections served at once; one more is answered with an error and closed.
pub const MAX_CLIENTS: usize = 32;

/// A connection that sends no request for this long is closed (so idle clients cannot hold
/// every slot for ever).
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(60);

/// A running control server. Dropping it (or [`ControlServer::shutdown`]) stops every thread
/// and removes the socket file.
pub struct ControlServer {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    /// Written to wake the accept thread's `poll`.
    waker: UnixStream,
    accept: Option<JoinHandle<()>>,
    clients: Arc<Mutex<Vec<Client>>>,
}

struct Client {
    stream: UnixStream,
    thread: JoinHandle<()>,
}

fn io_err(path: &Path, op: &'static str) -> impl FnOnce(std::io::Error) -> ControlError {
    let path = path.to_path_buf();
    move |source| ControlError::Io { path, op, source }
}

/// Clears the way for binding `path`: refuses a live server, a non-socket or a socket that is
/// not ours; removes a stale socket of ours.
fn clear_socket_path(path: &Path) -> Result<(), ControlError> {
    match fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_socket() => {
            check_socket_file(path, &meta)?;
            match UnixStream::connect(path) {
                Ok(_) => Err(ControlError::InUse {
                    path: path.to_path_buf(),
                }),
                Err(_) => fs::remove_file(path).map_err(io_err(path, "remove stale socket")),
            }
        }
        Ok(_) => Err(ControlError::NotASocket {
            path: path.to_path_buf(),
        }),
        Err(e) if e.kind() == ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io_err(path, "inspect socket path")(e)),
    }
}

impl ControlServer {
    /// Binds `path` (creating its directory with mode 0700 if missing, refusing one that is
    /// not private) and starts serving `api`. Fails naming the path if a live server holds it,
    /// it is not a socket, or it or its directory belongs to someone else.
    pub fn bind(path: &Path, api: Arc<dyn ControlApi>) -> Result<Self, ControlError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            ensure_private_dir(dir)?;
        }
        clear_socket_path(path)?;
        let listener = UnixListener::bind(path).map_err(io_err(path, "bind"))?;
        fs::set_permissions(path, fs::Permissions::from_mode(0o600))
            .map_err(io_err(path, "chmod 0600"))?;
        listener
            .set_nonblocking(true)
            .map_err(io_err(path, "make the listener non-blocking"))?;
        let (waker, woken) = UnixStream::pair().map_err(io_err(path, "create wake-up pair"))?;
        let stop = Arc::new(AtomicBool::new(false));
        let clients: Arc<Mutex<Vec<Client>>> = Arc::new(Mutex::new(Vec::new()));
        let accept = {
            let (stop, clients) = (stop.clone(), clients.clone());
            std::thread::Builder::new()
                .name("control-accept".into())
                .spawn(move || accept_loop(listener, woken, api, stop, clients))
                .map_err(io_err(path, "spawn accept thread"))?
        };
        Ok(Self {
            path: path.to_path_buf(),
            stop,
            waker,
            accept: Some(accept),
            clients,
        })
    }

    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Control connections being served now.
    pub fn open_connections(&self) -> usize {
        lock(&self.clients)
            .iter()
            .filter(|c| !c.thread.is_finished())
            .count()
    }

    /// Stops the server: no new connections, open ones are closed, the socket file removed.
    pub fn shutdown(mut self) {
        self.stop_all();
    }

    fn stop_all(&mut self) {
        let Some(accept) = self.accept.take() else {
            return;
        };
        self.stop.store(true, Ordering::Release);
        // Wake the accept thread's poll; it sees the flag and returns. This does not touch
        // the socket path, which may be gone.
        let _ = (&self.waker).write_all(&[1]);
        let _ = accept.join();
        let clients = std::mem::take(&mut *lock(&self.clients));
        for c in &clients {
            let _ = c.stream.shutdown(std::net::Shutdown::Both);
        }
        for c in clients {
            let _ = c.thread.join();
        }
        let _ = fs::remove_file(&self.path);
    }
}

impl Drop for ControlServer {
    fn drop(&mut self) {
        self.stop_all();
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Waits until the listener has a connection (true) or the waker is written or closed
/// (false).
fn wait_readable(listener: &UnixListener, woken: &UnixStream) -> bool {
    loop {
        let mut fds = [
            libc::pollfd {
                fd: listener.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: woken.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        // SAFETY: `fds` is a valid array of two pollfd for the duration of the call.
        let r = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, -1) };
        if r < 0 {
            if std::io::Error::last_os_error().kind() == ErrorKind::Interrupted {
                continue;
            }
            return false;
        }
        if fds[1].revents != 0 {
            return false;
        }
        if fds[0].revents & (libc::POLLERR | libc::POLLNVAL) != 0 {
            return false;
        }
        if fds[0].revents != 0 {
            return true;
        }
    }
}

fn accept_loop(
    listener: UnixListener,
    woken: UnixStream,
    api: Arc<dyn ControlApi>,
    stop: Arc<AtomicBool>,
    clients: Arc<Mutex<Vec<Client>>>,
) {
    while wait_readable(&listener, &woken) && !stop.load(Ordering::Acquire) {
        loop {
            match listener.accept() {
                Ok((stream, _)) => admit(stream, &api, &clients),
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(_) => break,
            }
        }
    }
}

/// Starts serving one connection, or refuses it with an error line at [`MAX_CLIENTS`].
fn admit(stream: UnixStream, api: &Arc<dyn ControlApi>, clients: &Arc<Mutex<Vec<Client>>>) {
    let mut list = lock(clients);
    list.retain(|c| !c.thread.is_finished());
    let mut stream = stream;
    if list.len() >= MAX_CLIENTS {
        drop(list);
        let r = Response::error(format!(
            "too many control connections ({MAX_CLIENTS} open); close one and retry"
        ));
        let _ = stream.set_nonblocking(true);
        let _ = send(&mut stream, &r);
        return;
    }
    if stream.set_nonblocking(false).is_err()
        || stream.set_read_timeout(Some(IDLE_TIMEOUT)).is_err()
    {
        return;
    }
    let Ok(handle) = stream.try_clone() else {
        return;
    };
    let api = api.clone();
    let Ok(thread) = std::thread::Builder::new()
        .name("control-client".into())
        .spawn(move || serve_client(stream, api.as_ref()))
    else {
        return;
    };
    list.push(Client {
        stream: handle,
        thread,
    });
}

/// Reads one line of at most MAX_LINE_BYTES. `Ok(None)` at end of stream (a partial last line
/// from a client that disconnected mid-line is dropped); `Err(true)` if the line is too long.
fn read_line(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> Result<Option<()>, bool> {
    buf.clear();
    let limit = MAX_LINE_BYTES as u64 + 1;
    match reader.take(limit).read_until(b'\n', buf) {
        Ok(0) => Ok(None),
        Ok(_) if buf.last() == Some(&b'\n') => Ok(Some(())),
        Ok(_) if buf.len() as u64 >= limit => Err(true),
        Ok(_) => Ok(None),
        Err(_) => Err(false),
    }
}

fn serve_client(stream: UnixStream, api: &dyn ControlApi) {
    let Ok(mut out) = stream.try_clone() else {
        return;
    };
    serve_lines(BufReader::new(stream), &mut out, api);
    // The server keeps a clone of the stream (to close it at shutdown), so dropping ours does
    // not end the connection: shut it down explicitly.
    let _ = out.shutdown(std::net::Shutdown::Both);
}

fn serve_lines(mut reader: BufReader<UnixStream>, out: &mut UnixStream, api: &dyn ControlApi) {
    let mut line = Vec::new();
    loop {
        let response = match read_line(&mut reader, &mut line) {
            Ok(None) | Err(false) => return,
            Err(true) => {
                let r = Response::error(format!(
                    "request line longer than {MAX_LINE_BYTES} bytes; closing the connection"
                ));
                let _ = send(out, &r);
                return;
            }
            Ok(Some(())) => match std::str::from_utf8(&line) {
                Err(e) => Response::error(format!("malformed request: not UTF-8 ({e})")),
                Ok(text) if text.trim().is_empty() => continue,
                Ok(text) => handle(text.trim(), api),
            },
        };
        if send(out, &response).is_err() {
            return;
        }
    }
}

fn send(out: &mut UnixStream, r: &Response) -> std::io::Result<()> {
    let mut bytes = serde_json::to_vec(r).map_err(std::io::Error::other)?;
    bytes.push(b'\n');
    out.write_all(&bytes)
}

/// Answers one request line.
pub fn handle(line: &str, api: &dyn ControlApi) -> Response {
    let request: Request = match serde_json::from_str(line) {
        Ok(r) => r,
        Err(e) => return Response::error(format!("malformed request: {e}")),
    };
    let op = match &request {
        Request::Status => "status",
        Request::Swap(_) => "swap",
        Request::SetParams { .. } => "set_params",
        Request::Flight { .. } => "flight",
        Request::Shutdown => "shutdown",
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<Value, String> {
        match &request {
            Request::Status => serde_json::to_value(api.status()).map_err(|e| e.to_string()),
            Request::Swap(req) => api.swap(req).map(|g| json!(g)),
            Request::SetParams { params } => api.set_params(params).map(|()| Value::Null),
            Request::Flight { command, drones } => {
                api.flight(*command, drones).map(|()| Value::Null)
            }
            Request::Shutdown => api.shutdown().map(|()| Value::Null),
        }
    }));
    match outcome {
        Ok(Ok(v)) => Response::ok(v),
        Ok(Err(e)) => Response::error(format!("{op}: {e}")),
        Err(_) => Response::error(format!("{op}: internal error (the handler panicked)")),
    }
}
