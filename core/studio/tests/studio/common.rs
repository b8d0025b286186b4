//! Test support: a backend with two statically linked plugins, a studio on an ephemeral
//! loopback port, and a plain HTTP/1.0 client over `TcpStream`.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use coflyers_abi::{ParamSpec, PluginVTable};
use coflyers_lab::{RunRecord, RunSummary, RunTiming};
use coflyers_sim::scenario::Scenario;
use coflyers_sim::world::World;
use coflyers_studio::backend::RunEnd;
use coflyers_studio::{Backend, ParamInfo, PluginInfo, Studio, StudioConfig};

/// The repository's configs/.
pub fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

fn table() -> [(&'static str, &'static PluginVTable, &'static [ParamSpec]); 2] {
    [
        ("vasarhelyi", vasarhelyi::vtable(), &vasarhelyi::PARAMS),
        ("pso", pso::vtable(), &pso::PARAMS),
    ]
}

/// vasarhelyi and pso, linked in.
pub struct TestBackend;

impl Backend for TestBackend {
    fn plugins(&self) -> Vec<PluginInfo> {
        table()
            .iter()
            .map(|(name, _, specs)| PluginInfo {
                name: name.to_string(),
                params: specs.iter().map(ParamInfo::from).collect(),
            })
            .collect()
    }

    fn build_world(&self, scenario: &Scenario) -> Result<World, String> {
        let name = scenario.swarm_algorithm_type.as_str();
        let (_, vt, specs) = table()
            .into_iter()
            .find(|(n, _, _)| *n == name)
            .ok_or_else(|| format!("no plugin `{name}`"))?;
        World::new(scenario, name, specs, &mut |v, c| {
            coflyers_host::Plugin::from_static(vt, v, c)
                .map(|p| Box::new(p) as _)
                .map_err(|e| e.to_string())
        })
        .map_err(|e| coflyers_studio::scenarios::error_chain(&e))
    }

    fn write_run(
        &self,
        out: &Path,
        scenario: &Scenario,
        world: &World,
        wall_s: f64,
        _end: &RunEnd,
    ) -> Result<PathBuf, String> {
        write_run(out, scenario, world, wall_s)
    }
}

/// A run directory as `coflyers sim` writes it (without the CLI's extra summary keys).
pub fn write_run(
    out: &Path,
    scenario: &Scenario,
    world: &World,
    wall_s: f64,
) -> Result<PathBuf, String> {
    let dir = coflyers_lab::run_dir::create(out, &scenario.name).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("scenario.toml"), scenario.to_toml_string())
        .map_err(|e| e.to_string())?;
    let timing = RunTiming {
        simulated_time_s: world.time_s(),
        motion_steps: world.steps_done(),
        upper_steps: world.upper_steps() as u64,
        wall_time_s: wall_s,
    };
    let summary = RunSummary::new(
        &scenario.name,
        scenario.seed,
        scenario.number,
        &world.averages(),
        timing,
    );
    coflyers_lab::write_run(
        &dir,
        &RunRecord {
            scenario: &scenario.name,
            trajectory: world.trajectory(),
            metrics: world.metrics(),
            scene: &world.scene(),
            summary: &summary,
        },
    )
    .map_err(|e| e.to_string())?;
    Ok(dir)
}

/// A studio on 127.0.0.1:0 with the test backend, runs under `runs`.
pub fn studio(token: Option<&str>, runs: &Path) -> Studio {
    let config = StudioConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        token: token.map(str::to_string),
        configs_dir: configs_dir(),
        runs_dir: runs.to_path_buf(),
    };
    Studio::start(config, Arc::new(TestBackend)).expect("starting the studio")
}

/// One HTTP/1.0 response.
pub struct Reply {
    pub status: u16,
    pub headers: String,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
}

fn connect(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).expect("connecting to the studio");
    // A safety net against a hung server, not a timing assertion.
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    s
}

fn send_head(
    s: &mut TcpStream,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Option<&str>,
) {
    let mut req = format!("{method} {path} HTTP/1.0\r\nHost: localhost\r\n");
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    if let Some(b) = body {
        req.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            b.len()
        ));
    }
    req.push_str("\r\n");
    if let Some(b) = body {
        req.push_str(b);
    }
    s.write_all(req.as_bytes()).unwrap();
}

/// Sends a request and reads the whole response.
pub fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Option<&str>,
) -> Reply {
    let mut s = connect(addr);
    send_head(&mut s, method, path, headers, body);
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a header block");
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .expect("a status code");
    Reply {
        status,
        headers: head,
        body: raw[split + 4..].to_vec(),
    }
}

pub fn get(addr: SocketAddr, path: &str) -> Reply {
    request(addr, "GET", path, &[], None)
}

pub fn post(addr: SocketAddr, path: &str, body: &serde_json::Value) -> Reply {
    request(addr, "POST", path, &[], Some(&body.to_string()))
}

/// Reads server-sent events from `path` until an event named `last` (inclusive).
pub fn events_until(addr: SocketAddr, path: &str, last: &str) -> Vec<(String, serde_json::Value)> {
    events_until_match(addr, path, &|n, _| n == last)
}

/// Reads server-sent events from `path` until `stop(name, data)` (inclusive).
pub fn events_until_match(
    addr: SocketAddr,
    path: &str,
    stop: &dyn Fn(&str, &serde_json::Value) -> bool,
) -> Vec<(String, serde_json::Value)> {
    let mut s = connect(addr);
    send_head(&mut s, "GET", path, &[], None);
    let mut r = BufReader::new(s);
    let mut line = String::new();
    loop {
        line.clear();
        assert!(
            r.read_line(&mut line).unwrap() > 0,
            "the stream closed in its header"
        );
        if line == "\r\n" || line == "\n" {
            break;
        }
    }
    let (mut out, mut name, mut data) = (Vec::new(), String::new(), String::new());
    loop {
        line.clear();
        if r.read_line(&mut line).unwrap() == 0 {
            panic!("the event stream closed early ({} events)", out.len());
        }
        let l = line.trim_end_matches(['\r', '\n']);
        if let Some(v) = l.strip_prefix("event:") {
            name = v.trim().to_string();
        } else if let Some(v) = l.strip_prefix("data:") {
            data.push_str(v.strip_prefix(' ').unwrap_or(v));
        } else if l.is_empty() && !name.is_empty() {
            let value = serde_json::from_str(&data).unwrap_or(serde_json::Value::Null);
            let done = stop(&name, &value);
            out.push((std::mem::take(&mut name), value));
            data.clear();
            if done {
                return out;
            }
        }
    }
}
