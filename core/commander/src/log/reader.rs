//! Reads a flight log back: header, then frames one at a time into a reused record.
//!
//! A bad magic, version or record layout is an error naming the file. A torn tail, as a crash
//! leaves it, ends the frames cleanly and is reported by [`FlightLogReader::torn_tail`]: the
//! file ends inside the last frame, or the last frame (the one reaching the end of the file)
//! fails its CRC, or everything from the bad frame to the end is zero bytes (blocks a crash
//! allocated but never wrote). Any other bad frame — a CRC mismatch, an unknown kind or an
//! impossible length with more data after it — is corruption: [`LogError::Corrupt`] names
//! the byte offset, and nothing after it is read.

use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::mem::size_of;
use std::path::{Path, PathBuf};

use coflyers_wire::message::MAX_DRONES;

use super::LogError;
use super::event::LogEvent;
use super::file::{
    FORMAT_VERSION, FRAME_HEADER_BYTES, KIND_EVENT, KIND_TICK, LogHeader, MAGIC, MAX_HEADER_BYTES,
    MAX_PAYLOAD_BYTES, PREAMBLE_BYTES, ROW_BYTES, boxed_zeroed_record, decode_tick, frame_crc,
};
use super::record::TickRecord;

/// One frame, borrowing the reader's reused tick buffer.
#[derive(Debug)]
pub enum Frame<'a> {
    Tick(&'a TickRecord),
    Event(LogEvent),
}

/// Sequential reader of a flight log.
pub struct FlightLogReader {
    path: PathBuf,
    input: BufReader<File>,
    record: Box<TickRecord>,
    payload: Vec<u8>,
    /// Offset of the next frame (end of the last good one).
    offset: u64,
    frames: u64,
    ticks: u64,
    events: u64,
    torn_tail: bool,
    done: bool,
    /// File length at open.
    file_len: u64,
}

/// Outcome of reading exactly `buf.len()` bytes.
enum Fill {
    Full,
    /// End of file after this many bytes.
    Short(usize),
}

fn fill(input: &mut impl Read, buf: &mut [u8]) -> std::io::Result<Fill> {
    let mut got = 0;
    while got < buf.len() {
        match input.read(&mut buf[got..]) {
            Ok(0) => return Ok(Fill::Short(got)),
            Ok(n) => got += n,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(Fill::Full)
}

impl FlightLogReader {
    /// Opens a log and reads its preamble and header.
    pub fn open(path: &Path) -> Result<(LogHeader, Self), LogError> {
        let p = path.to_path_buf();
        let io = |op: &'static str| {
            let path = p.clone();
            move |source| LogError::Io { path, op, source }
        };
        let format = |message: String| LogError::Format {
            path: path.to_path_buf(),
            message,
        };
        let file = File::open(path).map_err(io("open"))?;
        let file_len = file.metadata().map_err(io("stat"))?.len();
        let mut input = BufReader::with_capacity(1 << 20, file);
        let mut pre = [0u8; PREAMBLE_BYTES];
        if let Fill::Short(n) = fill(&mut input, &mut pre).map_err(io("read preamble"))? {
            return Err(format(format!(
                "file is {n} bytes, shorter than the {PREAMBLE_BYTES}-byte preamble"
            )));
        }
        if pre[..8] != MAGIC {
            return Err(format("not a coflyers flight log (bad magic)".into()));
        }
        let word = |i: usize| u32::from_le_bytes([pre[i], pre[i + 1], pre[i + 2], pre[i + 3]]);
        let version = word(8);
        if version != FORMAT_VERSION {
            return Err(format(format!(
                "format version {version}, this build reads {FORMAT_VERSION}"
            )));
        }
        let (rec, row, max) = (word(12), word(16), word(20));
        if rec as usize != size_of::<TickRecord>()
            || row as usize != ROW_BYTES
            || max as usize != MAX_DRONES
        {
            return Err(format(format!(
                "record layout {rec}/{row}/{max} (record/row bytes, max drones) differs from this build's {}/{}/{}",
                size_of::<TickRecord>(),
                ROW_BYTES,
                MAX_DRONES
            )));
        }
        let mut hb = [0u8; 8];
        if let Fill::Short(_) = fill(&mut input, &mut hb).map_err(io("read header"))? {
            return Err(format("file ends inside the header".into()));
        }
        let len = u32::from_le_bytes([hb[0], hb[1], hb[2], hb[3]]) as usize;
        let crc = u32::from_le_bytes([hb[4], hb[5], hb[6], hb[7]]);
        if len > MAX_HEADER_BYTES {
            return Err(format(format!(
                "header length {len} exceeds {MAX_HEADER_BYTES} bytes"
            )));
        }
        let mut json = vec![0u8; len];
        if let Fill::Short(_) = fill(&mut input, &mut json).map_err(io("read header"))? {
            return Err(format("file ends inside the header".into()));
        }
        if crc32fast::hash(&json) != crc {
            return Err(format("header CRC mismatch".into()));
        }
        let header: LogHeader = serde_json::from_slice(&json).map_err(|source| LogError::Json {
            path: path.to_path_buf(),
            what: "header",
            source,
        })?;
        let reader = Self {
            path: path.to_path_buf(),
            input,
            record: boxed_zeroed_record(),
            payload: Vec::with_capacity(size_of::<TickRecord>()),
            offset: (PREAMBLE_BYTES + 8 + len) as u64,
            frames: 0,
            ticks: 0,
            events: 0,
            torn_tail: false,
            done: false,
            file_len,
        };
        Ok((header, reader))
    }

    /// The next frame; `Ok(None)` at the end of the log (clean or torn, see
    /// [`FlightLogReader::torn_tail`]). A frame with a good CRC that does not decode is an
    /// error naming the file and offset.
    pub fn next_frame(&mut self) -> Result<Option<Frame<'_>>, LogError> {
        if self.done {
            return Ok(None);
        }
        let mut head = [0u8; FRAME_HEADER_BYTES];
        match self.read_exact(&mut head)? {
            Fill::Full => {}
            Fill::Short(0) => return Ok(self.end(false)),
            Fill::Short(_) => return Ok(self.end(true)),
        }
        let kind = head[0];
        let len = u32::from_le_bytes([head[1], head[2], head[3], head[4]]);
        let crc = u32::from_le_bytes([head[5], head[6], head[7], head[8]]);
        if kind != KIND_TICK && kind != KIND_EVENT {
            return self.bad_frame(&head, format!("unknown frame kind {kind}"));
        }
        if len as usize > MAX_PAYLOAD_BYTES {
            return self.bad_frame(
                &head,
                format!("frame length {len} exceeds the {MAX_PAYLOAD_BYTES}-byte limit"),
            );
        }
        let mut payload = std::mem::take(&mut self.payload);
        payload.clear();
        payload.resize(len as usize, 0);
        let got = self.read_exact(&mut payload);
        self.payload = payload;
        if let Fill::Short(_) = got? {
            return Ok(self.end(true));
        }
        if frame_crc(kind, len, &self.payload) != crc {
            let end = self.offset + (FRAME_HEADER_BYTES + len as usize) as u64;
            if end == self.file_len {
                // The last frame, cut short in content: a torn write.
                return Ok(self.end(true));
            }
            return Err(self.corrupt(format!(
                "{} frame of {len} bytes fails its CRC and {} more bytes follow it: \
                 the log is corrupt here, not torn",
                if kind == KIND_TICK { "tick" } else { "event" },
                self.file_len - end
            )));
        }
        let at = self.offset;
        self.offset += (FRAME_HEADER_BYTES + len as usize) as u64;
        self.frames += 1;
        if kind == KIND_TICK {
            decode_tick(&self.payload, &mut self.record).map_err(|e| LogError::Format {
                path: self.path.clone(),
                message: format!("tick frame at byte {at}: {e}"),
            })?;
            self.ticks += 1;
            Ok(Some(Frame::Tick(&self.record)))
        } else {
            let event: LogEvent =
                serde_json::from_slice(&self.payload).map_err(|e| LogError::Format {
                    path: self.path.clone(),
                    message: format!("event frame at byte {at}: {e}"),
                })?;
            self.events += 1;
            Ok(Some(Frame::Event(event)))
        }
    }

    fn read_exact(&mut self, buf: &mut [u8]) -> Result<Fill, LogError> {
        fill(&mut self.input, buf).map_err(|source| LogError::Io {
            path: self.path.clone(),
            op: "read frame",
            source,
        })
    }

    /// A frame header that cannot be right: a torn tail if the rest of the file is zeros,
    /// else corruption at this frame.
    fn bad_frame(
        &mut self,
        head: &[u8; FRAME_HEADER_BYTES],
        what: String,
    ) -> Result<Option<Frame<'_>>, LogError> {
        if head.iter().all(|&b| b == 0) && self.rest_is_zero()? {
            return Ok(self.end(true));
        }
        Err(self.corrupt(format!(
            "{what}, with {} bytes from here to the end of the file: the log is corrupt here, \
             not torn",
            self.file_len.saturating_sub(self.offset)
        )))
    }

    /// True if every byte left in the input is zero (reads it to the end).
    fn rest_is_zero(&mut self) -> Result<bool, LogError> {
        let mut buf = [0u8; 4096];
        loop {
            match self.read_exact(&mut buf)? {
                Fill::Full => {
                    if buf.iter().any(|&b| b != 0) {
                        return Ok(false);
                    }
                }
                Fill::Short(n) => return Ok(buf[..n].iter().all(|&b| b == 0)),
            }
        }
    }

    fn corrupt(&mut self, message: String) -> LogError {
        self.done = true;
        LogError::Corrupt {
            path: self.path.clone(),
            offset: self.offset,
            message,
        }
    }

    fn end(&mut self, torn: bool) -> Option<Frame<'_>> {
        self.done = true;
        self.torn_tail = torn;
        None
    }

    /// True if the log ended in a partial or corrupt frame after the last good one.
    pub fn torn_tail(&self) -> bool {
        self.torn_tail
    }

    /// Good frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }

    /// Good tick frames read so far.
    pub fn ticks_read(&self) -> u64 {
        self.ticks
    }

    /// Good event frames read so far.
    pub fn events_read(&self) -> u64 {
        self.events
    }

    /// Byte offset just past the last good frame.
    pub fn good_bytes(&self) -> u64 {
        self.offset
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reads every event of the log (a first pass for replay and export).
    pub fn read_events(path: &Path) -> Result<(LogHeader, Vec<LogEvent>), LogError> {
        let (header, mut r) = Self::open(path)?;
        let mut events = Vec::new();
        while let Some(f) = r.next_frame()? {
            if let Frame::Event(e) = f {
                events.push(e);
            }
        }
        Ok((header, events))
    }
}
