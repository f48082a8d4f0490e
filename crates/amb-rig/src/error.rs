//! Typed errors of the library and their mapping to process exit codes.

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Every error the library reports to a user. Each variant renders as one clear line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration (rig, scenario) file is wrong: names the file, the line and the key.
    #[error("{}:{line}: {key}: {message}", file.display())]
    Config {
        /// The file that holds the error.
        file: PathBuf,
        /// 1-based line of the offending key or value (0 when unknown).
        line: usize,
        /// Dotted path of the key, e.g. `rotor.segment[2].length`.
        key: String,
        /// What is wrong, in words.
        message: String,
    },
    /// A rig value set by an override (a `--set` flag, a built-in scenario) is wrong: names
    /// the override (`--set inner_damping.log_decrament=0.1: unknown field …`).
    #[error("{origin}: {message}")]
    Override {
        /// The override as given, e.g. `--set bearing[1].gap=4e-4`.
        origin: String,
        /// What is wrong, in words.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path that was being accessed.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The numerical model could not be built (e.g. a singular mass matrix).
    #[error("model: {0}")]
    Model(#[from] amb_core::ModelError),
    /// A DBC database is unreadable or inconsistent (names the file, message and signal).
    #[error(transparent)]
    Dbc(#[from] amb_can::DbcError),
    /// A check failed (e.g. `amb-hil check`: the bus is overloaded).
    #[error("{0}")]
    Check(String),
    /// A CAN interface could not be opened or set up (names the interface).
    #[error(transparent)]
    Interface(#[from] amb_can::transport::InterfaceError),
    /// A run could not go on: no controller answered, the overrun limit was reached, the
    /// real-time set-up that `--require-rt` demands was refused, a thread could not start.
    #[error("{0}")]
    Run(String),
    /// Invalid command-line input that clap could not catch (e.g. conflicting values).
    #[error("usage: {0}")]
    Usage(String),
}

impl Error {
    /// Process exit code: 2 for usage and configuration errors, 1 for everything else.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Config { .. } | Error::Override { .. } | Error::Usage(_) | Error::Dbc(_) => 2,
            Error::Io { .. }
            | Error::Model(_)
            | Error::Check(_)
            | Error::Interface(_)
            | Error::Run(_) => 1,
        }
    }

    /// An output file's JSON could not be produced (never expected for our own types).
    pub fn json(path: impl Into<PathBuf>, e: serde_json::Error) -> Self {
        Error::io(path, e.into())
    }

    /// Shorthand for an I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
