//! Mission files: a TOML list of steps, checked on load with errors naming file, line and key.
//!
//! ```toml
//! name = "demo"
//! timeout_s = 30          # longest wait for a takeoff or a landing, s (default 30)
//!
//! [sets]                  # named drone sets (optional); "all" is always defined
//! front = [0, 1, 2]
//!
//! [[step]]
//! do = "takeoff"          # to height_m (default: the commander's takeoff_height_m)
//! height_m = 1.0
//! drones = "front"        # a set name, "all" (default) or a list of ids
//!
//! [[step]]
//! do = "wait"             # s
//! s = 2
//!
//! [[step]]
//! do = "fly"              # hand the drones to the algorithm for s (then they hover)
//! s = 20
//!
//! [[step]]
//! do = "swap"             # plugin, optional params = { name = value }, handover = bool
//! plugin = "vicsek1995"
//!
//! [[step]]
//! do = "set_params"       # params = { name = value }
//! params = { v_flock = 0.3 }
//!
//! [[step]]
//! do = "hover"            # optional s to hold
//!
//! [[step]]
//! do = "land"
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::control::api::Drones;

/// Default longest wait for a takeoff or a landing, s.
pub const DEFAULT_TIMEOUT_S: f64 = 30.0;
/// Most steps a mission file may hold.
pub const MAX_STEPS: usize = 10_000;
/// Largest mission file read, bytes.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// A mission file is unusable; names the file, the line and the key.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {size} bytes; a mission file is at most {MAX_FILE_BYTES} bytes")]
    TooLarge { path: PathBuf, size: u64 },
    /// TOML syntax or an unknown / mistyped key (the message has line and column).
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A step is wrong.
    #[error("{path}:{line}: step {step} (`{action}`): {key}: {message}")]
    Step {
        path: PathBuf,
        line: usize,
        step: usize,
        action: String,
        key: &'static str,
        message: String,
    },
    /// A top-level key is wrong.
    #[error("{path}: {key}: {message}")]
    Key {
        path: PathBuf,
        key: String,
        message: String,
    },
}

/// One step of a mission.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Take the drones off to `height_m` (the commander's default if `None`) and wait until
    /// every one that can is at height.
    Takeoff { height_m: Option<f64> },
    /// Wait, s.
    Wait { s: f64 },
    /// Hand the drones to the algorithm for `s`, then hover them.
    Fly { s: f64 },
    /// Swap the plugin.
    Swap {
        plugin: String,
        params: Vec<(String, f64)>,
        handover: bool,
    },
    /// Set parameters of the running plugin.
    SetParams { params: Vec<(String, f64)> },
    /// Hover the drones, then hold for `s`.
    Hover { s: f64 },
    /// Land the drones and wait until they are down.
    Land,
}

impl Action {
    /// The name used in the file (`do = "…"`).
    pub fn name(&self) -> &'static str {
        match self {
            Action::Takeoff { .. } => "takeoff",
            Action::Wait { .. } => "wait",
            Action::Fly { .. } => "fly",
            Action::Swap { .. } => "swap",
            Action::SetParams { .. } => "set_params",
            Action::Hover { .. } => "hover",
            Action::Land => "land",
        }
    }
}

/// A step: what, for which drones, and where in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub action: Action,
    pub drones: Drones,
    /// 1-based line of the step in its file (0 for a built-in mission).
    pub line: usize,
}

/// A checked mission.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    pub name: String,
    /// Where it came from (`<built-in>` for `--mission-s`).
    pub source: String,
    /// Longest wait for a takeoff or a landing, s.
    pub timeout_s: f64,
    pub steps: Vec<Step>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawDrones {
    Name(String),
    Ids(Vec<u32>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStep {
    #[serde(rename = "do")]
    action: String,
    s: Option<f64>,
    height_m: Option<f64>,
    drones: Option<RawDrones>,
    plugin: Option<String>,
    params: Option<BTreeMap<String, f64>>,
    handover: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMission {
    name: Option<String>,
    timeout_s: Option<f64>,
    #[serde(default)]
    sets: BTreeMap<String, Vec<u32>>,
    #[serde(default)]
    step: Vec<toml::Spanned<RawStep>>,
}

impl Mission {
    /// Reads and checks the mission file at `path`.
    pub fn load(path: &Path) -> Result<Mission, MissionError> {
        let size = std::fs::metadata(path)
            .map_err(|source| MissionError::Read {
                path: path.into(),
                source,
            })?
            .len();
        if size > MAX_FILE_BYTES {
            return Err(MissionError::TooLarge {
                path: path.into(),
                size,
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| MissionError::Read {
            path: path.into(),
            source,
        })?;
        Mission::parse(&text, path)
    }

    /// Checks the mission text `text` (named `path` in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Mission, MissionError> {
        let raw: RawMission = toml::from_str(text).map_err(|e| MissionError::Parse {
            path: path.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let key_err = |key: &str, message: String| MissionError::Key {
            path: path.into(),
            key: key.to_string(),
            message,
        };
        let timeout_s = raw.timeout_s.unwrap_or(DEFAULT_TIMEOUT_S);
        if !(timeout_s.is_finite() && timeout_s > 0.0) {
            return Err(key_err("timeout_s", format!("{timeout_s}: must be > 0")));
        }
        if raw.sets.contains_key("all") {
            return Err(key_err("sets.all", "`all` is predefined".into()));
        }
        if raw.step.is_empty() {
            return Err(key_err(
                "step",
                "a mission needs at least one [[step]]".into(),
            ));
        }
        if raw.step.len() > MAX_STEPS {
            return Err(key_err(
                "step",
                format!("{} steps; at most {MAX_STEPS}", raw.step.len()),
            ));
        }
        let mut steps = Vec::with_capacity(raw.step.len());
        for (i, spanned) in raw.step.iter().enumerate() {
            let line = line_of(text, spanned.span().start);
            let step =
                check_step(spanned.get_ref(), &raw.sets, line).map_err(|(key, message)| {
                    MissionError::Step {
                        path: path.into(),
                        line,
                        step: i + 1,
                        action: spanned.get_ref().action.clone(),
                        key,
                        message,
                    }
                })?;
            steps.push(step);
        }
        Ok(Mission {
            name: raw.name.unwrap_or_else(|| {
                path.file_stem()
                    .map_or("mission".into(), |s| s.to_string_lossy().into_owned())
            }),
            source: path.display().to_string(),
            timeout_s,
            steps,
        })
    }

    /// `--mission-s S`: take off (unless `airborne`), fly the algorithm for `algorithm_s`, land.
    pub fn builtin(algorithm_s: f64, airborne: bool, timeout_s: f64) -> Mission {
        let step = |action| Step {
            action,
            drones: Drones::All,
            line: 0,
        };
        let mut steps = Vec::new();
        if !airborne {
            steps.push(step(Action::Takeoff { height_m: None }));
        }
        steps.push(step(Action::Fly { s: algorithm_s }));
        steps.push(step(Action::Land));
        Mission {
            name: "mission-s".into(),
            source: "<built-in>".into(),
            timeout_s,
            steps,
        }
    }
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    1 + text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

type StepError = (&'static str, String);

fn duration(v: Option<f64>, key: &'static str, required: bool) -> Result<f64, StepError> {
    match v {
        None if required => Err((key, "missing (seconds)".into())),
        None => Ok(0.0),
        Some(s) if s.is_finite() && s >= 0.0 => Ok(s),
        Some(s) => Err((key, format!("{s}: must be finite and >= 0"))),
    }
}

fn params_of(p: &Option<BTreeMap<String, f64>>) -> Result<Vec<(String, f64)>, StepError> {
    let mut out = Vec::new();
    for (k, &v) in p.iter().flatten() {
        if !v.is_finite() {
            return Err(("params", format!("{k} = {v}: must be finite")));
        }
        out.push((k.clone(), v));
    }
    Ok(out)
}

/// Keys each action takes besides `do`.
fn allowed(action: &str) -> Option<&'static [&'static str]> {
    Some(match action {
        "takeoff" => &["height_m", "drones"],
        "wait" => &["s"],
        "fly" | "hover" => &["s", "drones"],
        "swap" => &["plugin", "params", "handover"],
        "set_params" => &["params"],
        "land" => &["drones"],
        _ => return None,
    })
}

fn check_step(
    raw: &RawStep,
    sets: &BTreeMap<String, Vec<u32>>,
    line: usize,
) -> Result<Step, StepError> {
    let Some(keys) = allowed(&raw.action) else {
        return Err((
            "do",
            format!(
                "unknown action `{}` (takeoff, wait, fly, swap, set_params, hover, land)",
                raw.action
            ),
        ));
    };
    let given: [(&'static str, bool); 6] = [
        ("s", raw.s.is_some()),
        ("height_m", raw.height_m.is_some()),
        ("drones", raw.drones.is_some()),
        ("plugin", raw.plugin.is_some()),
        ("params", raw.params.is_some()),
        ("handover", raw.handover.is_some()),
    ];
    for (key, present) in given {
        if present && !keys.contains(&key) {
            return Err((key, format!("does not apply to `{}`", raw.action)));
        }
    }
    let drones = match &raw.drones {
        None => Drones::All,
        Some(RawDrones::Name(n)) if n == "all" => Drones::All,
        Some(RawDrones::Name(n)) => match sets.get(n) {
            Some(ids) => Drones::Ids(ids.clone()),
            None => {
                return Err((
                    "drones",
                    format!(
                        "no set `{n}` (sets: all{})",
                        sets.keys().map(|k| format!(", {k}")).collect::<String>()
                    ),
                ));
            }
        },
        Some(RawDrones::Ids(ids)) if ids.is_empty() => {
            return Err(("drones", "an empty list".into()));
        }
        Some(RawDrones::Ids(ids)) => Drones::Ids(ids.clone()),
    };
    let action = match raw.action.as_str() {
        "takeoff" => match raw.height_m {
            Some(h) if !(h.is_finite() && h > 0.0) => {
                return Err(("height_m", format!("{h}: must be > 0")));
            }
            h => Action::Takeoff { height_m: h },
        },
        "wait" => Action::Wait {
            s: duration(raw.s, "s", true)?,
        },
        "fly" => Action::Fly {
            s: duration(raw.s, "s", true)?,
        },
        "hover" => Action::Hover {
            s: duration(raw.s, "s", false)?,
        },
        "swap" => Action::Swap {
            plugin: match &raw.plugin {
                Some(p) if !p.is_empty() => p.clone(),
                _ => return Err(("plugin", "missing (a built-in name or a .so path)".into())),
            },
            params: params_of(&raw.params)?,
            handover: raw.handover.unwrap_or(false),
        },
        "set_params" => {
            if raw.params.as_ref().is_none_or(|p| p.is_empty()) {
                return Err(("params", "missing (params = { name = value })".into()));
            }
            Action::SetParams {
                params: params_of(&raw.params)?,
            }
        }
        _ => Action::Land,
    };
    Ok(Step {
        action,
        drones,
        line,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Mission, String> {
        Mission::parse(text, Path::new("m.toml")).map_err(|e| e.to_string())
    }

    #[test]
    fn the_shipped_mission_loads() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/mission_demo.toml"
        ));
        let m = Mission::load(path).unwrap();
        assert_eq!(m.name, "demo");
        assert_eq!(m.timeout_s, 40.0);
        assert_eq!(m.steps.len(), 11);
        assert_eq!(
            m.steps[0].action,
            Action::Takeoff {
                height_m: Some(1.0)
            }
        );
        assert_eq!(m.steps[0].drones, Drones::Ids((0..8).collect()));
        assert_eq!(
            m.steps[6].action,
            Action::Swap {
                plugin: "template".into(),
                params: vec![("height".into(), 1.2), ("v_flock".into(), 0.2)],
                handover: false
            }
        );
        assert_eq!(
            m.steps[10],
            Step {
                action: Action::Land,
                drones: Drones::All,
                line: m.steps[10].line
            }
        );
        assert!(m.steps.windows(2).all(|w| w[0].line < w[1].line));
    }

    #[test]
    fn errors_name_the_file_the_line_and_the_key() {
        let text = "[[step]]\ndo = \"takeoff\"\n\n[[step]]\ndo = \"wait\"\nheight_m = 2\n";
        let e = parse(text).unwrap_err();
        assert_eq!(
            e,
            "m.toml:4: step 2 (`wait`): height_m: does not apply to `wait`"
        );
        let e = parse("[[step]]\ndo = \"fly\"\n").unwrap_err();
        assert_eq!(e, "m.toml:1: step 1 (`fly`): s: missing (seconds)");
        let e = parse("[[step]]\ndo = \"jump\"\n").unwrap_err();
        assert!(
            e.starts_with("m.toml:1: step 1 (`jump`): do: unknown action"),
            "{e}"
        );
        let e = parse("[[step]]\ndo = \"land\"\ndrones = \"left\"\n").unwrap_err();
        assert!(e.contains("drones: no set `left`"), "{e}");
        let e = parse("[[step]]\ndo = \"takeoff\"\nheight_m = -1\n").unwrap_err();
        assert!(e.contains("height_m: -1: must be > 0"), "{e}");
        let e = parse("[[step]]\ndo = \"land\"\nspeed = 3\n").unwrap_err();
        assert!(
            e.starts_with("m.toml: ") && e.contains("line 3") && e.contains("speed"),
            "{e}"
        );
        let e = parse("timeout_s = 0\n[[step]]\ndo = \"land\"\n").unwrap_err();
        assert_eq!(e, "m.toml: timeout_s: 0: must be > 0");
        assert_eq!(
            parse("name = \"x\"\n").unwrap_err(),
            "m.toml: step: a mission needs at least one [[step]]"
        );
        let e = parse("[[step]]\ndo = \"set_params\"\n").unwrap_err();
        assert!(e.contains("params: missing"), "{e}");
    }

    #[test]
    fn the_builtin_mission_takes_off_unless_airborne() {
        let m = Mission::builtin(5.0, false, 30.0);
        let actions: Vec<&str> = m.steps.iter().map(|s| s.action.name()).collect();
        assert_eq!(actions, ["takeoff", "fly", "land"]);
        let m = Mission::builtin(5.0, true, 30.0);
        let actions: Vec<&str> = m.steps.iter().map(|s| s.action.name()).collect();
        assert_eq!(actions, ["fly", "land"]);
    }
}
