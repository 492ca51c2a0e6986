use thiserror::Error;

use crate::robot::RobotError;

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
    /// An endpoint the robot cannot take (the wrong number of joints, a joint out of its
    /// limits): the robot's error says which.
    #[error("the {which} configuration")]
    BadConfiguration {
        which: &'static str,
        #[source]
        source: RobotError,
    },
}

/// Scenes, SRDFs, planning requests and configurations all come from the user.
impl crate::Kind for PlanError {
    fn kind(&self) -> crate::ErrorKind {
        crate::ErrorKind::Input
    }
}
