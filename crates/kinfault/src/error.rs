//! The one error type of the library. Every message names the file, field and value at fault,
//! so the CLI can print it as it is.

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{}: cannot read: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {message}", path.display())]
    Parse { path: PathBuf, message: String },
    #[error("unknown preset `{name}` (available presets: {available}); a model file must end in .toml or .urdf")]
    UnknownPreset { name: String, available: String },
    /// A field of an input (model file, option, scenario) has a value that cannot be used.
    #[error("{context}: {field} = {value}: {reason}")]
    Invalid { context: String, field: String, value: String, reason: String },
    /// A requirement cannot be met by any admissible configuration.
    #[error("{0}")]
    Unreachable(String),
    /// The fixed-point iteration for artificial limits did not settle.
    #[error("{0}")]
    NotConverged(String),
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(context: impl Into<String>, field: impl Into<String>, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Error::Invalid { context: context.into(), field: field.into(), value: value.to_string(), reason: reason.into() }
    }
}
