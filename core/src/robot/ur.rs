//! The UR e-series arms, from Universal Robots' published standard DH tables, covered by
//! spheres computed from the vendor's collision meshes.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::OnceLock;

use super::cover::{CoverOptions, Triangle, cover_triangles};
use super::mesh::stl_triangles;
use super::{DEFAULT_ACCELERATION_RADPS2, Joint, JointKind, JointLimits, Link, RobotModel, Sphere};

/// A built-in UR e-series model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrModel {
    Ur3e,
    Ur5e,
    Ur10e,
    Ur16e,
}

/// One model's table: DH `d1, a2, a3, d4, d5, d6` (m), joint speed limits (deg/s), and its
/// collision shells.
struct Table {
    d1: f64,
    a2: f64,
    a3: f64,
    d4: f64,
    d5: f64,
    d6: f64,
    speed_degps: [f64; 6],
    shells: Shells,
}

/// The vendor's collision meshes (Universal Robots' ROS 2 description, BSD-3-Clause,
/// `core/robots/ur_e/`) of base, shoulder, upper arm, forearm and the three wrists, and where
/// that description places them in its link frames: the shoulder and elbow offsets and the
/// three wrists' offsets along their link z axes, m.
struct Shells {
    stl: [&'static [u8]; 7],
    shoulder_offset_m: f64,
    elbow_offset_m: f64,
    wrist_offset_m: [f64; 3],
}

macro_rules! shells {
    ($base:literal, $shoulder:literal, $upper:literal, $fore:literal, $w1:literal, $w2:literal, $w3:literal) => {
        [
            include_bytes!(concat!("../../robots/ur_e/", $base, "/base.stl")),
            include_bytes!(concat!("../../robots/ur_e/", $shoulder, "/shoulder.stl")),
            include_bytes!(concat!("../../robots/ur_e/", $upper, "/upperarm.stl")),
            include_bytes!(concat!("../../robots/ur_e/", $fore, "/forearm.stl")),
            include_bytes!(concat!("../../robots/ur_e/", $w1, "/wrist1.stl")),
            include_bytes!(concat!("../../robots/ur_e/", $w2, "/wrist2.stl")),
            include_bytes!(concat!("../../robots/ur_e/", $w3, "/wrist3.stl")),
        ]
    };
}

const UR3E: Table = Table {
    d1: 0.15185,
    a2: -0.24355,
    a3: -0.2132,
    d4: 0.13105,
    d5: 0.08535,
    d6: 0.0921,
    speed_degps: [180.0, 180.0, 180.0, 360.0, 360.0, 360.0],
    shells: Shells {
        stl: shells!("ur3e", "ur3e", "ur3e", "ur3e", "ur3e", "ur3e", "ur3e"),
        shoulder_offset_m: 0.120,
        elbow_offset_m: 0.027,
        wrist_offset_m: [-0.104, -0.08535, -0.0921],
    },
};
const UR5E: Table = Table {
    d1: 0.1625,
    a2: -0.425,
    a3: -0.3922,
    d4: 0.1333,
    d5: 0.0997,
    d6: 0.0996,
    speed_degps: [180.0; 6],
    shells: Shells {
        stl: shells!("ur5e", "ur5e", "ur5e", "ur5e", "ur5e", "ur5e", "ur5e"),
        shoulder_offset_m: 0.138,
        elbow_offset_m: 0.007,
        wrist_offset_m: [-0.127, -0.0997, -0.0989],
    },
};
const UR10E: Table = Table {
    d1: 0.1807,
    a2: -0.6127,
    a3: -0.57155,
    d4: 0.17415,
    d5: 0.11985,
    d6: 0.11655,
    speed_degps: [120.0, 120.0, 180.0, 180.0, 180.0, 180.0],
    shells: Shells {
        stl: shells!("ur10e", "ur10e", "ur10e", "ur10e", "ur10e", "ur10e", "ur10e"),
        shoulder_offset_m: 0.1762,
        elbow_offset_m: 0.0393,
        wrist_offset_m: [-0.135, -0.12, -0.1168],
    },
};
const UR16E: Table = Table {
    d1: 0.1807,
    a2: -0.4784,
    a3: -0.36,
    d4: 0.17415,
    d5: 0.11985,
    d6: 0.11655,
    speed_degps: [120.0, 120.0, 180.0, 180.0, 180.0, 180.0],
    shells: Shells {
        stl: shells!("ur10e", "ur10e", "ur16e", "ur16e", "ur10e", "ur10e", "ur10e"),
        shoulder_offset_m: 0.176,
        elbow_offset_m: 0.040,
        wrist_offset_m: [-0.135, -0.12, -0.1168],
    },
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
    /// Geometry: each link's spheres cover the vendor's collision shell of that link
    /// ([`cover_triangles`]): every point of the shell is inside the cover.
    pub fn model(self) -> RobotModel {
        let t = self.table();
        let covers = self.covers();
        let mut links = vec![Link {
            name: LINK_NAMES[0].into(),
            parent: None,
            pre: Isometry3::identity(),
            joint: None,
            post: Isometry3::identity(),
            spheres: covers[0].clone(),
        }];
        let mut joints = Vec::new();
        for (i, post) in t.dh_posts().into_iter().enumerate() {
            links.push(Link {
                name: LINK_NAMES[i + 1].into(),
                parent: Some(i),
                pre: Isometry3::identity(),
                joint: Some(i),
                post,
                spheres: covers[i + 1].clone(),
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

    /// The spheres of each link, DH link frames, computed once per process.
    fn covers(self) -> &'static [Vec<Sphere>; 7] {
        static COVERS: [OnceLock<[Vec<Sphere>; 7]>; 4] = [const { OnceLock::new() }; 4];
        COVERS[self as usize].get_or_init(|| {
            let t = self.table();
            let shells = t.shells_in_dh_frames();
            std::array::from_fn(|i| cover_triangles(&shells[i], &CoverOptions::default()))
        })
    }
}

impl Table {
    /// Each DH frame in the previous one, `Tz(d) Tx(a) Rx(alpha)`; the joint turns about the
    /// previous frame's z axis.
    fn dh_posts(&self) -> [Isometry3<f64>; 6] {
        let dh = [
            (self.d1, 0.0, FRAC_PI_2),
            (0.0, self.a2, 0.0),
            (0.0, self.a3, 0.0),
            (self.d4, 0.0, FRAC_PI_2),
            (self.d5, 0.0, -FRAC_PI_2),
            (self.d6, 0.0, 0.0),
        ];
        dh.map(|(d, a, alpha)| pose(a, 0.0, d, alpha, 0.0, 0.0))
    }

    /// The vendor description's joint origins, each in the parent link's frame, as its
    /// `default_kinematics` derives them from the same DH table. Its first link frame
    /// (`base_link_inertia`) is the DH base frame.
    fn vendor_joints(&self) -> [Isometry3<f64>; 6] {
        [
            pose(0.0, 0.0, self.d1, 0.0, 0.0, 0.0),
            pose(0.0, 0.0, 0.0, FRAC_PI_2, 0.0, 0.0),
            pose(self.a2, 0.0, 0.0, 0.0, 0.0, 0.0),
            pose(self.a3, 0.0, self.d4, 0.0, 0.0, 0.0),
            pose(0.0, -self.d5, 0.0, FRAC_PI_2, 0.0, 0.0),
            pose(0.0, self.d6, 0.0, FRAC_PI_2, PI, PI),
        ]
    }

    /// Where the vendor description puts each shell in its link frame (`<collision><origin>`).
    fn shell_origins(&self) -> [Isometry3<f64>; 7] {
        let s = &self.shells;
        let [w1, w2, w3] = s.wrist_offset_m;
        [
            pose(0.0, 0.0, 0.0, 0.0, 0.0, PI),
            pose(0.0, 0.0, 0.0, 0.0, 0.0, PI),
            pose(0.0, 0.0, s.shoulder_offset_m, FRAC_PI_2, 0.0, -FRAC_PI_2),
            pose(0.0, 0.0, s.elbow_offset_m, FRAC_PI_2, 0.0, -FRAC_PI_2),
            pose(0.0, 0.0, w1, FRAC_PI_2, 0.0, 0.0),
            pose(0.0, 0.0, w2, 0.0, 0.0, 0.0),
            pose(0.0, 0.0, w3, FRAC_PI_2, 0.0, 0.0),
        ]
    }

    /// Each link's shell triangles in its DH frame: both frames are fixed to the same body,
    /// so the vendor frame's pose in the DH frame, read at q = 0, holds at every q.
    fn shells_in_dh_frames(&self) -> [Vec<Triangle>; 7] {
        let (posts, joints, origins) = (self.dh_posts(), self.vendor_joints(), self.shell_origins());
        let (mut dh, mut vendor) = (Isometry3::identity(), Isometry3::identity());
        std::array::from_fn(|i| {
            if i > 0 {
                dh *= posts[i - 1];
                vendor *= joints[i - 1];
            }
            let at = dh.inverse() * vendor * origins[i];
            // The shells are this crate's own files, parsed by a test of each model.
            stl_triangles(self.shells.stl[i], Vector3::repeat(1.0), &at)
                .unwrap_or_else(|e| panic!("bundled UR collision shell {i}: {e}"))
        })
    }
}

/// A pose from a translation and URDF roll-pitch-yaw angles, m and rad.
fn pose(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Kinematics;
    use crate::robot::cover::outside_m;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const MODELS: [UrModel; 4] = [UrModel::Ur3e, UrModel::Ur5e, UrModel::Ur10e, UrModel::Ur16e];

    /// The vendor description's link poses at `q`, base frame, walked joint by joint.
    fn vendor_links(t: &Table, q: &[f64; 6]) -> [Isometry3<f64>; 7] {
        let joints = t.vendor_joints();
        let mut at = Isometry3::identity();
        std::array::from_fn(|i| {
            if i > 0 {
                at = at * joints[i - 1] * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[i - 1]);
            }
            at
        })
    }

    /// The vendor's shells, placed at random joint values by the vendor's own chain, lie
    /// inside the model's spheres placed by the DH chain: the largest distance of a mesh
    /// vertex outside the cover is under a micrometre (the target is 1 cm).
    #[test]
    fn covers_hold_the_vendor_shells_at_any_joint_values() {
        let mut rng = ChaCha8Rng::seed_from_u64(38);
        for ur in MODELS {
            let (t, m) = (ur.table(), ur.model());
            let mut k = Kinematics::new(&m);
            let mut worst_m = 0f64;
            for _ in 0..20 {
                let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-PI..PI));
                k.update(&m, &q);
                let vendor = vendor_links(t, &q);
                for (i, stl) in t.shells.stl.iter().enumerate() {
                    let spheres: Vec<Sphere> = m.links[i]
                        .spheres
                        .iter()
                        .map(|s| Sphere { centre_m: k.pose(i) * s.centre_m, radius_m: s.radius_m })
                        .collect();
                    let placed = vendor[i] * t.shell_origins()[i];
                    for tri in stl_triangles(stl, Vector3::repeat(1.0), &placed).unwrap() {
                        for p in tri {
                            worst_m = worst_m.max(outside_m(&spheres, &p));
                        }
                    }
                }
            }
            assert!(worst_m < 1e-6, "{}: a shell vertex lies {worst_m} m outside the cover", ur.name());
        }
    }

    /// The vendor chain ends where the DH chain does: its `tool0` is the DH flange frame.
    #[test]
    fn the_vendor_chain_is_the_dh_chain() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for ur in MODELS {
            let (t, m) = (ur.table(), ur.model());
            let mut k = Kinematics::new(&m);
            for _ in 0..20 {
                let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-PI..PI));
                k.update(&m, &q);
                let tool0 = vendor_links(t, &q)[6]
                    * pose(0.0, 0.0, 0.0, 0.0, -FRAC_PI_2, -FRAC_PI_2)
                    * pose(0.0, 0.0, 0.0, FRAC_PI_2, 0.0, FRAC_PI_2);
                let flange = k.pose(m.tip);
                assert!((tool0.translation.vector - flange.translation.vector).norm() < 1e-9, "{}", ur.name());
                assert!(tool0.rotation.angle_to(&flange.rotation) < 1e-9, "{}", ur.name());
            }
        }
    }

    #[test]
    fn covers_are_few_and_not_much_wider_than_the_arm() {
        for ur in MODELS {
            let m = ur.model();
            let count = m.spheres().count();
            assert!((7..=7 * CoverOptions::default().max_spheres).contains(&count), "{}: {count}", ur.name());
            let widest = m.spheres().map(|(_, s)| s.radius_m).fold(0.0, f64::max);
            assert!(widest < 0.15, "{}: a sphere of {widest} m", ur.name());
        }
    }
}
