//! The error type of the film module.

use std::path::PathBuf;

/// Errors of the film module. Every message names the file (or the images compared) and
/// says what went wrong.
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// An I/O operation on `path` failed; `action` says which (e.g. "create temp file").
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The exr crate failed to read or write `path`.
    #[error("{}: EXR error: {source}", path.display())]
    Exr {
        path: PathBuf,
        #[source]
        source: exr::error::Error,
    },
    /// The image crate failed to read or write `path`.
    #[error("{}: PNG error: {source}", path.display())]
    Png {
        path: PathBuf,
        #[source]
        source: ::image::ImageError,
    },
    /// The file `path` was read but its content is unusable (e.g. no R, G, B channels).
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
    /// Two images that must have the same size do not.
    #[error(
        "image size mismatch: {what_a} is {}x{} but {what_b} is {}x{}",
        a.0, a.1, b.0, b.1
    )]
    SizeMismatch {
        what_a: &'static str,
        a: (usize, usize),
        what_b: &'static str,
        b: (usize, usize),
    },
    /// An argument is invalid (bad AOV layout, mask length, metadata key, ...).
    #[error("{0}")]
    Invalid(String),
}

impl FilmError {
    /// Shorthand for [`FilmError::Io`].
    pub fn io(path: impl Into<PathBuf>, action: &'static str, source: std::io::Error) -> Self {
        FilmError::Io {
            path: path.into(),
            action,
            source,
        }
    }

    /// Shorthand for [`FilmError::Format`].
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        FilmError::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}
