//! The flight-log writer thread: drains the tick ring and the event channel into the file.
//!
//! Frames go through a `BufWriter` that is flushed to the OS at least every
//! [`FLUSH_INTERVAL`] and whenever the writer goes idle, so after a `kill -9` of the commander
//! the file is readable up to the last flushed frame (the kernel keeps written data); a torn
//! last frame is detected by the reader. [`WriterHandle::finish`] drains, flushes and fsyncs.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::LogError;
use super::event::LogEvent;
use super::file::{KIND_EVENT, KIND_TICK, LogHeader, frame_crc, preamble, tick_payload};
use super::ring::{LogConsumer, LogProducer, log_ring};

/// Longest time written frames stay in the user-space buffer.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(50);

/// How long the writer sleeps when there is nothing to write.
const IDLE_SLEEP: Duration = Duration::from_millis(1);

/// Most tick records written between checks of the event channel and the flush clock.
const BATCH: usize = 64;

/// Entry point: creates a log file and starts its writer thread.
pub struct FlightLog;

/// Sends events to the writer from control threads (not for the RT loop: it may allocate).
#[derive(Clone)]
pub struct EventLog {
    tx: Sender<LogEvent>,
}

impl EventLog {
    /// Queues an event for the log. False if the writer has already stopped.
    pub fn log(&self, event: LogEvent) -> bool {
        self.tx.send(event).is_ok()
    }
}

/// What the writer wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LogSummary {
    /// Tick frames written.
    pub ticks: u64,
    /// Event frames written.
    pub events: u64,
    /// Tick records the loop dropped because the ring was full.
    pub dropped: u64,
    /// File size in bytes.
    pub bytes: u64,
    /// Tick records not written because the file had reached its size limit
    /// ([`WriterHandle::set_size_limit`]).
    pub over_limit: u64,
}

/// Owns the writer thread; [`WriterHandle::finish`] stops it. Dropping it also stops the
/// writer (errors are then lost).
pub struct WriterHandle {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    limit_bytes: Arc<AtomicU64>,
    thread: Option<JoinHandle<Result<LogSummary, LogError>>>,
}

/// The three parts [`FlightLog::create`] returns.
pub type FlightLogParts = (LogProducer, EventLog, WriterHandle);

impl FlightLog {
    /// Creates (truncates) `path`, writes the preamble and `header`, makes a ring of
    /// `ring_slots` records (clamped to 1..=MAX_RING_SLOTS) and starts the writer thread.
    pub fn create(
        path: &Path,
        header: &LogHeader,
        ring_slots: usize,
    ) -> Result<FlightLogParts, LogError> {
        Self::open_for_writing(path, header, ring_slots, true)
    }

    /// As [`FlightLog::create`], but refuses (an `AlreadyExists` I/O error naming the path)
    /// if `path` exists: a flight never overwrites a file by accident.
    pub fn create_new(
        path: &Path,
        header: &LogHeader,
        ring_slots: usize,
    ) -> Result<FlightLogParts, LogError> {
        Self::open_for_writing(path, header, ring_slots, false)
    }

    fn open_for_writing(
        path: &Path,
        header: &LogHeader,
        ring_slots: usize,
        overwrite: bool,
    ) -> Result<FlightLogParts, LogError> {
        let io = |op: &'static str| {
            let path = path.to_path_buf();
            move |source| LogError::Io { path, op, source }
        };
        let json = serde_json::to_vec(header).map_err(|source| LogError::Json {
            path: path.to_path_buf(),
            what: "header",
            source,
        })?;
        let json_len = u32::try_from(json.len()).map_err(|_| LogError::Format {
            path: path.to_path_buf(),
            message: format!("header JSON of {} bytes is too large", json.len()),
        })?;
        let file = if overwrite {
            File::create(path).map_err(io("create"))?
        } else {
            File::create_new(path).map_err(io("create (refusing to overwrite an existing file)"))?
        };
        let mut out = BufWriter::with_capacity(1 << 20, file);
        out.write_all(&preamble()).map_err(io("write preamble"))?;
        out.write_all(&json_len.to_le_bytes())
            .and_then(|_| out.write_all(&crc32fast::hash(&json).to_le_bytes()))
            .and_then(|_| out.write_all(&json))
            .and_then(|_| out.flush())
            .map_err(io("write header"))?;
        let bytes = (super::file::PREAMBLE_BYTES + 8 + json.len()) as u64;
        let (producer, consumer) = log_ring(ring_slots);
        let (tx, rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let limit_bytes = Arc::new(AtomicU64::new(u64::MAX));
        let writer = Writer {
            limit_bytes: limit_bytes.clone(),
            path: path.to_path_buf(),
            out,
            consumer,
            events: rx,
            stop: stop.clone(),
            summary: LogSummary {
                bytes,
                ..LogSummary::default()
            },
            error: None,
            dirty: false,
            last_flush: Instant::now(),
        };
        let thread = std::thread::Builder::new()
            .name("flight-log".into())
            .spawn(move || writer.run())
            .map_err(io("spawn writer thread"))?;
        Ok((
            producer,
            EventLog { tx },
            WriterHandle {
                path: path.to_path_buf(),
                stop,
                limit_bytes,
                thread: Some(thread),
            },
        ))
    }
}

impl WriterHandle {
    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Caps the file at about `bytes`: once a tick frame would take the file past it, tick
    /// records are counted ([`LogSummary::over_limit`]) instead of written, so the file ends
    /// cleanly at the last tick that fitted and `coflyers replay` reproduces the flight up to
    /// there. Events (swaps, parameter changes, operator commands) are small and still written.
    pub fn set_size_limit(&self, bytes: u64) {
        self.limit_bytes.store(bytes, Ordering::Relaxed);
    }

    /// Writes everything still queued, flushes, fsyncs and stops the writer.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        self.stop_and_join()
    }

    fn stop_and_join(&mut self) -> Result<LogSummary, LogError> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => t.join().unwrap_or_else(|_| {
                Err(LogError::WriterPanicked {
                    path: self.path.clone(),
                })
            }),
            None => Err(LogError::WriterPanicked {
                path: self.path.clone(),
            }),
        }
    }
}

impl Drop for WriterHandle {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop_and_join();
        }
    }
}

struct Writer {
    path: PathBuf,
    out: BufWriter<File>,
    consumer: LogConsumer,
    events: Receiver<LogEvent>,
    stop: Arc<AtomicBool>,
    /// Size limit of the file, bytes (`u64::MAX`: none).
    limit_bytes: Arc<AtomicU64>,
    summary: LogSummary,
    /// First write error; later frames are drained and discarded.
    error: Option<LogError>,
    dirty: bool,
    last_flush: Instant,
}

impl Writer {
    fn run(mut self) -> Result<LogSummary, LogError> {
        loop {
            // Read the flag first: whatever was queued before `finish` set it is drained below.
            let stopping = self.stop.load(Ordering::Acquire);
            let mut did = 0usize;
            while did < BATCH && self.write_one_tick() {
                did += 1;
            }
            while let Ok(e) = self.events.try_recv() {
                self.write_event(&e);
                did += 1;
            }
            if self.dirty && (did == 0 || self.last_flush.elapsed() >= FLUSH_INTERVAL) {
                self.flush();
            }
            if did == 0 {
                if stopping {
                    break;
                }
                std::thread::sleep(IDLE_SLEEP);
            }
        }
        self.flush();
        if self.error.is_none()
            && let Err(source) = self.out.get_ref().sync_all()
        {
            self.error = Some(LogError::Io {
                path: self.path.clone(),
                op: "fsync",
                source,
            });
        }
        self.summary.dropped = self.consumer.dropped();
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.summary),
        }
    }

    fn write_one_tick(&mut self) -> bool {
        let Self {
            out,
            consumer,
            error,
            summary,
            path,
            limit_bytes,
            ..
        } = self;
        let limit = limit_bytes.load(Ordering::Relaxed);
        let popped = consumer.pop_with(|rec| {
            let payload = tick_payload(rec);
            let frame = super::file::FRAME_HEADER_BYTES as u64 + payload.len() as u64;
            if summary.over_limit > 0 || summary.bytes.saturating_add(frame) > limit {
                if summary.over_limit == 0 {
                    eprintln!(
                        "flight log {}: size limit of {limit} bytes reached at tick {}: later ticks are not recorded",
                        path.display(),
                        rec.tick
                    );
                }
                summary.over_limit += 1;
            } else if error.is_none() {
                match write_frame(out, KIND_TICK, payload) {
                    Ok(n) => {
                        summary.ticks += 1;
                        summary.bytes += n;
                    }
                    Err(source) => {
                        *error = Some(LogError::Io {
                            path: path.clone(),
                            op: "write tick frame",
                            source,
                        })
                    }
                }
            }
        });
        if popped {
            self.dirty = true;
        }
        popped
    }

    fn write_event(&mut self, event: &LogEvent) {
        if self.error.is_some() {
            return;
        }
        let json = match serde_json::to_vec(event) {
            Ok(j) => j,
            Err(source) => {
                self.error = Some(LogError::Json {
                    path: self.path.clone(),
                    what: "event",
                    source,
                });
                return;
            }
        };
        match write_frame(&mut self.out, KIND_EVENT, &json) {
            Ok(n) => {
                self.summary.events += 1;
                self.summary.bytes += n;
                self.dirty = true;
            }
            Err(source) => {
                self.error = Some(LogError::Io {
                    path: self.path.clone(),
                    op: "write event frame",
                    source,
                })
            }
        }
    }

    fn flush(&mut self) {
        if self.error.is_none()
            && let Err(source) = self.out.flush()
        {
            self.error = Some(LogError::Io {
                path: self.path.clone(),
                op: "flush",
                source,
            });
        }
        self.dirty = false;
        self.last_flush = Instant::now();
    }
}

/// Writes one frame; returns its size in bytes.
fn write_frame(out: &mut impl Write, kind: u8, payload: &[u8]) -> std::io::Result<u64> {
    let len = u32::try_from(payload.len())
        .map_err(|_| std::io::Error::other("frame payload exceeds 4 GiB"))?;
    let crc = frame_crc(kind, len, payload);
    out.write_all(&[kind])?;
    out.write_all(&len.to_le_bytes())?;
    out.write_all(&crc.to_le_bytes())?;
    out.write_all(payload)?;
    Ok(super::file::FRAME_HEADER_BYTES as u64 + payload.len() as u64)
}
