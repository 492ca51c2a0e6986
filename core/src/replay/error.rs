use thiserror::Error;

use super::session::SessionError;
use crate::bag::BagError;
use crate::plan::PlanError;
use crate::robot::RobotError;
use crate::safety::SafetyError;
use crate::schedule::ScheduleError;

/// What stops a replay or an audit before it produces figures. Damage inside a log is not
/// one of these: it is a problem recorded in the results while the run goes on.
///
/// The cause is kept as the [`source`](std::error::Error::source), not repeated in the
/// message: print the chain (`anyhow`'s `{:#}`, or [`crate::error_chain`]).
#[derive(Debug, Error)]
pub enum ReplayError {
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error("safety layer")]
    Safety(#[from] SafetyError),
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A planning input that cannot be used (a scene, a pose in collision), named by the file
    /// and key it comes from.
    #[error("{context}")]
    Plan {
        context: String,
        #[source]
        source: PlanError,
    },
    /// A cell file's `robot.model` that does not load.
    #[error("{file}: robot.model")]
    Model {
        file: String,
        #[source]
        source: RobotError,
    },
    /// A cell file that cannot be read.
    #[error("{file}: (file): cannot read")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// A TOML file that does not parse (`key` is `(syntax)`) or does not fit its schema
    /// (`(schema)`: an unknown key, a value of the wrong type).
    #[error("{file}: {key}")]
    Syntax {
        file: String,
        key: &'static str,
        #[source]
        source: crate::TomlError,
    },
    /// A cell, job or session file that is wrong: the file, the key and what was expected.
    #[error("{file}: {key}: {message}")]
    Input { file: String, key: String, message: String },
}

impl crate::Kind for ReplayError {
    fn kind(&self) -> crate::ErrorKind {
        use crate::ErrorKind::Input;
        match self {
            Self::Schedule(e) => e.kind(),
            Self::Bag(e) => e.kind(),
            // A session without maps or joint states is the log the user gave.
            Self::Session(_)
            | Self::Safety(_)
            | Self::Robot(_)
            | Self::Plan { .. }
            | Self::Model { .. }
            | Self::Read { .. }
            | Self::Syntax { .. }
            | Self::Input { .. } => Input,
        }
    }
}
