//! The Tello text SDK (spec §5.5, §8): request encoding, reply decoding, the state string, and a
//! per-Tello request queue.
//!
//! Encoding choice (spec §9 leaves the original's `rc %f %f %f %f` in a NUL-padded 64-byte
//! datagram unverified): every request is plain ASCII with no NUL and no padding, and `rc`
//! carries four integers in −100..=100 (`rc 0 -25 40 0`), which is how the public SDK guide
//! writes it and how independent clients (djitellopy) send it.
//!
//! How `rc` and requests interleave: the SDK is sequential, so at most one request that
//! expects a reply (`command`, `takeoff`, `land`, `battery?`) is outstanding per Tello. While
//! one is outstanding no `rc` goes out (the Tello ignores sticks during its own takeoff and
//! landing anyway); between requests `rc` streams at the configured rate. `emergency` is the
//! exception: it is sent the moment it is asked for, whatever is outstanding, repeated on the
//! next polls, and never waits for a reply; it empties the queue.

use std::fmt::Write as _;
use std::io;
use std::net::{SocketAddr, UdpSocket};

/// Longest request we send (`rc -100 -100 -100 -100` is 23 bytes).
pub const MAX_REQUEST_LEN: usize = 32;

/// One SDK request that expects a reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// `command`: enter SDK mode.
    Command,
    /// `takeoff`: the Tello climbs on its own and answers when done.
    Takeoff,
    /// `land`: the Tello's own autoland; it answers when down.
    Land,
    /// `battery?`: the charge in percent.
    Battery,
}

impl Request {
    /// The bytes on the wire.
    pub const fn text(self) -> &'static str {
        match self {
            Self::Command => "command",
            Self::Takeoff => "takeoff",
            Self::Land => "land",
            Self::Battery => "battery?",
        }
    }

    /// True for requests whose reply comes only after a manoeuvre (longer timeout).
    pub const fn is_motion(self) -> bool {
        matches!(self, Self::Takeoff | Self::Land)
    }
}

/// The `emergency` request (motors off at once).
pub const EMERGENCY: &str = "emergency";

/// Writes `rc a b c d` with each value rounded and clamped to −100..=100 into `buf`; returns
/// the used length. Non-finite values become 0.
pub fn encode_rc(rc: [f64; 4], buf: &mut [u8; MAX_REQUEST_LEN]) -> usize {
    struct W<'a> {
        buf: &'a mut [u8; MAX_REQUEST_LEN],
        len: usize,
    }
    impl std::fmt::Write for W<'_> {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            let end = self.len + s.len();
            if end > self.buf.len() {
                return Err(std::fmt::Error);
            }
            self.buf[self.len..end].copy_from_slice(s.as_bytes());
            self.len = end;
            Ok(())
        }
    }
    let v = rc.map(rc_value);
    let mut w = W { buf, len: 0 };
    // Cannot fail: 23 bytes at most fit in 32.
    let _ = write!(w, "rc {} {} {} {}", v[0], v[1], v[2], v[3]);
    w.len
}

/// One stick value: rounded, clamped to −100..=100, 0 when not finite.
pub fn rc_value(x: f64) -> i32 {
    if x.is_finite() {
        x.round().clamp(-100.0, 100.0) as i32
    } else {
        0
    }
}

/// A decoded reply to a request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reply {
    /// `ok`.
    Ok,
    /// `error` or `error <reason>` (reason not kept).
    Error,
    /// A number (answer to a read command such as `battery?`).
    Number(f64),
}

/// Decodes a reply datagram (`ok`, `error…`, a number; trailing whitespace / CR LF / NUL
/// ignored). `None` for anything else.
pub fn decode_reply(bytes: &[u8]) -> Option<Reply> {
    let text = std::str::from_utf8(bytes).ok()?;
    let t = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
    if t.eq_ignore_ascii_case("ok") {
        Some(Reply::Ok)
    } else if t
        .as_bytes()
        .get(..5)
        .is_some_and(|b| b.eq_ignore_ascii_case(b"error"))
    {
        // Bytes, not a str slice: byte 5 may fall inside a character (found by fuzzing).
        Some(Reply::Error)
    } else {
        t.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .map(Reply::Number)
    }
}

/// One parsed Tello state string, in the guide's units (spec §8).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TelloState {
    /// SDK 2.0 mission-pad fields were present (`mid`, `x`, `y`, `z`, `mpry`).
    pub has_mission_pad: bool,
    /// Mission pad id (−2 when detection is off); 0 without the pad fields.
    pub mid: i32,
    /// Pitch, roll, yaw, deg (the Tello's own frame; yaw clockwise positive).
    pub pitch_deg: f64,
    pub roll_deg: f64,
    pub yaw_deg: f64,
    /// Speeds vgx, vgy, vgz as sent (commonly read as dm/s; the guide gives no unit).
    pub vg_dmps: [f64; 3],
    /// Lowest and highest temperature, °C.
    pub temp_c: [f64; 2],
    /// Time-of-flight distance, cm.
    pub tof_cm: f64,
    /// Height, cm.
    pub h_cm: f64,
    /// Battery, percent.
    pub battery_pct: f64,
    /// Barometer altitude, m.
    pub baro_m: f64,
    /// Motor-on time, s.
    pub time_s: f64,
    /// Accelerations agx, agy, agz, 0.001 g.
    pub ag_mg: [f64; 3],
}

/// The fields of the SDK 1.3 string, in order; all are required.
const FIELDS_13: [&str; 16] = [
    "pitch", "roll", "yaw", "vgx", "vgy", "vgz", "templ", "temph", "tof", "h", "bat", "baro",
    "time", "agx", "agy", "agz",
];

/// Parses a state string strictly: SDK 1.3 (`pitch:…;…;agz:…;`) or SDK 2.0 with the
/// `mid:…;x:…;y:…;z:…;mpry:a,b,c;` prefix; every field present exactly once, in the guide's
/// order, each a finite number; CR LF / NUL at the end allowed. `None` for anything else.
pub fn parse_state(bytes: &[u8]) -> Option<TelloState> {
    let text = std::str::from_utf8(bytes).ok()?;
    let text = text.trim_end_matches(['\r', '\n', '\0', ' ']);
    let text = text.strip_suffix(';').unwrap_or(text);
    let mut parts = text.split(';');
    let mut s = TelloState::default();
    let mut first = parts.next()?;
    if let Some(mid) = first.strip_prefix("mid:") {
        s.has_mission_pad = true;
        s.mid = mid.parse().ok()?;
        for key in ["x", "y", "z"] {
            let (k, v) = parts.next()?.split_once(':')?;
            if k != key || v.parse::<i32>().is_err() {
                return None;
            }
        }
        let (k, v) = parts.next()?.split_once(':')?;
        if k != "mpry" {
            return None;
        }
        let mut n = 0;
        for p in v.split(',') {
            p.parse::<i32>().ok()?;
            n += 1;
        }
        if n != 3 {
            return None;
        }
        first = parts.next()?;
    }
    let mut values = [0.0f64; 16];
    let mut field = Some(first);
    for (i, key) in FIELDS_13.iter().enumerate() {
        let (k, v) = field?.split_once(':')?;
        if k != *key {
            return None;
        }
        let x: f64 = v.parse().ok()?;
        if !x.is_finite() {
            return None;
        }
        values[i] = x;
        field = parts.next();
    }
    if field.is_some() {
        return None;
    }
    s.pitch_deg = values[0];
    s.roll_deg = values[1];
    s.yaw_deg = values[2];
    s.vg_dmps = [values[3], values[4], values[5]];
    s.temp_c = [values[6], values[7]];
    s.tof_cm = values[8];
    s.h_cm = values[9];
    s.battery_pct = values[10];
    s.baro_m = values[11];
    s.time_s = values[12];
    s.ag_mg = [values[13], values[14], values[15]];
    Some(s)
}

/// True if the datagram looks like a state string rather than a reply (it has `key:value`).
pub fn looks_like_state(bytes: &[u8]) -> bool {
    bytes.contains(&b':')
}

/// Timeouts and retries of a [`RequestQueue`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueueTiming {
    /// Reply timeout of `command` and `battery?`, s.
    pub reply_timeout_s: f64,
    /// Reply timeout of `takeoff` and `land` (the Tello answers when the manoeuvre is done), s.
    pub motion_timeout_s: f64,
    /// Sends of one request before it is reported failed.
    pub attempts: u32,
    /// How many times `emergency` is sent (on consecutive polls).
    pub emergency_repeats: u32,
    /// `rc` stream rate, Hz.
    pub rc_rate_hz: f64,
}

impl Default for QueueTiming {
    fn default() -> Self {
        Self {
            reply_timeout_s: 0.5,
            motion_timeout_s: 10.0,
            attempts: 3,
            emergency_repeats: 3,
            rc_rate_hz: 50.0,
        }
    }
}

/// How a request ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Answered `ok` (or a number, for reads).
    Ok(Request, Option<f64>),
    /// Answered `error`.
    Error(Request),
    /// No answer after every attempt.
    TimedOut(Request),
}

/// Counters of one Tello's SDK traffic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SdkStats {
    /// Requests sent (retries included).
    pub requests_sent: u64,
    /// Retries after a timeout.
    pub retries: u64,
    /// `rc` datagrams sent.
    pub rc_sent: u64,
    /// `emergency` datagrams sent.
    pub emergency_sent: u64,
    /// Replies matched to the outstanding request.
    pub replies: u64,
    /// Replies with nothing outstanding, or of the wrong kind (a number to `takeoff`).
    pub unexpected_replies: u64,
    /// State strings parsed and applied.
    pub states: u64,
    /// Datagrams from this Tello's IP that were neither a reply from its command port nor a
    /// valid state string.
    pub garbled: u64,
    /// Send failures (socket errors).
    pub send_errors: u64,
    /// Requests refused because the queue was full.
    pub queue_full: u64,
}

const QUEUE_CAP: usize = 8;

#[derive(Clone, Copy, Debug)]
struct Outstanding {
    request: Request,
    sent_ns: u64,
    attempts: u32,
}

/// One Tello's request queue: one outstanding request at a time, matched to its reply by the
/// caller (which demultiplexes by source address), retried on timeout; `rc` between requests at
/// the configured rate; `emergency` at once. Fixed capacity, no allocation.
#[derive(Debug)]
pub struct RequestQueue {
    timing: QueueTiming,
    queue: [Option<Request>; QUEUE_CAP],
    head: usize,
    len: usize,
    outstanding: Option<Outstanding>,
    emergency_left: u32,
    rc: Option<[f64; 4]>,
    last_rc_ns: Option<u64>,
    rc_period_ns: u64,
    stats: SdkStats,
}

impl RequestQueue {
    /// An empty queue.
    pub fn new(timing: QueueTiming) -> Self {
        let rate = if timing.rc_rate_hz.is_finite() && timing.rc_rate_hz > 0.0 {
            timing.rc_rate_hz
        } else {
            50.0
        };
        Self {
            timing,
            queue: [None; QUEUE_CAP],
            head: 0,
            len: 0,
            outstanding: None,
            emergency_left: 0,
            rc: None,
            last_rc_ns: None,
            rc_period_ns: (1e9 / rate) as u64,
            stats: SdkStats::default(),
        }
    }

    /// Appends a request (never dropped: a full queue is refused and counted, returning false).
    pub fn push(&mut self, request: Request) -> bool {
        if self.len == QUEUE_CAP {
            self.stats.queue_full += 1;
            return false;
        }
        self.queue[(self.head + self.len) % QUEUE_CAP] = Some(request);
        self.len += 1;
        true
    }

    /// Asks for `emergency`: sent on the next [`RequestQueue::pump`] and repeated; empties the
    /// queue and forgets the outstanding request; stops the `rc` stream.
    pub fn emergency(&mut self) {
        self.emergency_left = self.timing.emergency_repeats.max(1);
        self.queue = [None; QUEUE_CAP];
        self.len = 0;
        self.outstanding = None;
        self.rc = None;
    }

    /// Sets the sticks to stream (`None` stops the stream).
    pub fn set_rc(&mut self, rc: Option<[f64; 4]>) {
        self.rc = rc;
    }

    /// The request awaiting its reply.
    pub fn outstanding(&self) -> Option<Request> {
        self.outstanding.map(|o| o.request)
    }

    /// True if the request is outstanding or queued.
    pub fn contains(&self, request: Request) -> bool {
        self.outstanding() == Some(request)
            || (0..self.len).any(|k| self.queue[(self.head + k) % QUEUE_CAP] == Some(request))
    }

    /// Nothing outstanding or queued.
    pub fn is_idle(&self) -> bool {
        self.outstanding.is_none() && self.len == 0
    }

    /// Counters.
    pub fn stats(&self) -> SdkStats {
        self.stats
    }

    /// Counts a state string (applied) or a garbled datagram.
    pub fn count_state(&mut self, ok: bool) {
        if ok {
            self.stats.states += 1;
        } else {
            self.stats.garbled += 1;
        }
    }

    /// Hands a reply from this Tello; returns the outcome if it answered the outstanding request.
    pub fn on_reply(&mut self, reply: Reply) -> Option<Outcome> {
        let Some(o) = self.outstanding else {
            self.stats.unexpected_replies += 1;
            return None;
        };
        let outcome = match (o.request, reply) {
            (r, Reply::Ok) => Outcome::Ok(r, None),
            (r, Reply::Error) => Outcome::Error(r),
            (Request::Battery, Reply::Number(x)) => Outcome::Ok(Request::Battery, Some(x)),
            (_, Reply::Number(_)) => {
                self.stats.unexpected_replies += 1;
                return None;
            }
        };
        self.stats.replies += 1;
        self.outstanding = None;
        Some(outcome)
    }

    /// Sends what is due to `to` over `socket`: `emergency` first, then a retry or the next
    /// queued request, else `rc` at the stream rate. Returns the outcome of a request that
    /// timed out for good. Never blocks, never allocates.
    pub fn pump(&mut self, socket: &UdpSocket, to: SocketAddr, now_ns: u64) -> Option<Outcome> {
        if self.emergency_left > 0 {
            self.emergency_left -= 1;
            self.send(socket, to, EMERGENCY.as_bytes());
            self.stats.emergency_sent += 1;
            return None;
        }
        let mut result = None;
        if let Some(mut o) = self.outstanding {
            let timeout_s = if o.request.is_motion() {
                self.timing.motion_timeout_s
            } else {
                self.timing.reply_timeout_s
            };
            if now_ns.saturating_sub(o.sent_ns) as f64 * 1e-9 >= timeout_s {
                if o.attempts >= self.timing.attempts.max(1) {
                    self.outstanding = None;
                    result = Some(Outcome::TimedOut(o.request));
                } else {
                    o.attempts += 1;
                    o.sent_ns = now_ns;
                    self.outstanding = Some(o);
                    self.stats.retries += 1;
                    self.stats.requests_sent += 1;
                    self.send(socket, to, o.request.text().as_bytes());
                    return None;
                }
            } else {
                return None;
            }
        }
        if self.len > 0 {
            let request = self.queue[self.head].take();
            self.head = (self.head + 1) % QUEUE_CAP;
            self.len -= 1;
            if let Some(request) = request {
                self.outstanding = Some(Outstanding {
                    request,
                    sent_ns: now_ns,
                    attempts: 1,
                });
                self.stats.requests_sent += 1;
                self.send(socket, to, request.text().as_bytes());
                return result;
            }
        }
        if let Some(rc) = self.rc {
            let due = self
                .last_rc_ns
                .is_none_or(|t| now_ns.saturating_sub(t) >= self.rc_period_ns);
            if due {
                let mut buf = [0u8; MAX_REQUEST_LEN];
                let n = encode_rc(rc, &mut buf);
                self.send(socket, to, &buf[..n]);
                self.stats.rc_sent += 1;
                self.last_rc_ns = Some(now_ns);
            }
        }
        result
    }

    fn send(&mut self, socket: &UdpSocket, to: SocketAddr, bytes: &[u8]) {
        match socket.send_to(bytes, to) {
            Ok(_) => {}
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => self.stats.send_errors += 1,
            Err(_) => self.stats.send_errors += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rc_is_four_clamped_integers() {
        let mut b = [0u8; MAX_REQUEST_LEN];
        let n = encode_rc([12.4, -250.0, f64::NAN, 99.6], &mut b);
        assert_eq!(&b[..n], b"rc 12 -100 0 100");
        let n = encode_rc([-100.0; 4], &mut b);
        assert_eq!(&b[..n], b"rc -100 -100 -100 -100");
    }

    #[test]
    fn replies_decode() {
        assert_eq!(decode_reply(b"ok"), Some(Reply::Ok));
        assert_eq!(decode_reply(b"ok\r\n"), Some(Reply::Ok));
        assert_eq!(decode_reply(b"error Not joystick"), Some(Reply::Error));
        assert_eq!(decode_reply(b"87\r\n"), Some(Reply::Number(87.0)));
        assert_eq!(decode_reply(b"okay"), None);
        assert_eq!(decode_reply(b"\xff\xfe"), None);
        // A multi-byte character across byte 5 (a fuzzer's find: it used to panic the bridge).
        assert_eq!(decode_reply(b"\x02\n\x00;\xca\x85\x02t\x00\x02t"), None);
        assert_eq!(decode_reply("erro\u{285}r".as_bytes()), None);
        assert_eq!(decode_reply(b"ERROR not joystick"), Some(Reply::Error));
    }

    const S20: &[u8] = b"mid:-2;x:-200;y:-200;z:-200;mpry:0,0,0;pitch:1;roll:-2;yaw:45;vgx:3;vgy:0;vgz:-1;templ:60;temph:62;tof:80;h:70;bat:87;baro:12.34;time:5;agx:-1.00;agy:2.00;agz:-998.00;\r\n";
    const S13: &[u8] = b"pitch:0;roll:0;yaw:-90;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:55;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;\r\n";

    #[test]
    fn state_strings_of_both_sdks_parse() {
        let s = parse_state(S20).unwrap();
        assert!(s.has_mission_pad);
        assert_eq!(s.mid, -2);
        assert_eq!((s.pitch_deg, s.roll_deg, s.yaw_deg), (1.0, -2.0, 45.0));
        assert_eq!(s.h_cm, 70.0);
        assert_eq!(s.battery_pct, 87.0);
        assert_eq!(s.ag_mg[2], -998.0);
        let s = parse_state(S13).unwrap();
        assert!(!s.has_mission_pad);
        assert_eq!(s.yaw_deg, -90.0);
        assert_eq!(s.battery_pct, 55.0);
    }

    #[test]
    fn garbled_state_strings_are_refused() {
        for bad in [
            &b"pitch:0;roll:0"[..],
            b"mid:-2;x:1;y:1;z:1;mpry:0,0;pitch:0;roll:0;yaw:-90;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:55;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;",
            b"pitch:0;roll:0;yaw:-90;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:xx;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;",
            b"pitch:0;roll:0;yaw:-90;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:55;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;extra:1;",
            b"roll:0;pitch:0;yaw:-90;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:55;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;",
            b"pitch:0;roll:0;yaw:nan;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:55;baro:1.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;",
            b"",
            b"ok",
        ] {
            assert!(parse_state(bad).is_none(), "{:?}", String::from_utf8_lossy(bad));
        }
    }

    fn pair() -> (UdpSocket, UdpSocket) {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap();
        let b = UdpSocket::bind("127.0.0.1:0").unwrap();
        b.set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .unwrap();
        (a, b)
    }

    fn recv(b: &UdpSocket) -> String {
        let mut buf = [0u8; 64];
        let (n, _) = b.recv_from(&mut buf).unwrap();
        String::from_utf8_lossy(&buf[..n]).into_owned()
    }

    #[test]
    fn one_outstanding_request_then_rc_and_emergency_jumps_the_queue() {
        let (a, b) = pair();
        let to = b.local_addr().unwrap();
        let mut q = RequestQueue::new(QueueTiming::default());
        q.set_rc(Some([0.0, 10.0, 0.0, 0.0]));
        assert!(q.push(Request::Takeoff));
        assert!(q.push(Request::Land));
        assert_eq!(q.pump(&a, to, 0), None);
        assert_eq!(recv(&b), "takeoff");
        // Outstanding: nothing more goes out, not even rc.
        assert_eq!(q.pump(&a, to, 1_000_000), None);
        assert_eq!(q.stats().rc_sent, 0);
        assert_eq!(
            q.on_reply(Reply::Ok),
            Some(Outcome::Ok(Request::Takeoff, None))
        );
        q.pump(&a, to, 2_000_000);
        assert_eq!(recv(&b), "land");
        q.emergency();
        q.pump(&a, to, 3_000_000);
        assert_eq!(recv(&b), "emergency");
        assert!(q.is_idle());
        assert_eq!(q.on_reply(Reply::Ok), None);
        assert_eq!(q.stats().unexpected_replies, 1);
    }

    #[test]
    fn timeouts_retry_then_report() {
        let (a, b) = pair();
        let to = b.local_addr().unwrap();
        let timing = QueueTiming {
            reply_timeout_s: 0.1,
            attempts: 2,
            ..Default::default()
        };
        let mut q = RequestQueue::new(timing);
        q.push(Request::Command);
        q.pump(&a, to, 0);
        assert_eq!(recv(&b), "command");
        assert_eq!(q.pump(&a, to, 50_000_000), None);
        assert_eq!(q.pump(&a, to, 100_000_000), None);
        assert_eq!(recv(&b), "command");
        assert_eq!(q.stats().retries, 1);
        assert_eq!(
            q.pump(&a, to, 200_000_000),
            Some(Outcome::TimedOut(Request::Command))
        );
        assert!(q.is_idle());
    }

    #[test]
    fn rc_streams_at_its_rate_when_idle() {
        let (a, b) = pair();
        let to = b.local_addr().unwrap();
        let mut q = RequestQueue::new(QueueTiming {
            rc_rate_hz: 10.0,
            ..Default::default()
        });
        q.set_rc(Some([1.0, 2.0, 3.0, 4.0]));
        for k in 0..10u64 {
            q.pump(&a, to, k * 20_000_000);
        }
        // 0..180 ms at 10 Hz: sent at 0 and 100 ms.
        assert_eq!(q.stats().rc_sent, 2);
        assert_eq!(recv(&b), "rc 1 2 3 4");
    }
}
