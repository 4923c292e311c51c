//! What can be wrong with a file SUMO wrote or reads.

use std::path::PathBuf;

/// Text that is not what leaseway needs, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Invalid(pub String);

impl From<String> for Invalid {
    fn from(s: String) -> Self {
        Invalid(s)
    }
}

impl From<&str> for Invalid {
    fn from(s: &str) -> Self {
        Invalid(s.to_string())
    }
}

/// A file that could not be read, or is not what leaseway needs.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// It could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It was read but is not usable.
    #[error("{}: {why}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: Invalid,
    },
}

impl FileError {
    /// Reads `path` whole.
    pub fn read(path: &std::path::Path) -> Result<String, FileError> {
        std::fs::read_to_string(path).map_err(|source| FileError::Read {
            path: path.to_path_buf(),
            source,
        })
    }

    /// `why` is wrong with `path`.
    pub fn invalid(path: &std::path::Path) -> impl Fn(Invalid) -> FileError + '_ {
        move |why| FileError::Invalid {
            path: path.to_path_buf(),
            why,
        }
    }
}
