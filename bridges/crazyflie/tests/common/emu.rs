//! The Crazyflie emulator (tests/peers/crazyflie_emulator.py) as a child process, with its
//! control port.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

pub const PEERS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peers");

pub struct Emulator {
    child: Child,
    control: UdpSocket,
    control_addr: SocketAddr,
    /// The Crazyflies' UDP addresses, in --cf order.
    pub cfs: Vec<SocketAddr>,
}

impl Emulator {
    /// Starts `n` Crazyflies on kernel-chosen loopback ports, plus `extra` arguments.
    pub fn start(n: usize, extra: &[&str]) -> Emulator {
        let mut cmd = Command::new(coflyers_testkit::python::stdlib_python());
        cmd.arg(format!("{PEERS}/crazyflie_emulator.py"));
        for _ in 0..n {
            cmd.args(["--cf", "127.0.0.1:0"]);
        }
        cmd.args(["--control-port", "0", "--status-period-s", "0"])
            .args(extra);
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting the emulator");
        let mut out = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut line = String::new();
        out.read_line(&mut line)
            .expect("reading the emulator's ready line");
        let ready: Value =
            serde_json::from_str(&line).unwrap_or_else(|e| panic!("ready line {line:?}: {e}"));
        let cfs = ready["cfs"]
            .as_array()
            .expect("cfs")
            .iter()
            .map(|c| c["addr"].as_str().expect("addr").parse().expect("address"))
            .collect();
        let port = ready["control_port"].as_u64().expect("control port") as u16;
        // Keep reading its stdout so the pipe never fills.
        std::thread::spawn(move || {
            let mut sink = String::new();
            while out.read_line(&mut sink).map(|n| n > 0).unwrap_or(false) {
                sink.clear();
            }
        });
        let control = UdpSocket::bind("127.0.0.1:0").expect("control socket");
        control
            .set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
        Emulator {
            child,
            control,
            control_addr: ([127, 0, 0, 1], port).into(),
            cfs,
        }
    }

    /// The control port.
    pub fn control_port(&self) -> u16 {
        self.control_addr.port()
    }

    /// One control request and its answer.
    pub fn op(&self, msg: Value) -> Value {
        self.control
            .send_to(msg.to_string().as_bytes(), self.control_addr)
            .expect("control send");
        let mut buf = vec![0u8; 1 << 20];
        let n = self.control.recv(&mut buf).expect("control answer");
        let v: Value = serde_json::from_slice(&buf[..n]).expect("control JSON");
        assert_eq!(v["ok"], true, "control op {msg} failed: {v}");
        v
    }

    /// The status object of Crazyflie `i`.
    pub fn status(&self, i: usize) -> Value {
        let name = self.cfs[i].to_string();
        let all = self.op(serde_json::json!({"op": "status"}));
        all["cfs"]
            .as_array()
            .expect("cfs")
            .iter()
            .find(|c| c["cf"] == name.as_str())
            .expect("cf")
            .clone()
    }

    /// Polls `f` until it returns true or `limit` passes; returns the last status either way.
    pub fn wait_for(&self, i: usize, limit: Duration, mut f: impl FnMut(&Value) -> bool) -> Value {
        let end = Instant::now() + limit;
        loop {
            let st = self.status(i);
            if f(&st) || Instant::now() > end {
                return st;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.control.send_to(br#"{"op":"quit"}"#, self.control_addr);
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A JSON array of numbers as f64s.
pub fn vec3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("array");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}
