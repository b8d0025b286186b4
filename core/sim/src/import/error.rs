//! Errors of importing a CoFlyers XML file: each names the file, the line and the element.

use std::path::PathBuf;

use crate::scenario::ConfigError;

/// Why an XML file cannot be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file cannot be read (the message holds the I/O error, so it is not a `source`).
    #[error("{}: cannot read the XML file: {error}", file.display())]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("{file}:{line}:{column}: not well-formed XML: {message}")]
    Xml {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A parameter element whose value cannot be parsed, evaluated or mapped.
    #[error("{file}:{line}: <{element}>: {message}")]
    Element {
        file: String,
        /// 1-based line of the element's start tag.
        line: usize,
        /// Dotted element path as the original names it, e.g. `CoFlyers.swarm.Vasarhelyi.v_max`
        /// (map models renamed `model1`, `model2`, …).
        element: String,
        message: String,
    },
    /// A problem of the whole file (wrong root element, missing required parameter).
    #[error("{file}: {message}")]
    File { file: String, message: String },
    /// The generated scenario is rejected by our scenario loader (an importer bug).
    #[error("{file}: the imported scenario does not load: {error}")]
    Load {
        file: String,
        error: Box<ConfigError>,
    },
}
