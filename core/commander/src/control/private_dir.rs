//! The control socket's directory and file must be ours alone: another local user who owns
//! (or can write) the directory can swap the socket and receive our `ctl emergency`.
//!
//! The directory is created with mode 0700 in one `mkdir` (the mode is applied at creation,
//! so it is never briefly open), and an existing one is accepted only if it is a real
//! directory (not a symlink), owned by us and not writable by group or others. Only the
//! socket's own directory is checked: a private directory inside a sticky `/tmp` cannot be
//! renamed or replaced by another user.

use std::fs;
use std::io::ErrorKind;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::Path;

use super::ControlError;

/// Our effective user id.
fn our_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

fn unsafe_path(path: &Path, reason: String) -> ControlError {
    ControlError::Unsafe {
        path: path.to_path_buf(),
        reason,
    }
}

/// Creates `dir` (mode 0700, parents too) if missing, then checks it is private.
pub fn ensure_private_dir(dir: &Path) -> Result<(), ControlError> {
    let created = fs::DirBuilder::new().mode(0o700).create(dir);
    match created {
        Ok(()) => {}
        Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
        Err(e) if e.kind() == ErrorKind::NotFound => {
            fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(dir)
                .map_err(|source| ControlError::Io {
                    path: dir.to_path_buf(),
                    op: "create socket directory",
                    source,
                })?;
        }
        Err(source) => {
            return Err(ControlError::Io {
                path: dir.to_path_buf(),
                op: "create socket directory",
                source,
            });
        }
    }
    check_private_dir(dir)
}

/// Checks that `dir` is a directory (not a symlink), owned by us, writable by nobody else.
pub fn check_private_dir(dir: &Path) -> Result<(), ControlError> {
    let meta = fs::symlink_metadata(dir).map_err(|source| ControlError::Io {
        path: dir.to_path_buf(),
        op: "inspect socket directory",
        source,
    })?;
    if !meta.file_type().is_dir() {
        return Err(unsafe_path(
            dir,
            "the socket directory is not a directory (a symlink or another file); \
             refusing it, remove it or choose another socket path"
                .into(),
        ));
    }
    check_owner_and_mode(dir, &meta, "socket directory")
}

/// Checks that an existing socket file at `path` is owned by us (its mode is not checked:
/// inside a private directory nobody else can reach it).
pub fn check_socket_file(path: &Path, meta: &fs::Metadata) -> Result<(), ControlError> {
    check_owner(path, meta, "socket")
}

fn check_owner(path: &Path, meta: &fs::Metadata, what: &str) -> Result<(), ControlError> {
    let me = our_uid();
    if meta.uid() != me {
        return Err(unsafe_path(
            path,
            format!(
                "the {what} is owned by uid {}, not by us (uid {me}): another user could \
                 intercept control commands; refusing it",
                meta.uid()
            ),
        ));
    }
    Ok(())
}

fn check_owner_and_mode(path: &Path, meta: &fs::Metadata, what: &str) -> Result<(), ControlError> {
    check_owner(path, meta, what)?;
    let mode = meta.mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(unsafe_path(
            path,
            format!(
                "the {what} has mode {mode:04o}, writable by group or others: another user \
                 could replace the socket; refusing it (chmod 0700 it or remove it)"
            ),
        ));
    }
    Ok(())
}
