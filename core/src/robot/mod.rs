//! Robot models (serial arms from a DH table or a URDF), their kinematics, and the simulated
//! velocity-controlled arm that a replay drives at 500 Hz.
//!
//! Conventions: joint values in rad (revolute) or m (prismatic), in the model's joint order;
//! poses are in the model's base frame (the DH base frame, or the URDF root link), metres.

mod cover;
mod directed;
mod error;
mod kinematics;
mod mesh;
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

/// The one way a robot is named, on the command line and in a cell file: a built-in model
/// (`ur3e`, `ur5e`, `ur10e`, `ur16e`) or the path of a URDF file, relative to `base_dir` when
/// given (a cell file's directory) and to the working directory otherwise.
///
/// `options` apply to a URDF; a built-in model takes none but a tip link
/// ([`RobotError::TipOnBuiltIn`]). A name that is neither a built-in model nor an existing file
/// is [`RobotError::UnknownRobot`].
///
/// ```
/// use hrc_core::robot::{RobotError, UrdfOptions, load};
///
/// let ur10e = load("ur10e", None, &UrdfOptions::default())?;
/// assert_eq!((ur10e.name.as_str(), ur10e.dof()), ("ur10e", 6));
///
/// // A relative URDF path is found from the base directory.
/// let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/benchmarks/mbm-ur5");
/// let ur5 = load("ur5_spherized.urdf", Some(&dir), &UrdfOptions::default())?;
/// assert_eq!(ur5.dof(), 6);
///
/// assert!(matches!(load("ur11", None, &UrdfOptions::default()), Err(RobotError::UnknownRobot(_))));
/// let tip = UrdfOptions { tip: Some("tool0".into()), ..UrdfOptions::default() };
/// assert!(matches!(load("ur5e", None, &tip), Err(RobotError::TipOnBuiltIn { .. })));
/// # Ok::<(), RobotError>(())
/// ```
pub fn load(spec: &str, base_dir: Option<&std::path::Path>, options: &UrdfOptions) -> Result<RobotModel, RobotError> {
    if let Some(ur) = UrModel::from_name(spec) {
        if options.tip.is_some() {
            return Err(RobotError::TipOnBuiltIn { robot: spec.to_owned() });
        }
        return Ok(ur.model());
    }
    let path = match base_dir {
        Some(dir) => dir.join(spec),
        None => std::path::PathBuf::from(spec),
    };
    if !path.exists() {
        return Err(RobotError::UnknownRobot(spec.to_owned()));
    }
    load_urdf(&path, options)
}
