//! The one error type of the library. Every message names the file or setting, the field and
//! the value at fault, so a front end can print it as it is; the library never names a
//! command-line flag (the CLI maps setting names onto its flags).

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("{}: cannot write: {}", path.display(), write_failure(source))]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A file is not valid TOML, URDF or JSON.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A model name that is neither a preset nor a model file.
    #[error("unknown preset `{name}` (available presets: {available}); a model file must end in .toml or .urdf")]
    UnknownPreset {
        /// The name given.
        name: String,
        /// The presets there are.
        available: String,
    },
    /// A field of an input (model file, setting, scenario) has a value that cannot be used.
    #[error("{context}: {field} = {value}: {reason}")]
    Invalid {
        /// The file or the group of settings.
        context: String,
        /// The field.
        field: String,
        /// The value given.
        value: String,
        /// Why it cannot be used.
        reason: String,
    },
    /// A requirement cannot be met by any admissible configuration.
    #[error("{0}")]
    Unreachable(String),
    /// The fixed-point iteration for artificial limits did not settle.
    #[error("{0}")]
    NotConverged(String),
    /// A result could not be encoded (JSON).
    #[error("cannot encode {what}: {message}")]
    Encoding {
        /// What was being encoded.
        what: String,
        /// What the encoder said.
        message: String,
    },
    /// The run was cancelled through its [`crate::control::CancelToken`].
    #[error("cancelled")]
    Cancelled,
}

/// What the operating system said of a failed write, with a full disk said in words.
fn write_failure(e: &std::io::Error) -> String {
    // ENOSPC and EDQUOT: the same advice.
    if e.kind() == std::io::ErrorKind::StorageFull || matches!(e.raw_os_error(), Some(28 | 122)) {
        format!("the disk is full ({e}); free some space or choose another folder")
    } else {
        e.to_string()
    }
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(context: impl Into<String>, field: impl Into<String>, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Error::Invalid { context: context.into(), field: field.into(), value: value.to_string(), reason: reason.into() }
    }

    /// The same error with the context of an [`Error::Invalid`] replaced (a file name for a
    /// setting read from that file, say); other errors are returned as they are.
    pub fn in_context(self, context: impl Into<String>) -> Self {
        match self {
            Error::Invalid { field, value, reason, .. } => Error::Invalid { context: context.into(), field, value, reason },
            e => e,
        }
    }

    /// The same error with `file` before the context of an [`Error::Invalid`] (a check made on
    /// what a file described); other errors are returned as they are.
    pub fn in_file(self, file: &str) -> Self {
        match self {
            Error::Invalid { context, field, value, reason } => {
                Error::Invalid { context: format!("{file}: {context}"), field, value, reason }
            }
            e => e,
        }
    }

    /// Shorthand for [`Error::Encoding`] of a JSON document.
    pub fn encoding(what: &str, e: serde_json::Error) -> Self {
        Error::Encoding { what: what.to_string(), message: e.to_string() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_disk_is_named_as_such() {
        let full = Error::Write { path: "out/report.html".into(), source: std::io::Error::from_raw_os_error(28) };
        let m = full.to_string();
        assert!(m.starts_with("out/report.html: cannot write: the disk is full"), "{m}");
        let denied = Error::Write { path: "out".into(), source: std::io::Error::from_raw_os_error(13) };
        assert!(!denied.to_string().contains("disk is full"));
    }
}
