//! Errors of dataset I/O: each names the file, where in it, and what was expected.

use std::path::{Path, PathBuf};

/// An error reading or writing part of a dataset (docs/architecture.md §Dataset directory).
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The operating system refused a file operation. Its message is part of this one (and not
    /// a separate cause), so an error report says it once.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file or folder the operation was on.
        path: PathBuf,
        /// What the operating system said.
        error: std::io::Error,
    },
    /// A file was read but its content is not what dataset v1 expects.
    #[error("{}: {at}: {expected}", path.display())]
    Format {
        /// The offending file.
        path: PathBuf,
        /// Where in the file: a line, a field or a header entry.
        at: String,
        /// What was found and what was expected.
        expected: String,
    },
}

impl DataError {
    /// An [`DataError::Io`] error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.as_ref().to_path_buf(),
            error: source,
        }
    }

    /// A [`DataError::Format`] error on `path` at `at`.
    pub fn format(
        path: impl AsRef<Path>,
        at: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        DataError::Format {
            path: path.as_ref().to_path_buf(),
            at: at.into(),
            expected: expected.into(),
        }
    }
}

/// Result of dataset I/O.
pub type Result<T> = std::result::Result<T, DataError>;
