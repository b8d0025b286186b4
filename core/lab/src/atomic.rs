//! Crash-safe file writes: write a temporary file in the target directory, then rename.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::LabError;

/// Writes `path` through `fill`, atomically: the data goes to a hidden temporary file in the
/// same directory, is flushed, and is renamed onto `path` only if `fill` succeeded.
///
/// On failure the temporary file is removed and `path` is left untouched. No fsync is done: a
/// crash may lose the file, but never leaves a partial one under its final name.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<(), LabError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), LabError>,
{
    let tmp = temp_path(path);
    let result = write_temp(&tmp, fill)
        .and_then(|()| fs::rename(&tmp, path).map_err(|e| LabError::io(path, e)));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

fn write_temp<F>(tmp: &Path, fill: F) -> Result<(), LabError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), LabError>,
{
    let file = File::create(tmp).map_err(|e| LabError::io(tmp, e))?;
    let mut out = BufWriter::with_capacity(1 << 16, file);
    fill(&mut out)?;
    out.flush().map_err(|e| LabError::io(tmp, e))
}

/// `<dir>/.<file name>.tmp-<pid>`: hidden, unique per process, in the target's directory.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}
