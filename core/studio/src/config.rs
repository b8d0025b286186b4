//! Where the studio listens, who may talk to it, and where it finds scenarios and runs.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::StudioError;

/// The default address: loopback only.
pub const DEFAULT_BIND: &str = "127.0.0.1:8470";

/// How the studio is served.
#[derive(Clone, Debug)]
pub struct StudioConfig {
    /// Listening address; anything but loopback requires `token`.
    pub bind: SocketAddr,
    /// Every request must carry this (`Authorization: Bearer …`, or `?token=…` for links and
    /// event streams); `None` only on loopback.
    pub token: Option<String>,
    /// Shipped scenarios (`configs/`).
    pub configs_dir: PathBuf,
    /// Run directories are created under here and listed from here.
    pub runs_dir: PathBuf,
}

impl StudioConfig {
    /// Checks the bind/token rule: a non-loopback address without a token is refused, and a
    /// token must be at least 16 characters of `[A-Za-z0-9_-]`.
    pub fn validate(&self) -> Result<(), StudioError> {
        if let Some(t) = &self.token {
            let ok = t.len() >= 16
                && t.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
            if !ok {
                return Err(StudioError::Config(
                    "--token: at least 16 characters of A-Z, a-z, 0-9, `-` and `_`".into(),
                ));
            }
        }
        if !self.bind.ip().is_loopback() && self.token.is_none() {
            return Err(StudioError::Config(format!(
                "--bind {}: not a loopback address, so every request must carry a token (give --token or let one be generated)",
                self.bind
            )));
        }
        Ok(())
    }
}

/// A fresh random token (32 hex digits from the kernel's random source).
pub fn generate_token() -> Result<String, StudioError> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| StudioError::Config(format!("cannot read /dev/urandom for a token: {e}")))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}
