//! Errors with exit codes: 1 runtime failure, 2 bad input or usage, 130 interrupted.

use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Malformed or unknown files, unknown names, bad flags: exit 2.
    BadInput,
    /// Failures while running (I/O, simulation errors): exit 1.
    Runtime,
    /// Ctrl-C: exit 130.
    Interrupted,
}

#[derive(Clone, Debug)]
pub struct CliError {
    pub kind: Kind,
    pub msg: String,
}

impl CliError {
    pub fn bad_input(msg: impl Into<String>) -> Self {
        CliError {
            kind: Kind::BadInput,
            msg: msg.into(),
        }
    }
    pub fn runtime(msg: impl Into<String>) -> Self {
        CliError {
            kind: Kind::Runtime,
            msg: msg.into(),
        }
    }
    pub fn interrupted(msg: impl Into<String>) -> Self {
        CliError {
            kind: Kind::Interrupted,
            msg: msg.into(),
        }
    }
    pub fn exit_code(&self) -> i32 {
        match self.kind {
            Kind::BadInput => 2,
            Kind::Runtime => 1,
            Kind::Interrupted => 130,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.msg)
    }
}

impl std::error::Error for CliError {}

impl From<crate::log::LogError> for CliError {
    fn from(e: crate::log::LogError) -> Self {
        CliError::runtime(e.0)
    }
}

/// An I/O error on `path` as a runtime error.
pub fn io(path: &std::path::Path, e: std::io::Error) -> CliError {
    CliError::runtime(format!("{}: {e}", path.display()))
}
