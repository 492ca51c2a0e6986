use thiserror::Error;

/// What can be wrong with the planner's input. A planning failure (no path found in time) is
/// not an error: it is an outcome ([`super::RrtOutcome`]).
#[derive(Debug, Error)]
pub enum PlanError {
    /// A scene, SRDF or request file (or a benchmark directory) that cannot be read.
    #[error("{file}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Scene { file: String, message: String },
    #[error("{file}: {message}")]
    Srdf { file: String, message: String },
    #[error("{file}: {message}")]
    Request { file: String, message: String },
    #[error("the {which} configuration is in collision: {contact}")]
    InCollision { which: &'static str, contact: String },
    #[error("the {which} configuration: {message}")]
    BadConfiguration { which: &'static str, message: String },
}
