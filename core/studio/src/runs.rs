//! Run directories under the runs folder: listing, their files, and the GIF download.

use std::path::{Path, PathBuf};

use serde::Serialize;

/// Files of a run directory the studio serves, by extension.
const SERVED: [&str; 7] = ["png", "json", "csv", "toml", "gif", "mcap", "txt"];

/// One run directory.
#[derive(Clone, Debug, Serialize)]
pub struct RunEntry {
    pub name: String,
    pub summary: Option<serde_json::Value>,
    pub files: Vec<String>,
}

fn plain(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 255
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
}

/// The directory of run `name` (a plain directory name under `runs_dir`).
pub fn run_dir(runs_dir: &Path, name: &str) -> Result<PathBuf, String> {
    if !plain(name) {
        return Err(format!("`{name}`: not a run directory name"));
    }
    let dir = runs_dir.join(name);
    if !dir.join("summary.json").is_file() {
        return Err(format!("{}: no run here (no summary.json)", dir.display()));
    }
    Ok(dir)
}

/// The file `file` of run `name`, if it is one the studio serves.
pub fn run_file(runs_dir: &Path, name: &str, file: &str) -> Result<PathBuf, String> {
    let dir = run_dir(runs_dir, name)?;
    let ext = file.rsplit_once('.').map(|(_, e)| e).unwrap_or("");
    if !plain(file) || !SERVED.contains(&ext) {
        return Err(format!("`{file}`: not a served run file"));
    }
    Ok(dir.join(file))
}

/// Reads one run's entry.
pub fn entry(runs_dir: &Path, name: &str) -> Result<RunEntry, String> {
    let dir = run_dir(runs_dir, name)?;
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|f| plain(f) && f.rsplit_once('.').is_some_and(|(_, e)| SERVED.contains(&e)))
        .collect();
    files.sort();
    Ok(RunEntry {
        name: name.to_string(),
        summary,
        files,
    })
}

/// Every run directory, newest name first (names end in a UTC timestamp).
pub fn list(runs_dir: &Path) -> Vec<RunEntry> {
    let Ok(rd) = std::fs::read_dir(runs_dir) else {
        return Vec::new();
    };
    let mut names: Vec<(std::time::SystemTime, String)> = rd
        .flatten()
        .filter(|e| e.path().join("summary.json").is_file())
        .filter_map(|e| {
            let t = e.metadata().and_then(|m| m.modified()).ok()?;
            Some((t, e.file_name().to_str()?.to_string()))
        })
        .collect();
    names.sort_by(|a, b| b.cmp(a));
    names
        .into_iter()
        .take(500)
        .filter_map(|(_, n)| entry(runs_dir, &n).ok())
        .collect()
}
