//! The one error type of the core. The binding maps each variant to a Python exception.

/// Errors returned by the core. Never panic on bad input: return one of these.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An argument is out of range or inconsistent. `arg` names it. -> Python ValueError.
    #[error("{arg}: {msg}")]
    InvalidArgument { arg: &'static str, msg: String },
    /// Input data (a file, a graph) is malformed. -> Python ValueError.
    #[error("{0}")]
    InvalidData(String),
    /// An I/O failure. -> Python OSError.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl Error {
    /// Shorthand for [`Error::InvalidArgument`].
    pub fn arg(arg: &'static str, msg: impl Into<String>) -> Self {
        Error::InvalidArgument { arg, msg: msg.into() }
    }
}

/// Result alias used across the core.
pub type Result<T> = std::result::Result<T, Error>;
