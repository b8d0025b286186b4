//! The runtime tested once, generically, with a test device in a real bridge process (this test
//! binary re-executed as the bridge) and the test as the commander over a real iceoryx2 link:
//! the silence watchdog (hold, land, FLAG_FAILSAFE and when it clears), the stop policy
//! (landing on SIGTERM, a timeout naming the drone, a second signal), the counters line, and
//! socket readiness between ticks.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use clap::{Args, FromArgMatches};
use coflyers_bridge_runtime::{BridgeArgs, Device, Now, OpenContext, Sources, Token, run_status};
use coflyers_wire::clock::unix_ns;
use coflyers_wire::fleet::options::OptionReader;
use coflyers_wire::fleet::{BridgeKind, FleetFile, open_commander_link};
use coflyers_wire::link::{CommanderLink, LinkTiming};
use coflyers_wire::message::{CommandKind, DroneCommand, DroneState};

/// The test device's own arguments (none: everything comes from `bridge_options`).
#[derive(Args, Debug, Clone, Default)]
struct TestArgs {}

/// Drones that take off on TAKEOFF (flying after 3 ticks) and land 10 ticks after LAND,
/// except the `stuck` ones, which never come down; a UDP socket whose datagrams are counted.
struct TestDevice {
    ids: Vec<u32>,
    flying: Vec<bool>,
    landing_in: Vec<Option<u32>>,
    climbing_in: Vec<Option<u32>>,
    stuck: Vec<u32>,
    holds: u64,
    socket: UdpSocket,
    datagrams: u64,
    stall_at_tick: Option<u64>,
    ticks: u64,
    period_ms: u64,
}

impl TestDevice {
    fn index(&self, id: u32) -> Option<usize> {
        self.ids.iter().position(|&d| d == id)
    }
}

impl Device for TestDevice {
    type Args = TestArgs;
    const PROGRAM: &'static str = "test-bridge";
    const KIND: BridgeKind = BridgeKind::Sim;
    const OPTION_KEYS: &'static [&'static str] = &["stuck", "stall_at_tick"];

    fn open(ctx: &OpenContext<'_>, _args: &TestArgs) -> anyhow::Result<Self> {
        let r = OptionReader::new(ctx.entry, Self::PROGRAM);
        let n = ctx.entry.drones.len();
        let socket = UdpSocket::bind("127.0.0.1:0")?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            ids: ctx.entry.drones.clone(),
            flying: vec![false; n],
            landing_in: vec![None; n],
            climbing_in: vec![None; n],
            stuck: r.integers::<u32>("stuck", ..)?.unwrap_or_default(),
            holds: 0,
            socket,
            datagrams: 0,
            stall_at_tick: r.integer::<u64>("stall_at_tick", 1..)?,
            ticks: 0,
            period_ms: (1e3 / ctx.rate_hz) as u64,
        })
    }

    fn drone_ids(&self) -> &[u32] {
        &self.ids
    }

    fn describe(&self) -> String {
        format!("test drones on udp {}", self.socket.local_addr().unwrap())
    }

    fn register(&mut self, sources: &mut Sources<'_>) -> std::io::Result<()> {
        sources.register_fd(&self.socket).map(|_| ())
    }

    fn on_ready(&mut self, _token: Token, now: Now) -> anyhow::Result<()> {
        self.poll_inputs(now)
    }

    fn poll_inputs(&mut self, _now: Now) -> anyhow::Result<()> {
        let mut b = [0u8; 64];
        while self.socket.recv_from(&mut b).is_ok() {
            self.datagrams += 1;
        }
        Ok(())
    }

    fn apply(&mut self, c: &DroneCommand, _now: Now) {
        let Some(i) = self.index(c.drone) else { return };
        match c.kind {
            CommandKind::TAKEOFF if !self.flying[i] && self.climbing_in[i].is_none() => {
                self.climbing_in[i] = Some(3);
            }
            CommandKind::LAND
                if self.flying[i]
                    && self.landing_in[i].is_none()
                    && !self.stuck.contains(&c.drone) =>
            {
                self.landing_in[i] = Some(10);
            }
            _ => {}
        }
    }

    fn hold(&mut self, _drone: u32, _now: Now) {
        self.holds += 1;
    }

    fn update(&mut self, _now: Now) -> anyhow::Result<()> {
        self.ticks += 1;
        if self.stall_at_tick == Some(self.ticks) {
            std::thread::sleep(Duration::from_millis(3 * self.period_ms));
        }
        for i in 0..self.ids.len() {
            if let Some(k) = self.climbing_in[i] {
                self.climbing_in[i] = k.checked_sub(1);
                self.flying[i] |= k == 0;
            }
            if let Some(k) = self.landing_in[i] {
                self.landing_in[i] = k.checked_sub(1);
                self.flying[i] &= k != 0;
            }
        }
        Ok(())
    }

    fn publish(&mut self, now: Now, out: &mut [DroneState]) -> usize {
        for (k, o) in out.iter_mut().zip(0..self.ids.len()) {
            *k = DroneState {
                drone: self.ids[o],
                flags: if self.flying[o] {
                    DroneState::FLAG_FLYING
                } else {
                    0
                },
                stamp_ns: now.unix_ns,
                battery_frac: 1.0,
                ..DroneState::default()
            };
        }
        self.ids.len()
    }

    fn write_counters(&self, out: &mut String) {
        out.push_str(&format!(
            " | test holds {} datagrams {}",
            self.holds, self.datagrams
        ));
    }
}

const CHILD_ENV: &str = "RUNTIME_TEST_BRIDGE_ARGS";

/// Not a test: the bridge process, when this binary is re-executed with [`CHILD_ENV`] set.
#[test]
fn bridge_process_entry() {
    let Ok(args) = std::env::var(CHILD_ENV) else {
        return;
    };
    let argv = std::iter::once("test-bridge").chain(args.split('\u{1f}'));
    let cmd = BridgeArgs::<TestArgs>::augment_args(clap::Command::new("test-bridge"));
    let m = cmd.try_get_matches_from(argv).expect("bridge arguments");
    let args = BridgeArgs::<TestArgs>::from_arg_matches(&m).expect("bridge arguments");
    std::process::exit(i32::from(run_status::<TestDevice>(&args)));
}

/// A bridge process on a fresh fleet file, and the commander's end of its link.
struct Rig {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
    link: Box<dyn CommanderLink>,
    latest: [DroneState; 2],
    _dir: tempfile::TempDir,
}

impl Rig {
    fn start(test: &str, options: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let name = format!("rt{test}{}", std::process::id());
        let path = dir.path().join("fleet.toml");
        std::fs::write(
            &path,
            format!(
                "[[fleet]]\nname = \"{name}\"\nbridge = \"sim\"\nlink = \"iceoryx2\"\ndrones = \"0-1\"\n\
                 [fleet.bridge_options]\nrate_hz = 50\n{options}"
            ),
        )
        .unwrap();
        let file = FleetFile::load(&path).unwrap();
        let link = open_commander_link(
            file.fleet(&name).unwrap(),
            &file.base_dir(),
            LinkTiming::default(),
        )
        .unwrap();
        let args = [path.to_str().unwrap(), "--fleet", &name].join("\u{1f}");
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["bridge_process_entry", "--exact", "--nocapture"])
            .env(CHILD_ENV, args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            lines,
            seen: Vec::new(),
            link,
            latest: [DroneState::default(); 2],
            _dir: dir,
        }
    }

    /// Waits (bounded) for a stderr line containing `needle`; returns it.
    fn line(&mut self, needle: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(30);
        if let Some(l) = self.seen.iter().find(|l| l.contains(needle)) {
            return l.clone();
        }
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if l.contains(needle) {
                        return l;
                    }
                }
                Err(_) => panic!("no line with `{needle}` within 30 s: {:#?}", self.seen),
            }
        }
    }

    /// Every stderr line so far (after the process ended: all of them).
    fn drain(&mut self) -> &[String] {
        self.seen.extend(self.lines.try_iter());
        &self.seen
    }

    /// Commander ticks (20 ms) sending `kind` to the drones in `to` (none: silence) until
    /// `cond` holds on the newest states (bounded).
    fn until(
        &mut self,
        what: &str,
        to: &[u32],
        kind: CommandKind,
        cond: impl Fn(&[DroneState; 2]) -> bool,
    ) {
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut tick = 0;
        loop {
            let latest = &mut self.latest;
            self.link
                .poll(unix_ns(), &mut |s| {
                    if let Some(slot) = latest.get_mut(s.drone as usize) {
                        *slot = *s;
                    }
                })
                .unwrap();
            if cond(&self.latest) {
                return;
            }
            tick += 1;
            let cmds: Vec<DroneCommand> = to
                .iter()
                .map(|&drone| DroneCommand {
                    drone,
                    kind,
                    tick,
                    stamp_ns: unix_ns(),
                    values: [1.0; 16],
                })
                .collect();
            if !cmds.is_empty() {
                self.link.send(&cmds, unix_ns()).unwrap();
            }
            self.link.heartbeat(unix_ns()).unwrap();
            assert!(
                Instant::now() < deadline,
                "timed out waiting for {what}: {:?}",
                self.latest
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn signal(&self, sig: libc::c_int) {
        // SAFETY: signalling our own child by its pid.
        assert_eq!(
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) },
            0
        );
    }

    /// Waits (bounded) for the exit and returns its code.
    fn exit_code(&mut self) -> Option<i32> {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.code();
            }
            assert!(
                Instant::now() < deadline,
                "the bridge did not exit: {:#?}",
                self.drain()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn flying(s: &DroneState) -> bool {
    s.flags & DroneState::FLAG_FLYING != 0
}

fn failsafe(s: &DroneState) -> bool {
    s.flags & DroneState::FLAG_FAILSAFE != 0
}

#[test]
fn silence_holds_then_lands_and_the_landed_drone_carries_no_failsafe_into_the_next_flight() {
    let mut r = Rig::start("silence", "silence_hover_s = 0.3\nsilence_land_s = 1.0\n");
    r.line("test drones on udp");
    r.until("drone 0 flying", &[0, 1], CommandKind::TAKEOFF, |s| {
        flying(&s[0]) && flying(&s[1])
    });
    // Drone 1 keeps hearing from the commander; drone 0 does not: held, flagged, then landed.
    r.until(
        "drone 0 held with FAILSAFE",
        &[1],
        CommandKind::HOVER,
        |s| failsafe(&s[0]) && flying(&s[0]),
    );
    r.until("drone 0 landed", &[1], CommandKind::HOVER, |s| {
        !flying(&s[0])
    });
    assert!(
        !failsafe(&r.latest[0]),
        "a confirmed landing clears FAILSAFE: {:?}",
        r.latest[0]
    );
    assert!(
        !failsafe(&r.latest[1]) && flying(&r.latest[1]),
        "drone 1 was commanded: {:?}",
        r.latest[1]
    );
    // A new commander's takeoff flies, without a stale failsafe.
    r.until("drone 0 flying again", &[0, 1], CommandKind::TAKEOFF, |s| {
        flying(&s[0])
    });
    assert!(!failsafe(&r.latest[0]));
    // Each action said once, naming the drone.
    r.line("drone 0: no command for 0.3 s: holding position");
    r.line("drone 0: no command for 1 s: landing");
    r.signal(libc::SIGTERM);
    r.until("both landed", &[], CommandKind::NONE, |s| {
        !flying(&s[0]) && !flying(&s[1])
    });
    assert_eq!(r.exit_code(), Some(0));
    let lines = r.drain();
    let said = |n: &str| lines.iter().filter(|l| l.contains(n)).count();
    assert_eq!(said("drone 0: no command for 0.3 s"), 1, "{lines:#?}");
    assert_eq!(said("drone 1: no command"), 0, "{lines:#?}");
    let stop = lines.iter().find(|l| l.contains("stopped;")).unwrap();
    assert!(
        stop.contains("silence holds 1 lands 1") && stop.contains("test holds 1"),
        "{stop}"
    );
}

#[test]
fn sigterm_lands_what_flies_exits_0_and_reports_counters_overruns_and_readiness() {
    let mut r = Rig::start("stop", "stall_at_tick = 5\n");
    let up = r.line("test drones on udp");
    let addr = up
        .split("udp ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .to_string();
    r.until("both flying", &[0, 1], CommandKind::TAKEOFF, |s| {
        flying(&s[0]) && flying(&s[1])
    });
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    for _ in 0..5 {
        tx.send_to(b"x", &addr).unwrap();
        std::thread::sleep(Duration::from_millis(7));
    }
    r.signal(libc::SIGTERM);
    r.line("stop requested: landing drones [0, 1]");
    // Commands during the stop are not applied: a TAKEOFF stream does not keep them up.
    r.until("both landed", &[0, 1], CommandKind::TAKEOFF, |s| {
        !flying(&s[0]) && !flying(&s[1])
    });
    assert_eq!(r.exit_code(), Some(0));
    let lines = r.drain().to_vec();
    let stop = lines.iter().find(|l| l.contains("stopped;")).unwrap();
    let number = |key: &str| -> u64 {
        let rest = stop
            .split(key)
            .nth(1)
            .unwrap_or_else(|| panic!("no `{key}` in {stop}"));
        let word = rest.trim().split(' ').next().unwrap();
        word.trim_end_matches(|c: char| !c.is_ascii_digit())
            .parse()
            .unwrap()
    };
    assert!(
        number("overruns") >= 1,
        "a tick stalled for 3 periods: {stop}"
    );
    assert!(number("missed") >= 1, "{stop}");
    assert!(number("ticks") > 10, "{stop}");
    assert!(number("after stop") >= 1, "{stop}");
    assert_eq!(number("datagrams"), 5, "{stop}");
    assert!(
        number("ready wakes") >= 1,
        "datagrams between ticks wake the loop: {stop}"
    );
}

#[test]
fn a_drone_that_does_not_confirm_its_landing_is_named_and_the_exit_is_non_zero() {
    let mut r = Rig::start("stuck", "stuck = [1]\nstop_timeout_s = 1.0\n");
    r.until("both flying", &[0, 1], CommandKind::TAKEOFF, |s| {
        flying(&s[0]) && flying(&s[1])
    });
    r.signal(libc::SIGINT);
    assert_eq!(r.exit_code(), Some(1));
    let lines = r.drain();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("stop: drones [1] did not confirm their landing within 1 s")),
        "{lines:#?}"
    );
}

#[test]
fn a_second_signal_exits_at_once() {
    let mut r = Rig::start("second", "stuck = [0]\nstop_timeout_s = 120\n");
    r.until("drone 0 flying", &[0], CommandKind::TAKEOFF, |s| {
        flying(&s[0])
    });
    r.signal(libc::SIGINT);
    r.line("stop requested: landing drones [0]");
    r.signal(libc::SIGINT);
    assert_eq!(
        r.exit_code(),
        Some(coflyers_bridge_runtime::FORCED_EXIT_CODE)
    );
}

#[test]
fn bad_common_settings_are_refused_naming_the_rule() {
    for (options, needle) in [
        (
            "silence_hover_s = 2\nsilence_land_s = 1\n",
            "need 0 < silence_hover_s < silence_land_s",
        ),
        ("silence_hold_s = 1\n", "renamed `silence_hover_s`"),
        ("speed = 3\n", "bridge_options.speed"),
    ] {
        let mut r = Rig::start("bad", options);
        assert_eq!(r.exit_code(), Some(1), "{options}");
        let lines = r.drain();
        assert!(
            lines.iter().any(|l| l.contains(needle)),
            "{options}: {lines:#?}"
        );
    }
    let rate = coflyers_bridge_runtime::Settings {
        rate_hz: 5.0,
        silence_hover_s: 0.5,
        silence_land_s: 3.0,
        stop_timeout_s: 30.0,
    };
    assert!(
        rate.validate()
            .unwrap_err()
            .contains("must be in [20, 1000]")
    );
}
