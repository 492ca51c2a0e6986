use thiserror::Error;

/// What can be wrong with a robot description or a joint vector.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RobotError {
    #[error("unknown robot {0:?}: expected ur3e, ur5e, ur10e, ur16e or a path to a .urdf file")]
    UnknownRobot(String),
    #[error("{file}: {message}")]
    Urdf { file: String, message: String },
    #[error("expected {expected} joint values ({names}), got {actual}")]
    JointCount { expected: usize, actual: usize, names: String },
    #[error("joint {name}: {value} is outside [{lower}, {upper}]")]
    OutOfLimits { name: String, value: f64, lower: f64, upper: f64 },
    #[error("unknown link {0:?}")]
    UnknownLink(String),
}
