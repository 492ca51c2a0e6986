use thiserror::Error;

/// What can be wrong with a robot description or a joint vector.
#[derive(Debug, Error)]
pub enum RobotError {
    #[error("unknown robot {0:?}: expected ur3e, ur5e, ur10e, ur16e or a path to a .urdf file")]
    UnknownRobot(String),
    /// A robot given as a built-in model with a tip link, which only a URDF model can have.
    #[error("a tip link applies to URDF models; {robot} ends at its DH flange")]
    TipOnBuiltIn { robot: String },
    /// A URDF file that cannot be read.
    #[error("{file}: cannot read")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Urdf { file: String, message: String },
    #[error("expected {expected} joint values ({names}), got {actual}")]
    JointCount { expected: usize, actual: usize, names: String },
    #[error("joint {name}: {value} is outside [{lower}, {upper}]")]
    OutOfLimits { name: String, value: f64, lower: f64, upper: f64 },
    #[error("unknown link {0:?}")]
    UnknownLink(String),
}

/// Every robot error is about a model or a joint vector the user gave.
impl crate::Kind for RobotError {
    fn kind(&self) -> crate::ErrorKind {
        crate::ErrorKind::Input
    }
}
