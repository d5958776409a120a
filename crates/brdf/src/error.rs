//! Errors of gonio-brdf: every failure names the file and, for text formats, the line.

use std::path::PathBuf;

/// Where in an input a problem was found: the file and, for text formats, the 1-based line.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// The file, when known (readers parse bytes; [`BrdfError::in_file`] adds the path).
    pub file: Option<PathBuf>,
    /// The 1-based line, for text formats.
    pub line: Option<usize>,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.file, self.line) {
            (Some(p), Some(l)) => write!(f, "{}:{}", p.display(), l),
            (Some(p), None) => write!(f, "{}", p.display()),
            (None, Some(l)) => write!(f, "line {l}"),
            (None, None) => write!(f, "<input>"),
        }
    }
}

/// Every error gonio-brdf returns.
#[derive(Debug, thiserror::Error)]
pub enum BrdfError {
    /// A file could not be read or written. (The I/O error is in the message and not a
    /// `source`, so that error chains print it once.)
    #[error("{path}: {err}")]
    Io {
        /// The file that was being read or written.
        path: PathBuf,
        /// What the operating system reported.
        err: std::io::Error,
    },
    /// The contents of an input are malformed; `at` says where.
    #[error("{at}: {msg}")]
    Parse {
        /// Where the problem was found.
        at: Location,
        /// What is wrong, in words.
        msg: String,
    },
    /// A table or axis was described inconsistently (wrong counts, bad knots, bad values).
    #[error("{0}")]
    Invalid(String),
    /// The input is recognised but not supported (yet).
    #[error("{at}: {msg}")]
    Unsupported {
        /// Where the unsupported feature was found.
        at: Location,
        /// What is not supported, in words.
        msg: String,
    },
}

impl BrdfError {
    pub(crate) fn invalid(msg: impl Into<String>) -> Self {
        BrdfError::Invalid(msg.into())
    }

    /// Attach a file name to an error that lacks one (readers parse bytes, callers know the path).
    pub fn in_file(self, path: &std::path::Path) -> Self {
        match self {
            BrdfError::Parse { mut at, msg } => {
                at.file.get_or_insert_with(|| path.to_path_buf());
                BrdfError::Parse { at, msg }
            }
            BrdfError::Unsupported { mut at, msg } => {
                at.file.get_or_insert_with(|| path.to_path_buf());
                BrdfError::Unsupported { at, msg }
            }
            BrdfError::Invalid(msg) => BrdfError::Parse {
                at: Location {
                    file: Some(path.to_path_buf()),
                    line: None,
                },
                msg,
            },
            e => e,
        }
    }
}

/// `Result` with [`BrdfError`] as the default error type.
pub type Result<T, E = BrdfError> = std::result::Result<T, E>;
