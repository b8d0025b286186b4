//! A log or param table of contents, and its on-disk cache keyed by the TOC's CRC (as cflib's
//! toccache does: a Crazyflie with the same firmware has the same CRC, so the fetch is skipped).

use std::path::{Path, PathBuf};

use thiserror::Error;

/// The largest TOC accepted (a full Crazyflie firmware has a few hundred items of each kind).
pub const MAX_ITEMS: u16 = 4096;
const MAX_CACHE_BYTES: u64 = 1 << 20;

/// One TOC item.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TocItem {
    /// `group.name`.
    pub name: String,
    /// The type byte as the Crazyflie sent it.
    pub ty: u8,
}

/// A complete TOC: items by id, and the CRC they came with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Toc {
    /// The CRC the Crazyflie reported.
    pub crc: u32,
    /// Items, index = id.
    pub items: Vec<TocItem>,
}

/// A cache file that cannot be used (it is then ignored and the TOC fetched).
#[derive(Debug, Error)]
pub enum CacheError {
    /// Reading or writing the file failed.
    #[error("TOC cache {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file's content is malformed.
    #[error("TOC cache {path} line {line}: {what}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        what: &'static str,
    },
}

impl Toc {
    /// The id and type byte of `group.name`.
    pub fn find(&self, name: &str) -> Option<(u16, u8)> {
        self.items
            .iter()
            .position(|i| i.name == name)
            .map(|id| (id as u16, self.items[id].ty))
    }
}

/// The cache file of a `kind` ("log" / "param") TOC with `crc` under `dir`.
pub fn cache_path(dir: &Path, kind: &str, crc: u32) -> PathBuf {
    dir.join(format!("{kind}-{crc:08x}.toc"))
}

/// Loads a cached TOC: `Ok(None)` if there is no file.
pub fn load(dir: &Path, kind: &str, crc: u32, count: u16) -> Result<Option<Toc>, CacheError> {
    let path = cache_path(dir, kind, crc);
    let io = |source| CacheError::Io {
        path: path.clone(),
        source,
    };
    let meta = match std::fs::metadata(&path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(e)),
    };
    let bad = |line, what| CacheError::Malformed {
        path: path.clone(),
        line,
        what,
    };
    if meta.len() > MAX_CACHE_BYTES {
        return Err(bad(0, "larger than 1 MiB"));
    }
    let text = std::fs::read_to_string(&path).map_err(io)?;
    let mut items = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let (ty, name) = line
            .split_once(' ')
            .ok_or(bad(i + 1, "want `TYPE group.name`"))?;
        let ty = u8::from_str_radix(ty, 16).map_err(|_| bad(i + 1, "type is not a hex byte"))?;
        if !name.contains('.') || items.len() >= count as usize {
            return Err(bad(
                i + 1,
                "not group.name, or more items than the Crazyflie has",
            ));
        }
        items.push(TocItem {
            name: name.to_string(),
            ty,
        });
    }
    if items.len() != count as usize {
        return Err(bad(items.len(), "fewer items than the Crazyflie has"));
    }
    Ok(Some(Toc { crc, items }))
}

/// Writes `toc` to the cache (atomically: a temporary file renamed).
pub fn store(dir: &Path, kind: &str, toc: &Toc) -> Result<(), CacheError> {
    let path = cache_path(dir, kind, toc.crc);
    let io = |source| CacheError::Io {
        path: path.clone(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    let mut text = String::new();
    for item in &toc.items {
        text.push_str(&format!("{:02x} {}\n", item.ty, item.name));
    }
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)
}
