use nalgebra::{Isometry3, Point3, Unit, Vector3};

use super::RobotError;

/// The makers publish no per-joint acceleration limit; this is the configurable default, rad/s^2.
pub const DEFAULT_ACCELERATION_RADPS2: f64 = 5.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// Limits of one joint: position (rad or m), speed (rad/s or m/s), acceleration (rad/s^2 or
/// m/s^2). Speed and acceleration limits are symmetric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// A degree of freedom of the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Axis of motion in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    pub limits: JointLimits,
}

/// A sphere fixed to a link: centre in the link frame, radius, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    pub centre_m: Point3<f64>,
    pub radius_m: f64,
}

/// A rigid body of the model. Its pose is `pose(parent) * pre * motion(q_joint) * post`, where
/// `motion` is a rotation about (revolute) or a translation along (prismatic) the joint axis.
/// URDF links use `pre` = the joint origin and `post` = identity; DH links use `pre` =
/// identity and `post` = `Tz(d) Tx(a) Rx(alpha)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    pub name: String,
    pub parent: Option<usize>,
    pub pre: Isometry3<f64>,
    /// The degree of freedom that moves this link relative to its parent, if any.
    pub joint: Option<usize>,
    pub post: Isometry3<f64>,
    /// Collision and speed geometry, link frame.
    pub spheres: Vec<Sphere>,
}

/// A serial arm: links in topological order (a parent always before its children), and the
/// degrees of freedom along the chain from the root to the tip, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    /// The link whose pose is the tool pose.
    pub tip: usize,
    /// Links whose collision geometry could not be used as given and was approximated,
    /// with the reason (see `UrdfOptions`).
    pub approximations: Vec<String>,
    /// For each link, how many of the first degrees of freedom move it.
    pub(super) moved_by: Vec<usize>,
}

impl RobotModel {
    /// Assembles a model and derives which joints move which link.
    pub(super) fn new(
        name: String,
        links: Vec<Link>,
        joints: Vec<Joint>,
        tip: usize,
        approximations: Vec<String>,
    ) -> Self {
        let mut moved_by = vec![0usize; links.len()];
        for (i, l) in links.iter().enumerate() {
            let from_parent = l.parent.map_or(0, |p| moved_by[p]);
            moved_by[i] = l.joint.map_or(from_parent, |j| from_parent.max(j + 1));
        }
        Self { name, links, joints, tip, approximations, moved_by }
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    pub fn link_index(&self, name: &str) -> Result<usize, RobotError> {
        self.links.iter().position(|l| l.name == name).ok_or_else(|| RobotError::UnknownLink(name.to_owned()))
    }

    /// Number of the first degrees of freedom that move `link`.
    pub fn moved_by(&self, link: usize) -> usize {
        self.moved_by[link]
    }

    /// Checks a joint vector's length and limits.
    pub fn check_q(&self, q: &[f64]) -> Result<(), RobotError> {
        if q.len() != self.dof() {
            return Err(RobotError::JointCount {
                expected: self.dof(),
                actual: q.len(),
                names: self.joint_names().collect::<Vec<_>>().join(", "),
            });
        }
        for (j, &v) in self.joints.iter().zip(q) {
            if !(v >= j.limits.lower && v <= j.limits.upper) {
                return Err(RobotError::OutOfLimits {
                    name: j.name.clone(),
                    value: v,
                    lower: j.limits.lower,
                    upper: j.limits.upper,
                });
            }
        }
        Ok(())
    }

    /// Every sphere of the model as `(link, sphere)`: the speed points of Eq. 17 and the robot
    /// side of distance and collision queries.
    pub fn spheres(&self) -> impl Iterator<Item = (usize, &Sphere)> {
        self.links.iter().enumerate().flat_map(|(i, l)| l.spheres.iter().map(move |s| (i, s)))
    }
}

/// Spheres that cover the capsule of radius `cover_m` around the segment `a`-`b`: centres
/// spaced at most `cover_m` apart, radius `cover_m * sqrt(5) / 2`, so that a point of the
/// capsule, at most `cover_m` from the axis and `cover_m / 2` along it from a centre, is inside
/// a sphere.
pub(super) fn spheres_along(a: Point3<f64>, b: Point3<f64>, cover_m: f64) -> Vec<Sphere> {
    let n = (((b - a).norm() / cover_m).ceil() as usize).max(1);
    let radius_m = cover_m * 5f64.sqrt() / 2.0;
    (0..=n).map(|k| Sphere { centre_m: a + (b - a) * (k as f64 / n as f64), radius_m }).collect()
}
