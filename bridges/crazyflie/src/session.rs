//! One Crazyflie's connection, as a non-blocking state machine driven by [`Session::poll`]:
//! protocol version → log TOC → param TOC (each from the cache when the CRC matches) →
//! parameter writes (estimator, controller, …) → log reset → create and start the pose and
//! status blocks → ready. Requests are re-sent until answered (a radio loses packets); a phase
//! without progress for `phase_timeout` fails the session with the phase named.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use thiserror::Error;

use crate::commands;
use crate::crtp::{Packet, port};
use crate::message::{self, Incoming, log_cmd};
use crate::state::{self, Block, CfState};
use crate::toc::{self, MAX_ITEMS, Toc, TocItem};
use crate::transport::{Received, Transport, TransportError};

/// How a session connects.
#[derive(Debug, Clone)]
pub struct SessionConfig {
    /// Where TOCs are cached (`None`: always fetched).
    pub cache_dir: Option<PathBuf>,
    /// Parameters written once connected, in order (`group.name`, value).
    pub params: Vec<(String, f64)>,
    /// Period of the pose and status log blocks, ms (10..=2550).
    pub state_period_ms: u16,
    /// Re-send an unanswered request after this long.
    pub retry: Duration,
    /// Fail when a phase makes no progress for this long.
    pub phase_timeout: Duration,
    /// TOC item requests in flight at once.
    pub toc_window: usize,
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig {
            cache_dir: None,
            params: Vec::new(),
            state_period_ms: 20,
            retry: Duration::from_millis(100),
            phase_timeout: Duration::from_secs(5),
            toc_window: 8,
        }
    }
}

/// Why a session failed.
#[derive(Debug, Error)]
pub enum SessionError {
    /// No answer during a phase.
    #[error("{peer}: no answer while {phase}")]
    NoAnswer {
        /// The Crazyflie.
        peer: String,
        /// The phase.
        phase: &'static str,
    },
    /// Protocol older than 4 (no version-2 TOCs).
    #[error("{peer}: CRTP protocol version {version}; at least 4 is needed (update the firmware)")]
    ProtocolTooOld {
        /// The Crazyflie.
        peer: String,
        /// Its version.
        version: u8,
    },
    /// A TOC larger than the bridge accepts.
    #[error("{peer}: {kind} TOC has {count} items (at most {MAX_ITEMS})")]
    TocTooLarge {
        /// The Crazyflie.
        peer: String,
        /// "log" / "param".
        kind: &'static str,
        /// Its count.
        count: u16,
    },
    /// A variable the bridge needs is not in the log TOC.
    #[error("{peer}: log variable {name} is not in the Crazyflie's TOC")]
    MissingLog {
        /// The Crazyflie.
        peer: String,
        /// `group.name`.
        name: &'static str,
    },
    /// A parameter to write is unusable.
    #[error("{peer}: parameter {name}: {reason}")]
    Param {
        /// The Crazyflie.
        peer: String,
        /// `group.name`.
        name: String,
        /// Why.
        reason: &'static str,
    },
    /// The Crazyflie refused a log block.
    #[error("{peer}: log block {block} refused (command {cmd}, errno {errno})")]
    LogBlock {
        /// The Crazyflie.
        peer: String,
        /// Block id.
        block: u8,
        /// The command refused.
        cmd: u8,
        /// errno.
        errno: u8,
    },
    /// The link failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Where the connection stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Asking for the protocol version.
    Version,
    /// Fetching the log TOC.
    LogToc,
    /// Fetching the param TOC.
    ParamToc,
    /// Writing parameters.
    Params,
    /// Resetting the log subsystem.
    LogReset,
    /// Creating log blocks.
    LogCreate,
    /// Starting log blocks.
    LogStart,
    /// Connected: state streaming, commands accepted.
    Ready,
    /// Failed (see [`Session::error`]).
    Failed,
}

impl Phase {
    fn doing(self) -> &'static str {
        match self {
            Phase::Version => "asking for the protocol version",
            Phase::LogToc => "fetching the log TOC",
            Phase::ParamToc => "fetching the param TOC",
            Phase::Params => "writing parameters",
            Phase::LogReset => "resetting the log blocks",
            Phase::LogCreate => "creating the log blocks",
            Phase::LogStart => "starting the log blocks",
            Phase::Ready => "connected",
            Phase::Failed => "failed",
        }
    }
}

/// Packet counters of one session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Packets sent.
    pub tx: u64,
    /// Packets received and decoded.
    pub rx: u64,
    /// Datagrams that are not CRTP packets (empty, too long).
    pub garbage: u64,
    /// Datagrams from another address.
    pub foreign: u64,
    /// CRTP packets with a payload wrong for their message.
    pub malformed: u64,
    /// Log data that does not match its block (size, unknown block, non-finite).
    pub bad_log: u64,
    /// TOC items fetched (0 when the cache answered).
    pub toc_fetched: u64,
    /// TOCs loaded from the cache.
    pub toc_cached: u64,
    /// Console bytes received.
    pub console_bytes: u64,
}

struct TocFetch {
    kind: &'static str,
    port: u8,
    crc: u32,
    count: Option<u16>,
    items: Vec<Option<TocItem>>,
    asked: Vec<Option<Instant>>,
}

impl TocFetch {
    fn new(kind: &'static str, port: u8) -> TocFetch {
        TocFetch {
            kind,
            port,
            crc: 0,
            count: None,
            items: Vec::new(),
            asked: Vec::new(),
        }
    }
}

/// One Crazyflie's connection over any [`Transport`].
pub struct Session<T: Transport> {
    link: T,
    cfg: SessionConfig,
    phase: Phase,
    error: Option<SessionError>,
    protocol: u8,
    fetch: TocFetch,
    log_toc: Option<Toc>,
    param_toc: Option<Toc>,
    writes: Vec<(u16, [u8; 8], usize)>,
    step: usize,
    blocks: Option<[Block; 2]>,
    pending: Option<(Packet, Instant)>,
    progress_at: Instant,
    last_rx: Option<Instant>,
    state: CfState,
    counters: Counters,
}

impl<T: Transport> Session<T> {
    /// Starts connecting over `link` (the first request goes out on the first poll).
    pub fn new(link: T, cfg: SessionConfig, now: Instant) -> Session<T> {
        Session {
            link,
            cfg,
            phase: Phase::Version,
            error: None,
            protocol: 0,
            fetch: TocFetch::new("log", port::LOG),
            log_toc: None,
            param_toc: None,
            writes: Vec::new(),
            step: 0,
            blocks: None,
            pending: None,
            progress_at: now,
            last_rx: None,
            state: CfState::default(),
            counters: Counters::default(),
        }
    }

    /// Starts connecting again from the protocol version (after a failure or a lost link);
    /// counters and the last state are kept.
    pub fn restart(&mut self, now: Instant) {
        self.phase = Phase::Version;
        self.error = None;
        self.pending = None;
        self.blocks = None;
        self.progress_at = now;
        self.fetch = TocFetch::new("log", port::LOG);
    }

    /// The transport, mutable.
    pub fn link_mut(&mut self) -> &mut T {
        &mut self.link
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Why the session failed.
    pub fn error(&self) -> Option<&SessionError> {
        self.error.as_ref()
    }

    /// The Crazyflie's CRTP protocol version (0 before it answered).
    pub fn protocol(&self) -> u8 {
        self.protocol
    }

    /// The latest state.
    pub fn state(&self) -> &CfState {
        &self.state
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// When the last packet came (link-loss detection).
    pub fn last_rx(&self) -> Option<Instant> {
        self.last_rx
    }

    /// The log and param TOCs, once fetched.
    pub fn tocs(&self) -> (Option<&Toc>, Option<&Toc>) {
        (self.log_toc.as_ref(), self.param_toc.as_ref())
    }

    /// The transport.
    pub fn link(&self) -> &T {
        &self.link
    }

    /// Sends a command packet (setpoint, extpos, …). Errors are the link's.
    pub fn send(&mut self, pk: &Packet) -> Result<(), TransportError> {
        self.counters.tx += 1;
        self.link.send(pk)
    }

    /// Receives everything waiting and advances the connection; returns the phase.
    pub fn poll(&mut self, now: Instant) -> Phase {
        if self.phase == Phase::Failed {
            return self.phase;
        }
        if let Err(e) = self.poll_inner(now) {
            self.fail(e);
        }
        self.phase
    }

    fn fail(&mut self, e: SessionError) {
        self.error = Some(e);
        self.phase = Phase::Failed;
    }

    fn poll_inner(&mut self, now: Instant) -> Result<(), SessionError> {
        if self.phase == Phase::Version && self.pending.is_none() {
            self.request(commands::protocol_version(), now)?;
        }
        while let Some(item) = self.link.recv()? {
            match item {
                Received::Foreign => self.counters.foreign += 1,
                Received::Garbage(_) => self.counters.garbage += 1,
                Received::Packet(pk) => {
                    self.counters.rx += 1;
                    self.last_rx = Some(now);
                    self.handle(&pk, now)?;
                }
            }
        }
        if self.phase == Phase::Ready || self.phase == Phase::Failed {
            return Ok(());
        }
        self.resend(now)?;
        if now.duration_since(self.progress_at) > self.cfg.phase_timeout {
            return Err(SessionError::NoAnswer {
                peer: self.peer(),
                phase: self.phase.doing(),
            });
        }
        Ok(())
    }

    fn peer(&self) -> String {
        self.link.peer().to_string()
    }

    fn request(&mut self, pk: Packet, now: Instant) -> Result<(), SessionError> {
        self.pending = Some((pk, now));
        self.send(&pk)?;
        Ok(())
    }

    fn resend(&mut self, now: Instant) -> Result<(), SessionError> {
        if let Some((pk, at)) = self.pending
            && now.duration_since(at) >= self.cfg.retry
        {
            self.request(pk, now)?;
        }
        if matches!(self.phase, Phase::LogToc | Phase::ParamToc) && self.fetch.count.is_some() {
            self.ask_items(now)?;
        }
        Ok(())
    }

    fn advance(&mut self, phase: Phase, now: Instant) {
        self.phase = phase;
        self.pending = None;
        self.progress_at = now;
    }

    fn handle(&mut self, pk: &Packet, now: Instant) -> Result<(), SessionError> {
        let msg = match message::decode(pk) {
            Ok(m) => m,
            Err(_) => {
                self.counters.malformed += 1;
                return Ok(());
            }
        };
        match msg {
            Incoming::LogData { block, values, .. } => self.log_data(block, values),
            Incoming::Console(text) => self.counters.console_bytes += text.len() as u64,
            Incoming::ProtocolVersion(v) if self.phase == Phase::Version => {
                self.on_version(v, now)?
            }
            Incoming::TocInfo { port, count, crc } if self.toc_phase(port) => {
                self.on_toc_info(count, crc, now)?
            }
            Incoming::TocItem {
                port,
                id,
                ty,
                group,
                name,
            } if self.toc_phase(port) => self.on_toc_item(id, ty, group, name, now)?,
            Incoming::ParamValue {
                id, write: true, ..
            } if self.phase == Phase::Params => self.on_param_written(id, now)?,
            Incoming::LogControl { cmd, block, errno } => {
                self.on_log_control(cmd, block, errno, now)?
            }
            _ => {}
        }
        Ok(())
    }

    fn log_data(&mut self, block: u8, values: &[u8]) {
        let ok = match &self.blocks {
            Some(blocks) if self.phase == Phase::Ready || self.phase == Phase::LogStart => blocks
                .iter()
                .find(|b| b.id == block)
                .is_some_and(|b| b.apply(values, &mut self.state)),
            _ => false,
        };
        if !ok {
            self.counters.bad_log += 1;
        }
    }

    fn on_version(&mut self, v: u8, now: Instant) -> Result<(), SessionError> {
        if v < 4 {
            return Err(SessionError::ProtocolTooOld {
                peer: self.peer(),
                version: v,
            });
        }
        self.protocol = v;
        self.advance(Phase::LogToc, now);
        self.fetch = TocFetch::new("log", port::LOG);
        self.request(commands::toc_info(port::LOG), now)
    }

    fn toc_phase(&self, p: u8) -> bool {
        matches!(self.phase, Phase::LogToc | Phase::ParamToc) && p == self.fetch.port
    }

    fn on_toc_info(&mut self, count: u16, crc: u32, now: Instant) -> Result<(), SessionError> {
        if self.fetch.count.is_some() {
            return Ok(());
        }
        if count > MAX_ITEMS {
            return Err(SessionError::TocTooLarge {
                peer: self.peer(),
                kind: self.fetch.kind,
                count,
            });
        }
        self.pending = None;
        self.progress_at = now;
        self.fetch.crc = crc;
        self.fetch.count = Some(count);
        if let Some(dir) = &self.cfg.cache_dir
            && let Ok(Some(toc)) = toc::load(dir, self.fetch.kind, crc, count)
        {
            self.counters.toc_cached += 1;
            return self.toc_done(toc, now);
        }
        self.fetch.items = vec![None; count as usize];
        self.fetch.asked = vec![None; count as usize];
        if count == 0 {
            return self.toc_done(
                Toc {
                    crc,
                    items: Vec::new(),
                },
                now,
            );
        }
        self.ask_items(now)
    }

    fn ask_items(&mut self, now: Instant) -> Result<(), SessionError> {
        let retry = self.cfg.retry;
        let in_flight = (0..self.fetch.items.len())
            .filter(|&i| {
                self.fetch.items[i].is_none()
                    && self.fetch.asked[i].is_some_and(|t| now.duration_since(t) < retry)
            })
            .count();
        let mut budget = self.cfg.toc_window.saturating_sub(in_flight);
        let mut i = 0;
        while budget > 0 && i < self.fetch.items.len() {
            let due = self.fetch.asked[i].is_none_or(|t| now.duration_since(t) >= retry);
            if self.fetch.items[i].is_none() && due {
                self.fetch.asked[i] = Some(now);
                let pk = commands::toc_item(self.fetch.port, i as u16);
                self.send(&pk)?;
                budget -= 1;
            }
            i += 1;
        }
        Ok(())
    }

    fn on_toc_item(
        &mut self,
        id: u16,
        ty: u8,
        group: &[u8],
        name: &[u8],
        now: Instant,
    ) -> Result<(), SessionError> {
        let Some(slot) = self.fetch.items.get_mut(id as usize) else {
            self.counters.malformed += 1;
            return Ok(());
        };
        let (Ok(g), Ok(n)) = (std::str::from_utf8(group), std::str::from_utf8(name)) else {
            self.counters.malformed += 1;
            return Ok(());
        };
        if slot.is_none() {
            *slot = Some(TocItem {
                name: format!("{g}.{n}"),
                ty,
            });
            self.counters.toc_fetched += 1;
            self.progress_at = now;
        }
        if self.fetch.items.iter().all(Option::is_some) {
            let items = std::mem::take(&mut self.fetch.items)
                .into_iter()
                .flatten()
                .collect();
            let toc = Toc {
                crc: self.fetch.crc,
                items,
            };
            if let Some(dir) = &self.cfg.cache_dir {
                // A cache that cannot be written costs a fetch next time, nothing more.
                let _ = toc::store(dir, self.fetch.kind, &toc);
            }
            return self.toc_done(toc, now);
        }
        Ok(())
    }

    fn toc_done(&mut self, toc: Toc, now: Instant) -> Result<(), SessionError> {
        if self.phase == Phase::LogToc {
            self.log_toc = Some(toc);
            self.advance(Phase::ParamToc, now);
            self.fetch = TocFetch::new("param", port::PARAM);
            return self.request(commands::toc_info(port::PARAM), now);
        }
        self.param_toc = Some(toc);
        self.prepare_writes()?;
        self.advance(Phase::Params, now);
        self.step = 0;
        self.next_write(now)
    }

    fn prepare_writes(&mut self) -> Result<(), SessionError> {
        let toc = self.param_toc.as_ref().expect("param TOC fetched");
        let mut writes = Vec::new();
        for (name, value) in &self.cfg.params {
            let bad = |reason| SessionError::Param {
                peer: self.link.peer().to_string(),
                name: name.clone(),
                reason,
            };
            let (id, ty) = toc
                .find(name)
                .ok_or(bad("not in the Crazyflie's param TOC"))?;
            if ty & 0x40 != 0 {
                return Err(bad("read-only"));
            }
            let (bytes, n) =
                param_bytes(ty, *value).ok_or(bad("value does not fit the parameter's type"))?;
            writes.push((id, bytes, n));
        }
        self.writes = writes;
        Ok(())
    }

    fn next_write(&mut self, now: Instant) -> Result<(), SessionError> {
        if let Some(&(id, bytes, n)) = self.writes.get(self.step) {
            return self.request(commands::param_write(id, &bytes[..n]), now);
        }
        self.advance(Phase::LogReset, now);
        self.request(commands::log_reset(), now)
    }

    fn on_param_written(&mut self, id: u16, now: Instant) -> Result<(), SessionError> {
        if self.writes.get(self.step).is_some_and(|w| w.0 == id) {
            self.step += 1;
            self.progress_at = now;
            self.next_write(now)?;
        }
        Ok(())
    }

    fn on_log_control(
        &mut self,
        cmd: u8,
        block: u8,
        errno: u8,
        now: Instant,
    ) -> Result<(), SessionError> {
        match (self.phase, cmd) {
            (Phase::LogReset, log_cmd::RESET) => {
                let toc = self.log_toc.as_ref().expect("log TOC fetched");
                let blocks = state::blocks(toc).map_err(|name| SessionError::MissingLog {
                    peer: self.peer(),
                    name,
                })?;
                self.blocks = Some(blocks);
                self.advance(Phase::LogCreate, now);
                self.step = 0;
                self.next_block(now)
            }
            (Phase::LogCreate, log_cmd::CREATE_V2) | (Phase::LogStart, log_cmd::START) => {
                let Some(expected) = self
                    .blocks
                    .as_ref()
                    .and_then(|b| b.get(self.step))
                    .map(|b| b.id)
                else {
                    return Ok(());
                };
                if block != expected {
                    return Ok(());
                }
                // EEXIST after a lost answer to a re-sent create is success.
                if errno != 0 && !(cmd == log_cmd::CREATE_V2 && errno == 17) {
                    return Err(SessionError::LogBlock {
                        peer: self.peer(),
                        block,
                        cmd,
                        errno,
                    });
                }
                self.step += 1;
                self.progress_at = now;
                self.next_block(now)
            }
            _ => Ok(()),
        }
    }

    fn next_block(&mut self, now: Instant) -> Result<(), SessionError> {
        let blocks = self.blocks.as_ref().expect("blocks planned");
        if let Some(b) = blocks.get(self.step) {
            let pk = match self.phase {
                Phase::LogCreate => {
                    commands::log_create(b.id, &b.vars).ok_or(SessionError::LogBlock {
                        peer: self.peer(),
                        block: b.id,
                        cmd: log_cmd::CREATE_V2,
                        errno: 7,
                    })?
                }
                _ => commands::log_start(b.id, (self.cfg.state_period_ms / 10).clamp(1, 255) as u8),
            };
            return self.request(pk, now);
        }
        if self.phase == Phase::LogCreate {
            self.advance(Phase::LogStart, now);
            self.step = 0;
            return self.next_block(now);
        }
        self.advance(Phase::Ready, now);
        Ok(())
    }
}

/// A parameter value as the little-endian bytes of its TOC type (low nibble: 0x08 unsigned,
/// 0x04 float, low two bits the size); `None` if it does not fit.
pub fn param_bytes(ty: u8, v: f64) -> Option<([u8; 8], usize)> {
    let mut out = [0u8; 8];
    let int = |lo: f64, hi: f64| (v.fract() == 0.0 && v >= lo && v <= hi).then_some(v as i128);
    let n = match ty & 0x0F {
        0x08 => put(&mut out, &(int(0.0, u8::MAX as f64)? as u8).to_le_bytes()),
        0x09 => put(&mut out, &(int(0.0, u16::MAX as f64)? as u16).to_le_bytes()),
        0x0A => put(&mut out, &(int(0.0, u32::MAX as f64)? as u32).to_le_bytes()),
        0x00 => put(
            &mut out,
            &(int(i8::MIN as f64, i8::MAX as f64)? as i8).to_le_bytes(),
        ),
        0x01 => put(
            &mut out,
            &(int(i16::MIN as f64, i16::MAX as f64)? as i16).to_le_bytes(),
        ),
        0x02 => put(
            &mut out,
            &(int(i32::MIN as f64, i32::MAX as f64)? as i32).to_le_bytes(),
        ),
        0x06 if v.is_finite() => put(&mut out, &(v as f32).to_le_bytes()),
        0x07 if v.is_finite() => put(&mut out, &v.to_le_bytes()),
        _ => return None,
    };
    Some((out, n))
}

fn put(out: &mut [u8; 8], b: &[u8]) -> usize {
    out[..b.len()].copy_from_slice(b);
    b.len()
}
