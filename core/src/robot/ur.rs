//! The UR e-series arms, from Universal Robots' published standard DH tables
//! (`shared/spec/robots.md`).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

use super::model::spheres_along;
use super::{DEFAULT_ACCELERATION_RADPS2, Joint, JointKind, JointLimits, Link, RobotModel};

/// A built-in UR e-series model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrModel {
    Ur3e,
    Ur5e,
    Ur10e,
    Ur16e,
}

/// One model's table: DH `d1, a2, a3, d4, d5, d6` (m), joint speed limits (deg/s), and the
/// radii (m) of the capsules that cover base column, upper arm, forearm and wrist.
struct Table {
    d1: f64,
    a2: f64,
    a3: f64,
    d4: f64,
    d5: f64,
    d6: f64,
    speed_degps: [f64; 6],
    cover_m: [f64; 4],
}

const UR3E: Table = Table {
    d1: 0.15185,
    a2: -0.24355,
    a3: -0.2132,
    d4: 0.13105,
    d5: 0.08535,
    d6: 0.0921,
    speed_degps: [180.0, 180.0, 180.0, 360.0, 360.0, 360.0],
    cover_m: [0.065, 0.055, 0.05, 0.045],
};
const UR5E: Table = Table {
    d1: 0.1625,
    a2: -0.425,
    a3: -0.3922,
    d4: 0.1333,
    d5: 0.0997,
    d6: 0.0996,
    speed_degps: [180.0; 6],
    cover_m: [0.08, 0.065, 0.055, 0.05],
};
const UR10E: Table = Table {
    d1: 0.1807,
    a2: -0.6127,
    a3: -0.57155,
    d4: 0.17415,
    d5: 0.11985,
    d6: 0.11655,
    speed_degps: [120.0, 120.0, 180.0, 180.0, 180.0, 180.0],
    cover_m: [0.1, 0.08, 0.065, 0.06],
};
const UR16E: Table = Table {
    d1: 0.1807,
    a2: -0.4784,
    a3: -0.36,
    d4: 0.17415,
    d5: 0.11985,
    d6: 0.11655,
    speed_degps: [120.0, 120.0, 180.0, 180.0, 180.0, 180.0],
    cover_m: [0.1, 0.085, 0.07, 0.06],
};

const LINK_NAMES: [&str; 7] =
    ["base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"];
const JOINT_NAMES: [&str; 6] =
    ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"];

impl UrModel {
    pub fn from_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "ur3e" => Some(Self::Ur3e),
            "ur5e" => Some(Self::Ur5e),
            "ur10e" => Some(Self::Ur10e),
            "ur16e" => Some(Self::Ur16e),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Ur3e => "ur3e",
            Self::Ur5e => "ur5e",
            Self::Ur10e => "ur10e",
            Self::Ur16e => "ur16e",
        }
    }

    fn table(self) -> &'static Table {
        match self {
            Self::Ur3e => &UR3E,
            Self::Ur5e => &UR5E,
            Self::Ur10e => &UR10E,
            Self::Ur16e => &UR16E,
        }
    }

    /// The model: standard DH `alpha = [pi/2, 0, 0, pi/2, -pi/2, 0]`, joint range +-2 pi, the
    /// published speed limits, acceleration [`DEFAULT_ACCELERATION_RADPS2`]. The tip is the DH
    /// flange frame (frame 6).
    ///
    /// Geometry: each link is covered by spheres along the segment between its DH frame origin
    /// and the previous one (the links' centre lines in the DH convention), with the table's
    /// cover radius. This is an approximation of the real shells, which sit off those lines by
    /// the shoulder and elbow offsets; the cover radii include that offset as margin.
    pub fn model(self) -> RobotModel {
        let t = self.table();
        let dh: [(f64, f64, f64); 6] = [
            (t.d1, 0.0, FRAC_PI_2),
            (0.0, t.a2, 0.0),
            (0.0, t.a3, 0.0),
            (t.d4, 0.0, FRAC_PI_2),
            (t.d5, 0.0, -FRAC_PI_2),
            (t.d6, 0.0, 0.0),
        ];
        let cover = [t.cover_m[0], t.cover_m[1], t.cover_m[2], t.cover_m[3], t.cover_m[3], t.cover_m[3]];
        let mut links = vec![Link {
            name: LINK_NAMES[0].into(),
            parent: None,
            pre: Isometry3::identity(),
            joint: None,
            post: Isometry3::identity(),
            spheres: spheres_along(Point3::origin(), Point3::new(0.0, 0.0, 0.5 * t.d1), t.cover_m[0]),
        }];
        let mut joints = Vec::new();
        for (i, &(d, a, alpha)) in dh.iter().enumerate() {
            let post = Isometry3::from_parts(
                Translation3::new(a, 0.0, d),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha),
            );
            // The previous frame's origin, seen from this frame: constant, since the joint
            // rotates about an axis through it.
            let previous = post.inverse() * Point3::origin();
            links.push(Link {
                name: LINK_NAMES[i + 1].into(),
                parent: Some(i),
                pre: Isometry3::identity(),
                joint: Some(i),
                post,
                spheres: spheres_along(previous, Point3::origin(), cover[i]),
            });
            joints.push(Joint {
                name: JOINT_NAMES[i].into(),
                kind: JointKind::Revolute,
                axis: Vector3::z_axis(),
                limits: JointLimits {
                    lower: -2.0 * PI,
                    upper: 2.0 * PI,
                    velocity: t.speed_degps[i].to_radians(),
                    acceleration: DEFAULT_ACCELERATION_RADPS2,
                },
            });
        }
        RobotModel::new(self.name().into(), links, joints, 6, Vec::new())
    }
}
