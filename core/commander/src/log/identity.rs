//! What a flight log records about each plugin it flew, so that `coflyers replay` can check it
//! replays the same code: name, version and, for a library, the SHA-256 of the file.
//!
//! Replay never loads a library because a log names it (a crafted log would run arbitrary
//! code): it loads a built-in plugin by name, or a library the user names on its command line
//! whose hash equals the recorded one.

use std::io::Read;
use std::path::Path;

use coflyers_abi::PluginVTable;
use coflyers_abi::host::{PluginInstance, plugin_name};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The identity of one plugin instance as flown.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PluginIdentity {
    /// The plugin's declared name.
    pub name: String,
    /// The plugin's declared version.
    pub version: String,
    /// SHA-256 (lower-case hex) of the library file; `None` for a built-in plugin.
    #[serde(default)]
    pub library_sha256: Option<String>,
}

/// True if a plugin request names a library file (a path or a `.so`) rather than a built-in.
pub fn names_a_library(plugin: &str) -> bool {
    plugin.ends_with(".so") || plugin.contains('/')
}

/// SHA-256 of a file, lower-case hex.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

impl PluginIdentity {
    /// The identity of a built-in (statically linked) plugin.
    pub fn builtin(vt: &PluginVTable) -> Self {
        Self {
            name: plugin_name(vt).to_string(),
            // SAFETY: a plugin table's strings are 'static in the image that holds it.
            version: unsafe { vt.version.as_str() }.to_string(),
            library_sha256: None,
        }
    }

    /// The identity of `instance`, created for the request `plugin` (a built-in name or a
    /// library path, which is hashed). Fails naming the file if it cannot be read.
    pub fn of(plugin: &str, instance: &PluginInstance) -> Result<Self, String> {
        let library_sha256 = if names_a_library(plugin) {
            Some(
                sha256_file(Path::new(plugin))
                    .map_err(|e| format!("hashing the plugin library {plugin}: {e}"))?,
            )
        } else {
            None
        };
        Ok(Self {
            name: instance.name().to_string(),
            version: instance.version().to_string(),
            library_sha256,
        })
    }

    /// Checks that `instance` has this identity's name and version.
    pub fn check(&self, instance: &PluginInstance) -> Result<(), String> {
        if instance.name() == self.name && instance.version() == self.version {
            return Ok(());
        }
        Err(format!(
            "the log recorded plugin `{}` version `{}`, this one is `{}` version `{}`",
            self.name,
            self.version,
            instance.name(),
            instance.version()
        ))
    }
}
