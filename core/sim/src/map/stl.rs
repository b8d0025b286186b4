//! Reading STL meshes (binary and ASCII) as triangles in file order.
//!
//! Hand-written rather than `stl_io`: that crate welds vertices into an indexed mesh (we need
//! the triangles exactly in file order, vertex order kept), reads f32 only, and reports
//! malformed ASCII as a bare `io::Error` without the line, whereas every error here names the
//! file and, for ASCII, the line. The format is small enough that the parser is ~150 lines.
//!
//! Detection: a file whose size is exactly 84 + 50·n bytes, with n the little-endian count at
//! byte 80, is binary, even if it starts with `solid` (many binary exporters write that, e.g.
//! the shipped `CoFlyers.STL`). Otherwise a file starting with `solid` is ASCII, and anything
//! else is binary (and then usually truncated). Keywords are case-insensitive.

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::math::V3;

/// One triangle, vertices A, B, C as in the file, m (the STL's units).
pub type Triangle = [V3; 3];

/// Bytes of the binary header (80) plus the triangle count (4).
const BINARY_HEADER: usize = 84;
/// Bytes per binary triangle: normal, 3 vertices (12 f32) and a 2-byte attribute.
const BINARY_TRIANGLE: usize = 50;

/// Why an STL file cannot be read; every variant names the file.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StlError {
    /// The file cannot be opened or read.
    #[error("{}: cannot read the STL file: {message}", file.display())]
    Io { file: PathBuf, message: String },
    /// A binary file shorter than its triangle count says.
    #[error(
        "{}: truncated binary STL: {triangles} triangles need {expected} bytes, the file has {found}",
        file.display()
    )]
    Truncated {
        file: PathBuf,
        triangles: u64,
        expected: u64,
        found: u64,
    },
    /// A file too short to hold even the binary header.
    #[error("{}: not an STL file: {found} bytes, neither `solid …` text nor an 84-byte binary header", file.display())]
    TooShort { file: PathBuf, found: usize },
    /// A syntax error in an ASCII file.
    #[error("{}:{line}: ASCII STL: {message}", file.display())]
    Ascii {
        file: PathBuf,
        line: usize,
        message: String,
    },
    /// A binary vertex coordinate that is NaN or infinite (`triangle` 0-based).
    #[error("{}: binary STL triangle {triangle}: vertex coordinate {value} is not finite", file.display())]
    NonFinite {
        file: PathBuf,
        triangle: usize,
        value: f64,
    },
    /// A file above [`MAX_STL_BYTES`].
    #[error("{}: {bytes} bytes, above the limit of {MAX_STL_BYTES} bytes for an STL file", file.display())]
    TooLarge { file: PathBuf, bytes: u64 },
    /// A mesh without triangles.
    #[error("{}: the STL file has no triangles", file.display())]
    Empty { file: PathBuf },
}

/// Largest STL file read, bytes (128 MiB: 2.7 million binary or about 500 000 ASCII
/// triangles). The size is checked before the file is read.
pub const MAX_STL_BYTES: u64 = 128 << 20;

/// Reads the STL file at `path` (at most [`MAX_STL_BYTES`]).
pub fn read_stl(path: &Path) -> Result<Vec<Triangle>, StlError> {
    let io = |e: std::io::Error| StlError::Io {
        file: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    if len > MAX_STL_BYTES {
        return Err(StlError::TooLarge {
            file: path.to_path_buf(),
            bytes: len,
        });
    }
    let mut bytes = Vec::with_capacity(len as usize);
    // `take`: a file that grows while it is read stays within the limit.
    std::io::Read::read_to_end(
        &mut std::io::Read::take(file, MAX_STL_BYTES + 1),
        &mut bytes,
    )
    .map_err(io)?;
    if bytes.len() as u64 > MAX_STL_BYTES {
        return Err(StlError::TooLarge {
            file: path.to_path_buf(),
            bytes: bytes.len() as u64,
        });
    }
    parse_stl(&bytes, path)
}

/// Parses STL `bytes`; `file` names the source in errors.
pub fn parse_stl(bytes: &[u8], file: &Path) -> Result<Vec<Triangle>, StlError> {
    let binary_count = (bytes.len() >= BINARY_HEADER)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    let exact_binary = binary_count
        .is_some_and(|n| BINARY_HEADER as u64 + BINARY_TRIANGLE as u64 * n == bytes.len() as u64);
    let start = bytes.trim_ascii_start();
    let looks_ascii = start.len() >= 5 && start[..5].eq_ignore_ascii_case(b"solid");
    let triangles = if exact_binary || !looks_ascii {
        let Some(n) = binary_count else {
            return Err(StlError::TooShort {
                file: file.to_path_buf(),
                found: bytes.len(),
            });
        };
        parse_binary(bytes, n, file)?
    } else {
        parse_ascii(bytes, file)?
    };
    if triangles.is_empty() {
        return Err(StlError::Empty {
            file: file.to_path_buf(),
        });
    }
    Ok(triangles)
}

/// The binary body: `n` records of 50 bytes after the header; trailing bytes are ignored.
fn parse_binary(bytes: &[u8], n: u64, file: &Path) -> Result<Vec<Triangle>, StlError> {
    let expected = BINARY_HEADER as u64 + BINARY_TRIANGLE as u64 * n;
    if (bytes.len() as u64) < expected {
        return Err(StlError::Truncated {
            file: file.to_path_buf(),
            triangles: n,
            expected,
            found: bytes.len() as u64,
        });
    }
    let body = &bytes[BINARY_HEADER..expected as usize];
    let mut out = Vec::with_capacity(n as usize);
    for (t, record) in body.chunks_exact(BINARY_TRIANGLE).enumerate() {
        let f = |k: usize| {
            let o = 12 + 4 * k; // skip the stored normal
            f32::from_le_bytes([record[o], record[o + 1], record[o + 2], record[o + 3]]) as f64
        };
        let mut tri = [[0.0; 3]; 3];
        for (v, vertex) in tri.iter_mut().enumerate() {
            for (k, x) in vertex.iter_mut().enumerate() {
                *x = f(3 * v + k);
                if !x.is_finite() {
                    return Err(StlError::NonFinite {
                        file: file.to_path_buf(),
                        triangle: t,
                        value: *x,
                    });
                }
            }
        }
        out.push(tri);
    }
    Ok(out)
}

/// Whitespace-separated tokens with their 1-based line numbers.
struct Tokens<'a> {
    words: std::iter::Peekable<Box<dyn Iterator<Item = (usize, &'a str)> + 'a>>,
    last_line: usize,
    file: &'a Path,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, file: &'a Path) -> Self {
        let words: Box<dyn Iterator<Item = (usize, &'a str)> + 'a> = Box::new(
            text.lines()
                .enumerate()
                .flat_map(|(i, l)| l.split_whitespace().map(move |w| (i + 1, w))),
        );
        Tokens {
            words: words.peekable(),
            last_line: text.lines().count().max(1),
            file,
        }
    }

    fn error(&self, line: usize, message: String) -> StlError {
        StlError::Ascii {
            file: self.file.to_path_buf(),
            line,
            message,
        }
    }

    /// The next token, or an error naming what was expected at the end of the file.
    fn next(&mut self, expected: &str) -> Result<(usize, &'a str), StlError> {
        self.words.next().ok_or_else(|| {
            self.error(
                self.last_line,
                format!("unexpected end of file, expected {expected}"),
            )
        })
    }

    /// Consumes the keyword `word` (case-insensitive).
    fn keyword(&mut self, word: &str) -> Result<usize, StlError> {
        let (line, w) = self.next(&format!("`{word}`"))?;
        if w.eq_ignore_ascii_case(word) {
            Ok(line)
        } else {
            Err(self.error(line, format!("expected `{word}`, found `{w}`")))
        }
    }

    /// Three numbers; `finite` rejects NaN and infinities.
    fn triple(&mut self, what: &str, finite: bool) -> Result<V3, StlError> {
        let mut v = [0.0; 3];
        for x in &mut v {
            let (line, w) = self.next(&format!("a {what} coordinate"))?;
            *x = w.parse::<f64>().map_err(|_| {
                self.error(line, format!("expected a {what} coordinate, found `{w}`"))
            })?;
            if finite && !x.is_finite() {
                return Err(self.error(line, format!("{what} coordinate `{w}` is not finite")));
            }
        }
        Ok(v)
    }

    /// Skips the rest of line `line` (a solid's name).
    fn skip_line(&mut self, line: usize) {
        while self.words.peek().is_some_and(|&(l, _)| l == line) {
            self.words.next();
        }
    }
}

/// `solid name` (facet normal n outer loop vertex ×3 endloop endfacet)* `endsolid name`,
/// possibly several solids one after the other.
fn parse_ascii(bytes: &[u8], file: &Path) -> Result<Vec<Triangle>, StlError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        StlError::Ascii {
            file: file.to_path_buf(),
            line,
            message: "not valid UTF-8 text".into(),
        }
    })?;
    let mut tokens = Tokens::new(text, file);
    let mut out = Vec::new();
    while tokens.words.peek().is_some() {
        let line = tokens.keyword("solid")?;
        tokens.skip_line(line);
        loop {
            let (line, w) = tokens.next("`facet` or `endsolid`")?;
            if w.eq_ignore_ascii_case("endsolid") {
                tokens.skip_line(line);
                break;
            }
            if !w.eq_ignore_ascii_case("facet") {
                return Err(
                    tokens.error(line, format!("expected `facet` or `endsolid`, found `{w}`"))
                );
            }
            tokens.keyword("normal")?;
            tokens.triple("normal", false)?;
            tokens.keyword("outer")?;
            tokens.keyword("loop")?;
            let mut tri = [[0.0; 3]; 3];
            for v in &mut tri {
                tokens.keyword("vertex")?;
                *v = tokens.triple("vertex", true)?;
            }
            tokens.keyword("endloop")?;
            tokens.keyword("endfacet")?;
            out.push(tri);
        }
    }
    Ok(out)
}
