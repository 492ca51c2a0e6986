//! Robot models (serial arms from a DH table or a URDF), their kinematics, and the simulated
//! velocity-controlled arm that a replay drives at 500 Hz.
//!
//! Conventions: joint values in rad (revolute) or m (prismatic), in the model's joint order;
//! poses are in the model's base frame (the DH base frame, or the URDF root link), metres.

mod directed;
mod error;
mod kinematics;
mod model;
mod sim;
mod ur;
mod urdf;

pub use directed::DirectedRows;
pub(crate) use directed::dot;
pub use error::RobotError;
pub use kinematics::Kinematics;
pub use model::{DEFAULT_ACCELERATION_RADPS2, Joint, JointKind, JointLimits, Link, RobotModel, Sphere};
pub use sim::{SimConfig, SimulatedArm};
pub use ur::UrModel;
pub use urdf::{UrdfOptions, load_urdf, parse_urdf};

/// Builds a model from a name (`ur3e`, `ur5e`, `ur10e`, `ur16e`) or a path to a URDF file.
pub fn load(spec: &str) -> Result<RobotModel, RobotError> {
    match UrModel::from_name(spec) {
        Some(m) => Ok(m.model()),
        None if spec.ends_with(".urdf") || std::path::Path::new(spec).exists() => {
            load_urdf(std::path::Path::new(spec), &UrdfOptions::default())
        }
        None => Err(RobotError::UnknownRobot(spec.to_owned())),
    }
}
