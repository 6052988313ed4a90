//! The one error type of the library.
//!
//! Every variant that comes from a file names the file and, where it is
//! known, the line (CSV, YAML syntax) or the record (index in a YAML list)
//! and the column or field, so a user can go straight to the bad cell.

use std::fmt;
use std::path::{Path, PathBuf};

/// Library result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Where in a file a problem sits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Place {
    /// The file as a whole.
    File,
    /// A 1-based line of a text file.
    Line(u64),
    /// A 1-based line and column of a text file.
    LineColumn(u64, u64),
    /// A 0-based record (list element) inside a field.
    Record(usize),
    /// A byte offset into a binary file (MCAP, C3D).
    Byte(u64),
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Place::File => Ok(()),
            Place::Line(l) => write!(f, ":{l}"),
            Place::LineColumn(l, c) => write!(f, ":{l}:{c}"),
            Place::Record(r) => write!(f, " [record {r}]"),
            Place::Byte(b) => write!(f, " (byte {b})"),
        }
    }
}

/// Every failure the library reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be opened, read, written or renamed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file's content is wrong at a place, in a field (a CSV column or a YAML key).
    #[error("{}{place}: {}{message}", path.display(), field_prefix(field))]
    Content {
        /// The file concerned.
        path: PathBuf,
        /// Line, line and column, or record.
        place: Place,
        /// The column or key, empty when the problem is not tied to one.
        field: String,
        /// What is wrong, in words.
        message: String,
    },
    /// A file asks for more work or memory than a reading budget allows
    /// ([`crate::budget`]); a testbed may raise the budget by its key.
    #[error("{}{place}: {}{message} (testbed key ingest.limits.{key})", path.display(), field_prefix(field))]
    Limit {
        /// The file concerned.
        path: PathBuf,
        /// Where in it.
        place: Place,
        /// The column or key, empty when the problem is not tied to one.
        field: String,
        /// The budget's key under `ingest.limits`.
        key: &'static str,
        /// What it asked for, in words.
        message: String,
    },
    /// A file name does not follow the EUROBENCH naming scheme.
    #[error("file name `{name}`: {message}")]
    FileName {
        /// The name as given.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A command-line argument or parameter is wrong.
    #[error("{0}")]
    Usage(String),
    /// Arming was asked for with channels a replay fills, and the session
    /// is not on a bench: a recording must not time the torque on whoever
    /// wears the device.
    #[error(
        "arming with channels from a replay ({channels}): a recording would time the torque \
         of whoever wears the device; arm only on a bench, with nobody wearing it"
    )]
    BenchOnly {
        /// The channels the replay fills.
        channels: String,
    },
    /// The device link failed (a socket could not be bound, a send or
    /// receive failed).
    #[error("device link {endpoint}: {source}")]
    Link {
        /// Local address and peer, as `local → peer`.
        endpoint: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// An EtherCAT bus failed or does not match its testbed: the interface,
    /// the SubDevice (by position and address) and the object where known.
    #[error("EtherCAT bus {interface}{}: {message}", subdevice.as_ref().map(|s| format!(", {s}")).unwrap_or_default())]
    Bus {
        /// The network interface.
        interface: String,
        /// The SubDevice (`#1 0x1001 EVS-NET-01`), when one is at fault.
        subdevice: Option<String>,
        /// What went wrong, naming the object (`0x6072:00`) where one did.
        message: String,
    },
    /// A real-time provision the session requires was refused by the
    /// operating system (`SCHED_FIFO`, `mlockall`, CPU affinity).
    #[error("real time: {what}: {source}")]
    RealTime {
        /// What was asked.
        what: String,
        /// The operating system's answer.
        source: std::io::Error,
    },
    /// Data handed to a computation (not read from a file) cannot be used:
    /// too few samples, a missing class, values that are not finite.
    #[error("{0}")]
    Data(String),
    /// The caller cancelled the work (a [`crate::work::Cancel`] was set: a
    /// Python caller's Ctrl-C) before it ended; what was under way is named.
    #[error("interrupted: {0}")]
    Interrupted(String),
}

/// What kind of failure an error is, for a caller to act on (a usage
/// error exits 2; a limit names what a testbed may raise).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// A file could not be opened, read, written or renamed.
    Io,
    /// A file's content (or name) is wrong.
    Content,
    /// A file asks for more than a reading budget.
    Limit,
    /// An argument or parameter is wrong.
    Usage,
    /// The device link failed.
    Link,
    /// Data handed to a computation cannot be used.
    Data,
    /// The caller cancelled the work.
    Interrupted,
}

fn field_prefix(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("field `{field}`: ")
    }
}

impl Error {
    /// Its kind.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Io { .. } => ErrorKind::Io,
            Error::Content { .. } | Error::FileName { .. } => ErrorKind::Content,
            Error::Limit { .. } => ErrorKind::Limit,
            Error::Usage(_) | Error::BenchOnly { .. } => ErrorKind::Usage,
            Error::Link { .. } | Error::Bus { .. } | Error::RealTime { .. } => ErrorKind::Link,
            Error::Data(_) => ErrorKind::Data,
            Error::Interrupted(_) => ErrorKind::Interrupted,
        }
    }

    /// Its place in the file, where it has one.
    pub fn place(&self) -> Option<&Place> {
        match self {
            Error::Content { place, .. } | Error::Limit { place, .. } => Some(place),
            _ => None,
        }
    }

    /// A reading budget exceeded at `place`, in `field`: `key` names the
    /// budget under `ingest.limits`.
    pub fn limit(
        path: &Path,
        place: Place,
        field: impl Into<String>,
        key: &'static str,
        message: impl Into<String>,
    ) -> Self {
        Error::Limit {
            path: path.to_path_buf(),
            place,
            field: field.into(),
            key,
            message: message.into(),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// A content error at `place`, in `field`.
    pub fn content(
        path: &Path,
        place: Place,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Content {
            path: path.to_path_buf(),
            place,
            field: field.into(),
            message: message.into(),
        }
    }

    /// A content error about the whole file, in `field`.
    pub fn in_field(path: &Path, field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::content(path, Place::File, field, message)
    }
}
