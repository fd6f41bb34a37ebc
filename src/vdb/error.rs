//! The errors of reading and writing VDB files.

/// Why reading or writing a VDB file failed. Each message names the file.
#[derive(Debug, thiserror::Error)]
pub enum VdbError {
    /// Missing, unreadable, not a VDB, truncated or corrupt.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// No grid of that name; lists the names that are there.
    #[error("{path}: no grid named '{name}' (grids in the file: {available})")]
    GridNotFound {
        path: String,
        name: String,
        available: String,
    },
    /// The grid exists but holds another value type than requested.
    #[error("{path}: grid '{grid}' holds {found} values, but {expected} was requested")]
    WrongType {
        path: String,
        grid: String,
        found: String,
        expected: String,
    },
    /// The grid exists but cannot be used as asked (non-affine transform, ...).
    #[error("{path}: grid '{grid}': {message}")]
    Grid {
        path: String,
        grid: String,
        message: String,
    },
}
