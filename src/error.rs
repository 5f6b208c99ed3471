//! One error type for the whole crate: it carries what failed (case file and field, shader,
//! adapter limit, sphere and step of a blow-up) so the CLI can print it and pick an exit code.

use std::fmt;
use std::path::PathBuf;

#[derive(Debug)]
pub enum Error {
    /// Invalid case: `FILE: json.path: what is wrong (expected …)`. CLI exit 2.
    Case { file: PathBuf, path: String, msg: String },
    /// The case does not fit the adapter (buffer over a limit). CLI exit 2.
    Limits { what: String, need: u64, limit: u64, fix: String },
    /// The case's memory estimate is over the machine's available memory (see
    /// [`crate::memory`]). CLI exit 2 (`cdema run --force` runs anyway).
    Memory { what: String, need: u64, available: u64, total: Option<u64>, source: String },
    /// GPU setup or device failure (adapter, shader compile with its name, device lost).
    Gpu(String),
    /// The simulation blew up: which step, which sphere, what was seen. CLI exit 3.
    BlowUp { step: u64, sphere: Option<u32>, what: String },
    /// A capacity was exceeded during the run (neighbour slots): names the sphere. CLI exit 3.
    Capacity { step: u64, sphere: u32, what: String },
    /// The run was stopped from outside (a signal, or a test's stop step) after a whole step:
    /// `what` says by what and where the last checkpoint is. CLI exit `code` (128 + the signal
    /// number: 130 for SIGINT, 143 for SIGTERM).
    Interrupted { what: String, code: i32 },
    /// File system.
    Io { path: PathBuf, err: std::io::Error },
    /// Anything else worth a sentence.
    Other(String),
}

impl Error {
    pub fn case(file: impl Into<PathBuf>, path: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Case { file: file.into(), path: path.into(), msg: msg.into() }
    }
    pub fn io(path: impl Into<PathBuf>, err: std::io::Error) -> Self {
        Error::Io { path: path.into(), err }
    }
    /// Exit code the CLI uses for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Case { .. } | Error::Limits { .. } | Error::Memory { .. } => 2,
            Error::BlowUp { .. } | Error::Capacity { .. } => 3,
            Error::Interrupted { code, .. } => *code,
            _ => 1,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Case { file, path, msg } => write!(f, "{}: {}: {}", file.display(), path, msg),
            Error::Limits { what, need, limit, fix } => write!(
                f,
                "{what} needs {need} bytes but the adapter allows {limit} bytes; {fix}"
            ),
            Error::Memory { what, need, available, total, source } => {
                let hb = crate::memory::human_bytes;
                write!(
                    f,
                    "{what} needs about {} ({need} bytes) but the machine has {} ({available} bytes) available",
                    hb(*need),
                    hb(*available)
                )?;
                if let Some(t) = total {
                    write!(f, " of {} installed", hb(*t))?;
                }
                write!(
                    f,
                    " ({source}); use a coarser grid or a smaller case, free memory, or pass --force to run anyway"
                )
            }
            Error::Gpu(m) => write!(f, "GPU: {m}"),
            Error::BlowUp { step, sphere, what } => match sphere {
                Some(s) => write!(f, "blow-up at step {step}, sphere {s}: {what}"),
                None => write!(f, "blow-up at step {step}: {what}"),
            },
            Error::Capacity { step, sphere, what } => {
                write!(f, "capacity exceeded at step {step}, sphere {sphere}: {what}")
            }
            Error::Interrupted { what, .. } => write!(f, "interrupted: {what}"),
            Error::Io { path, err } => write!(f, "{}: {}", path.display(), err),
            Error::Other(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;
