//! One fresh output directory per run: `<out_root>/<name>-<YYYYmmdd-HHMMSS>`.

use std::io;
use std::path::{Path, PathBuf};

use crate::utc::UtcTime;

/// Creates `<out_root>/<name>-<UTC now as YYYYmmdd-HHMMSS>` (and `out_root` if missing).
///
/// If that directory exists, `-2`, `-3`, … is appended until a new one is created. Characters
/// of `name` other than ASCII letters, digits, `.`, `_` and `-` become `_`.
pub fn create(out_root: &Path, name: &str) -> io::Result<PathBuf> {
    create_at(out_root, name, UtcTime::now())
}

/// [`create`] with an explicit time stamp.
pub fn create_at(out_root: &Path, name: &str, time: UtcTime) -> io::Result<PathBuf> {
    std::fs::create_dir_all(out_root)?;
    let base = format!("{}-{}", sanitize(name), time.compact());
    for k in 1..=10_000u32 {
        let dir = if k == 1 {
            out_root.join(&base)
        } else {
            out_root.join(format!("{base}-{k}"))
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AlreadyExists,
        format!("too many run directories named {base}"),
    ))
}

/// Keeps `[A-Za-z0-9._-]`, maps anything else to `_`; an empty name becomes `run`.
fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.chars().all(|c| c == '.') {
        "run".to_owned()
    } else {
        s
    }
}
