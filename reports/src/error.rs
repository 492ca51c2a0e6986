use std::io;
use std::path::PathBuf;

/// Why a report could not be made. Input errors name the directory and the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A directory given as a run that lacks one of the run directory's files.
    #[error("{} is not a run directory: {} is missing", .dir.display(), .missing.display())]
    NotARun { dir: PathBuf, missing: PathBuf },
    /// Runs of different sessions in one report, without `--allow-mixed`.
    #[error(
        "{} replays session {}, {} replays {}: runs of different sessions are compared only with --allow-mixed",
        .dir.display(), .session, .first.display(), .first_session
    )]
    Mixed { dir: PathBuf, session: String, first: PathBuf, first_session: String },
    /// A run file that does not parse.
    #[error("{}: {}", .file.display(), .message)]
    Invalid { file: PathBuf, message: String },
    #[error("no run directory given")]
    NoRuns,
    #[error(transparent)]
    Frame(#[from] polars::error::PolarsError),
    #[error("drawing {figure}: {message}")]
    Plot { figure: &'static str, message: String },
    /// A file of the report that could not be written (or its directory made); the cause
    /// follows as the error's source.
    #[error("writing {}", .path.display())]
    Write { path: PathBuf, source: io::Error },
    #[error(transparent)]
    Io(#[from] io::Error),
}

/// A run directory that is not one, or not readable as one, is the user's to fix; a report
/// that cannot be computed, drawn or written is an I/O failure.
impl hrc_core::Kind for ReportError {
    fn kind(&self) -> hrc_core::ErrorKind {
        match self {
            Self::NotARun { .. } | Self::Mixed { .. } | Self::Invalid { .. } | Self::NoRuns => {
                hrc_core::ErrorKind::Input
            }
            Self::Frame(_) | Self::Plot { .. } | Self::Write { .. } | Self::Io(_) => hrc_core::ErrorKind::Io,
        }
    }
}
