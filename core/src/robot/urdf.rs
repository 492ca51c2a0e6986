//! Serial arms from URDF files, parsed with the `urdf-rs` crate.
//!
//! What is taken: revolute, continuous, prismatic and fixed joints with their limits (URDF 1.2
//! `acceleration` where given); `<collision>` spheres, cylinders, capsules and boxes, covered
//! by spheres ([`spheres_along`](super::model)). The degrees of freedom are the movable joints
//! on the path from the root link to the tip; movable joints off that path (a gripper's
//! fingers) are frozen at 0, or at the limit nearest to 0. Floating, planar and spherical
//! joints are refused.
//!
//! A mesh (STL) is found ([`mesh::resolve`]: `package://` URIs in
//! [`UrdfOptions::package_path`] and above the URDF, other paths from the URDF's folder), read
//! and covered by spheres that hold every point of its surface ([`cover_triangles`]). A link
//! whose mesh cannot be found or read falls back to a weaker approximation: spheres of
//! [`UrdfOptions::mesh_cover_m`] along the segments from the link origin to each child joint's
//! origin (the link's "bones"), or one sphere at the origin for a leaf; the model lists every
//! link so approximated, with the reason, in [`RobotModel::approximations`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::cover::{CoverOptions, cover_triangles};
use super::mesh;
use super::model::spheres_along;
use super::{DEFAULT_ACCELERATION_RADPS2, Joint, JointKind, JointLimits, Link, RobotError, RobotModel, Sphere};

/// How a URDF becomes a model.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfOptions {
    /// The tool link; default: the child link of the last movable joint of the longest chain.
    pub tip: Option<String>,
    /// Acceleration limit where the URDF gives none, rad/s^2 or m/s^2.
    pub acceleration: f64,
    /// Speed limit where the URDF gives none (continuous joints without `<limit>`).
    pub default_velocity: f64,
    /// Cover radius of the bones of a link whose mesh cannot be read, m.
    pub mesh_cover_m: f64,
    /// Folders that hold ROS packages, searched for `package://` meshes ([`mesh::resolve`]).
    pub package_path: Vec<PathBuf>,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        Self {
            tip: None,
            acceleration: DEFAULT_ACCELERATION_RADPS2,
            default_velocity: std::f64::consts::PI,
            mesh_cover_m: 0.06,
            package_path: Vec::new(),
        }
    }
}

/// Loads a URDF file.
pub fn load_urdf(path: &Path, options: &UrdfOptions) -> Result<RobotModel, RobotError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| RobotError::Read { file: file.clone(), source })?;
    parse_urdf(&text, &file, options)
}

/// Parses URDF text; `file` names the source in errors.
pub fn parse_urdf(text: &str, file: &str, options: &UrdfOptions) -> Result<RobotModel, RobotError> {
    let err = |message: String| RobotError::Urdf { file: file.to_owned(), message };
    let robot = urdf_rs::read_from_string(text).map_err(|e| err(format!("does not parse as URDF: {e}")))?;
    let urdf_dir = Path::new(file).parent().unwrap_or(Path::new(".")).to_path_buf();

    let mut index = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if index.insert(l.name.as_str(), i).is_some() {
            return Err(err(format!("link {:?} is defined twice", l.name)));
        }
    }
    // The joint that has each link as its child.
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let p = *index
            .get(j.parent.link.as_str())
            .ok_or_else(|| err(format!("joint {:?}: parent link {:?} is not defined", j.name, j.parent.link)))?;
        let c = *index
            .get(j.child.link.as_str())
            .ok_or_else(|| err(format!("joint {:?}: child link {:?} is not defined", j.name, j.child.link)))?;
        if let Some(other) = parent_joint[c] {
            return Err(err(format!(
                "link {:?} is the child of joints {:?} and {:?}: the URDF is not a tree (a loop)",
                j.child.link, robot.joints[other].name, j.name
            )));
        }
        use urdf_rs::JointType as T;
        if matches!(j.joint_type, T::Floating | T::Planar | T::Spherical) {
            return Err(err(format!(
                "joint {:?}: type {:?} is not supported (revolute, continuous, prismatic or fixed)",
                j.name, j.joint_type
            )));
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|&l| parent_joint[l].is_none()).collect();
    let root = match roots[..] {
        [r] => r,
        [] => return Err(err("every link has a parent joint: the joints form a loop".into())),
        _ => {
            let names: Vec<&str> = roots.iter().map(|&r| robot.links[r].name.as_str()).collect();
            return Err(err(format!("several root links ({}): the URDF must be one tree", names.join(", "))));
        }
    };

    // Depth-first from the root: topological order, and the movable-joint depth of each link.
    let movable = |ji: usize| !matches!(robot.joints[ji].joint_type, urdf_rs::JointType::Fixed);
    let mut order = Vec::with_capacity(robot.links.len());
    let mut depth = vec![0usize; robot.links.len()];
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        order.push(l);
        for &ji in children[l].iter().rev() {
            let c = index[robot.joints[ji].child.link.as_str()];
            depth[c] = depth[l] + usize::from(movable(ji));
            stack.push(c);
        }
    }
    if order.len() != robot.links.len() {
        let lost: Vec<&str> =
            (0..robot.links.len()).filter(|l| !order.contains(l)).map(|l| robot.links[l].name.as_str()).collect();
        return Err(err(format!("links {} are not connected to the root: the joints form a loop", lost.join(", "))));
    }

    let tip = match &options.tip {
        Some(name) => *index.get(name.as_str()).ok_or_else(|| err(format!("tip link {name:?} is not defined")))?,
        None => {
            // The child of the deepest movable joint, first in document order on ties.
            let best = (0..robot.links.len())
                .filter(|&l| parent_joint[l].is_some_and(movable))
                .max_by_key(|&l| (depth[l], std::cmp::Reverse(l)));
            best.ok_or_else(|| {
                err("no movable joint: a robot needs at least one revolute, continuous or prismatic joint".into())
            })?
        }
    };
    // The chain root -> tip, and its movable joints in order.
    let mut chain_joints = Vec::new();
    let mut l = tip;
    while let Some(ji) = parent_joint[l] {
        if movable(ji) {
            chain_joints.push(ji);
        }
        l = index[robot.joints[ji].parent.link.as_str()];
    }
    chain_joints.reverse();
    if chain_joints.is_empty() {
        return Err(err(format!(
            "no movable joint between the root {:?} and the tip {:?}",
            robot.links[root].name, robot.links[tip].name
        )));
    }

    let mut joints = Vec::new();
    let mut dof_of = HashMap::new();
    for &ji in &chain_joints {
        let j = &robot.joints[ji];
        dof_of.insert(ji, joints.len());
        joints.push(Joint {
            name: j.name.clone(),
            kind: kind(j),
            axis: axis(j).map_err(err)?,
            limits: limits(j, options).map_err(err)?,
        });
    }

    let mut approximations = Vec::new();
    let mut position = vec![0usize; robot.links.len()];
    let mut links = Vec::with_capacity(order.len());
    for &li in &order {
        let ul = &robot.links[li];
        let (parent, pre, joint) = match parent_joint[li] {
            None => (None, Isometry3::identity(), None),
            Some(ji) => {
                let j = &robot.joints[ji];
                let parent = position[index[j.parent.link.as_str()]];
                let origin = pose(&j.origin);
                match dof_of.get(&ji) {
                    Some(&dof) => (Some(parent), origin, Some(dof)),
                    None if movable(ji) => {
                        // Off the chain: frozen at 0 or the limit nearest to it.
                        let lim = limits(j, options).map_err(err)?;
                        let value = 0f64.clamp(lim.lower, lim.upper);
                        let a = axis(j).map_err(err)?;
                        let motion = match kind(j) {
                            JointKind::Revolute => Isometry3::from_parts(
                                Translation3::identity(),
                                UnitQuaternion::from_axis_angle(&a, value),
                            ),
                            JointKind::Prismatic => Isometry3::from_parts(
                                Translation3::from(a.into_inner() * value),
                                UnitQuaternion::identity(),
                            ),
                        };
                        (Some(parent), origin * motion, None)
                    }
                    None => (Some(parent), origin, None),
                }
            }
        };
        let spheres = link_spheres(ul, &children[li], &robot.joints, &urdf_dir, options, &mut approximations);
        position[li] = links.len();
        links.push(Link { name: ul.name.clone(), parent, pre, joint, post: Isometry3::identity(), spheres });
    }
    Ok(RobotModel::new(robot.name.clone(), links, joints, position[tip], approximations))
}

/// A link's spheres: primitives covered as they are, meshes read and covered
/// ([`cover_triangles`]); a link whose mesh cannot be read falls back to its bones, and says so
/// in `approximations`.
fn link_spheres(
    link: &urdf_rs::Link,
    children: &[usize],
    joints: &[urdf_rs::Joint],
    urdf_dir: &Path,
    options: &UrdfOptions,
    approximations: &mut Vec<String>,
) -> Vec<Sphere> {
    let mut spheres = Vec::new();
    let mut triangles = Vec::new();
    let mut unread = None;
    for c in &link.collision {
        let at = pose(&c.origin);
        match &c.geometry {
            urdf_rs::Geometry::Sphere { radius } => {
                spheres.push(Sphere { centre_m: at * Point3::origin(), radius_m: *radius })
            }
            urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
                let h = length / 2.0;
                spheres.extend(cover(&at, Vector3::z() * h, *radius));
            }
            urdf_rs::Geometry::Box { size } => {
                let s = size.0;
                let long = (0..3).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(0);
                let cross: f64 = (0..3).filter(|&k| k != long).map(|k| (s[k] / 2.0).powi(2)).sum::<f64>().sqrt();
                let mut half = Vector3::zeros();
                half[long] = s[long] / 2.0;
                spheres.extend(cover(&at, half, cross));
            }
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let scale = scale.map_or(Vector3::repeat(1.0), |s| Vector3::from(s.0));
                let read = mesh::resolve(filename, urdf_dir, &options.package_path)
                    .and_then(|path| mesh::read_triangles(&path, scale, &at));
                match read {
                    Ok(t) => triangles.extend(t),
                    Err(reason) => unread = unread.or(Some(reason)),
                }
            }
        }
    }
    match unread {
        None => spheres.extend(cover_triangles(&triangles, &CoverOptions::default())),
        Some(reason) => {
            let bones: Vec<Point3<f64>> =
                children.iter().map(|&ji| pose(&joints[ji].origin) * Point3::origin()).collect();
            if bones.is_empty() {
                spheres.push(Sphere { centre_m: Point3::origin(), radius_m: options.mesh_cover_m });
            }
            for b in bones {
                spheres.extend(spheres_along(Point3::origin(), b, options.mesh_cover_m));
            }
            approximations.push(format!(
                "{}: {reason}; covered instead by spheres of {} m along its bones",
                link.name, options.mesh_cover_m
            ));
        }
    }
    spheres
}

fn cover(at: &Isometry3<f64>, half: Vector3<f64>, radius: f64) -> Vec<Sphere> {
    let mut s = spheres_along(Point3::from(-half), Point3::from(half), radius);
    for sp in &mut s {
        sp.centre_m = at * sp.centre_m;
    }
    s
}

fn kind(j: &urdf_rs::Joint) -> JointKind {
    match j.joint_type {
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        _ => JointKind::Revolute,
    }
}

fn axis(j: &urdf_rs::Joint) -> Result<Unit<Vector3<f64>>, String> {
    let v = Vector3::from(j.axis.xyz.0);
    Unit::try_new(v, 1e-12).ok_or_else(|| format!("joint {:?}: axis {:?} has no direction", j.name, j.axis.xyz.0))
}

fn limits(j: &urdf_rs::Joint, options: &UrdfOptions) -> Result<JointLimits, String> {
    let l = &j.limit;
    let (lower, upper) = match j.joint_type {
        urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (l.lower, l.upper),
    };
    if lower.is_nan() || upper.is_nan() || lower > upper {
        return Err(format!("joint {:?}: limit lower {} must not exceed upper {}", j.name, l.lower, l.upper));
    }
    let velocity = if l.velocity.is_finite() && l.velocity > 0.0 { l.velocity } else { options.default_velocity };
    let acceleration =
        if l.acceleration.is_finite() && l.acceleration > 0.0 { l.acceleration } else { options.acceleration };
    Ok(JointLimits { lower, upper, velocity, acceleration })
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pitch, yaw] = p.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, pitch, yaw))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Kinematics;
    use std::f64::consts::FRAC_PI_2;

    fn mbm(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/benchmarks/mbm-ur5").join(name)
    }

    fn rot(axis: Vector3<f64>, a: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), a))
    }

    fn at(x: f64, y: f64, z: f64, r: f64, p: f64, yw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yw))
    }

    /// The UR5 chain of the benchmark's URDF, written out joint by joint.
    fn ur5_by_hand(q: &[f64; 6]) -> Isometry3<f64> {
        let (y, z) = (Vector3::y(), Vector3::z());
        at(0.0, 0.0, 0.9144, 0.0, 0.0, 1.57)
            * at(0.0, 0.0, 0.089159, 0.0, 0.0, 0.0)
            * rot(z, q[0])
            * at(0.0, 0.13585, 0.0, 0.0, 1.570796325, 0.0)
            * rot(y, q[1])
            * at(0.0, -0.1197, 0.425, 0.0, 0.0, 0.0)
            * rot(y, q[2])
            * at(0.0, 0.0, 0.39225, 0.0, 1.570796325, 0.0)
            * rot(y, q[3])
            * at(0.0, 0.093, 0.0, 0.0, 0.0, 0.0)
            * rot(z, q[4])
            * at(0.0, 0.0, 0.09465, 0.0, 0.0, 0.0)
            * rot(y, q[5])
    }

    #[test]
    fn benchmark_urdfs_load_and_match_the_chain_by_hand() {
        for file in ["ur5.urdf", "ur5_spherized.urdf"] {
            let m = load_urdf(&mbm(file), &UrdfOptions::default()).unwrap();
            assert_eq!(m.dof(), 6, "{file}");
            assert_eq!(m.links[m.tip].name, "wrist_3_link");
            assert_eq!(
                m.joint_names().collect::<Vec<_>>(),
                [
                    "shoulder_pan_joint",
                    "shoulder_lift_joint",
                    "elbow_joint",
                    "wrist_1_joint",
                    "wrist_2_joint",
                    "wrist_3_joint"
                ]
            );
            let mut k = Kinematics::new(&m);
            for q in [[0.0; 6], [0.3, -1.2, 1.0, -0.4, FRAC_PI_2, 2.0], [-2.5, 0.7, -2.2, 1.4, -0.9, -3.0]] {
                k.update(&m, &q);
                let expected = ur5_by_hand(&q);
                let got = k.pose(m.tip);
                assert!((got.translation.vector - expected.translation.vector).norm() < 1e-12, "{file} {q:?}");
                assert!(got.rotation.angle_to(&expected.rotation) < 1e-12);
            }
        }
    }

    #[test]
    fn spherized_spheres_are_used_as_given_and_meshes_are_approximated() {
        let m = load_urdf(&mbm("ur5_spherized.urdf"), &UrdfOptions::default()).unwrap();
        assert!(m.approximations.is_empty(), "{:?}", m.approximations);
        let upper = &m.links[m.link_index("upper_arm_link").unwrap()];
        assert_eq!(upper.spheres[0], Sphere { centre_m: Point3::new(0.0, 0.0, 0.105), radius_m: 0.08 });
        let total = m.spheres().count();
        let in_file =
            include_str!("../../../datasets/benchmarks/mbm-ur5/ur5_spherized.urdf").matches("<sphere").count();
        assert_eq!(total, in_file);
        let meshes = load_urdf(&mbm("ur5.urdf"), &UrdfOptions::default()).unwrap();
        assert!(meshes.approximations.iter().any(|a| a.starts_with("upper_arm_link")));
        assert!(meshes.spheres().count() > 0);
    }

    /// A two-link arm whose links are the UR10e's upper arm and forearm shells, named the ways
    /// a URDF names meshes.
    fn mesh_arm(upper: &str, fore: &str) -> String {
        format!(
            r#"<robot name="m">
            <link name="a"><collision><geometry><mesh filename="{upper}"/></geometry></collision></link>
            <link name="b"><collision><origin xyz="0 0 0.1" rpy="0.3 0 0"/><geometry><mesh filename="{fore}" scale="1 1 1.5"/></geometry></collision></link>
            <joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.6"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
            </robot>"#
        )
    }

    #[test]
    fn mesh_links_are_covered_from_their_meshes() {
        let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
        let options = UrdfOptions { package_path: vec![robots.clone()], ..UrdfOptions::default() };
        let text = mesh_arm("package://ur_e/ur10e/upperarm.stl", "ur10e/forearm.stl");
        // The relative path is read from the URDF's folder.
        let file = robots.join("ur_e/arm.urdf").display().to_string();
        let m = parse_urdf(&text, &file, &options).unwrap();
        assert!(m.approximations.is_empty(), "{:?}", m.approximations);
        let shells = [
            ("ur10e/upperarm.stl", Vector3::repeat(1.0), Isometry3::identity()),
            ("ur10e/forearm.stl", Vector3::new(1.0, 1.0, 1.5), at(0.0, 0.0, 0.1, 0.3, 0.0, 0.0)),
        ];
        for (link, (stl, scale, origin)) in shells.iter().enumerate() {
            let triangles = mesh::read_triangles(&robots.join("ur_e").join(stl), *scale, origin).unwrap();
            let worst_m = triangles
                .iter()
                .flatten()
                .map(|p| crate::robot::cover::outside_m(&m.links[link].spheres, p))
                .fold(0.0, f64::max);
            assert!(worst_m < 1e-6, "{stl}: a vertex {worst_m} m outside the cover");
        }
    }

    #[test]
    fn an_unread_mesh_falls_back_to_the_bones_and_says_why() {
        let text = mesh_arm("package://nowhere/a.stl", "b.dae");
        let m = parse_urdf(&text, "/tmp/x/arm.urdf", &UrdfOptions::default()).unwrap();
        assert_eq!(m.approximations.len(), 2, "{:?}", m.approximations);
        assert!(
            m.approximations[0].starts_with("a: package://nowhere/a.stl: no package folder"),
            "{:?}",
            m.approximations
        );
        assert!(m.approximations[1].contains("b.dae: not found"), "{:?}", m.approximations);
        assert!(m.approximations.iter().all(|a| a.contains("along its bones")));
        assert!(m.links.iter().all(|l| !l.spheres.is_empty()));
    }

    const TWO_LINKS: &str = r#"<robot name="t">
        <link name="a"><collision><geometry><box size="0.1 0.2 0.6"/></geometry></collision></link>
        <link name="b"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision></link>
        <link name="c"/>
        <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2" effort="1"/></joint>
        <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0 0 0.4"/><axis xyz="1 0 0"/><limit lower="0" upper="0.5" velocity="0.3" effort="1"/></joint>
    </robot>"#;

    #[test]
    fn primitives_are_covered_and_prismatic_joints_move() {
        let m = parse_urdf(TWO_LINKS, "t.urdf", &UrdfOptions::default()).unwrap();
        assert_eq!(m.dof(), 2);
        assert_eq!(m.joints[1].kind, JointKind::Prismatic);
        assert_eq!(m.joints[1].limits.velocity, 0.3);
        assert_eq!(m.joints[0].limits.acceleration, DEFAULT_ACCELERATION_RADPS2);
        // The box's corner (0.05, 0.1, 0.3) is inside some sphere.
        let a = &m.links[0];
        assert!(a.spheres.iter().any(|s| (s.centre_m - Point3::new(0.05, 0.1, 0.3)).norm() <= s.radius_m + 1e-12));
        let mut k = Kinematics::new(&m);
        k.update(&m, &[FRAC_PI_2, 0.25]);
        let tip = k.pose(m.tip).translation.vector;
        assert!((tip - Vector3::new(0.0, 0.25, 0.4)).norm() < 1e-12, "{tip}");
    }

    #[test]
    fn bad_urdfs_name_the_file_and_the_element() {
        let cases = [
            ("<robot", "does not parse"),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>"#,
                "no movable joint",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="x"/><limit velocity="1" lower="0" upper="1"/></joint></robot>"#,
                "joint \"j\": child link \"x\"",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit velocity="1" lower="0" upper="1"/></joint><joint name="k" type="revolute"><parent link="b"/><child link="a"/><limit velocity="1" lower="0" upper="1"/></joint></robot>"#,
                "loop",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>"#,
                "not supported",
            ),
        ];
        for (text, needle) in cases {
            let e = parse_urdf(text, "bad.urdf", &UrdfOptions::default()).unwrap_err().to_string();
            assert!(e.starts_with("bad.urdf: ") && e.contains(needle), "{e:?} should contain {needle:?}");
        }
    }
}
