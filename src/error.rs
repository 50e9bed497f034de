//! The one error type of the library. Every user-facing error names the file, the field path
//! (`transitions[3][1]`) or the index at fault.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A user file larger than the input limit (`crate::io::input_limit`), refused unread.
    #[error(
        "{path}: the file has {size}, over luc's input limit of {limit} bytes (set {var} to a larger byte count to read it)",
        path = path.display()
    )]
    InputTooLarge {
        path: PathBuf,
        /// The size found: `"2147483648 bytes"`, or `"more bytes"` for a stream.
        size: String,
        limit: u64,
        /// The environment variable that sets the limit.
        var: &'static str,
    },
    /// The JSON is not well formed or a field has the wrong type.
    #[error("{file}: {path}: {msg}")]
    Parse {
        file: String,
        path: String,
        msg: String,
    },
    /// The fixture is well formed JSON but violates the format's rules.
    #[error("{file}: {path}: {msg}")]
    Invalid {
        file: String,
        path: String,
        msg: String,
    },
    /// A command-line value is out of range.
    #[error("{0}")]
    Usage(String),
    /// A computation that needs something the instance does not have (e.g. a model too large).
    #[error("{0}")]
    Unsupported(String),
}

impl Error {
    /// The mapper of an I/O error on `path`: `std::fs::read(p).map_err(Error::io(p))`.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
        move |source| Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub fn invalid(file: &str, path: impl Into<String>, msg: impl Into<String>) -> Error {
        Error::Invalid {
            file: file.to_string(),
            path: path.into(),
            msg: msg.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
