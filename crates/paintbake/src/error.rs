//! The library's one error type.
//!
//! Every variant carries the context a user needs to fix the input: the file, and where
//! it applies the painting and the field. The CLI prints these messages as they are.

use std::path::PathBuf;

/// Errors returned by the paintbake library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed at the operating-system level.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The scene file is malformed or names something invalid.
    #[error("{file}: {}{field}: {message}", painting.as_ref().map(|p| format!("painting '{p}': ")).unwrap_or_default())]
    Scene {
        file: PathBuf,
        /// The painting the problem belongs to, when it belongs to one.
        painting: Option<String>,
        /// The scene-file field, as a dotted path (e.g. `painting[2].camera.eye`).
        field: String,
        message: String,
    },
    /// A mesh file cannot be used.
    #[error("{file}: {message}")]
    Mesh { file: PathBuf, message: String },
    /// An image cannot be decoded or holds values that cannot be used.
    #[error("{file}: {message}")]
    Image { file: PathBuf, message: String },
    /// UV atlas generation or use failed.
    #[error("atlas: {message}")]
    Atlas { message: String },
    /// Invalid options or arguments passed by the caller.
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
}

/// Shorthand for results of this library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An IO error for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// An atlas error with a message.
    pub fn atlas(message: impl Into<String>) -> Self {
        Error::Atlas {
            message: message.into(),
        }
    }

    /// An error about a caller-supplied value.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}
