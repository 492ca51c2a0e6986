//! Forward kinematics and point Jacobians, with buffers reused across calls so that the 500 Hz
//! loop allocates nothing.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::{JointKind, RobotModel};

/// The pose of every link of one model at one configuration.
#[derive(Debug, Clone)]
pub struct Kinematics {
    poses: Vec<Isometry3<f64>>,
    /// World position and axis of each degree of freedom, for Jacobians.
    joint_origin: Vec<Point3<f64>>,
    joint_axis: Vec<Vector3<f64>>,
    joint_kind: Vec<JointKind>,
    /// Per link, how its pose follows from its parent's, with the identities and the fixed
    /// joints folded in once: most links then cost one composition instead of three.
    steps: Vec<Step>,
}

#[derive(Debug, Clone, Copy)]
enum Step {
    /// `parent * offset` (a fixed joint: `pre * post`).
    Fixed(Isometry3<f64>),
    /// `parent * pre * motion(q) * post`, with `None` for an identity.
    Moving { joint: usize, pre: Option<Isometry3<f64>>, post: Option<Isometry3<f64>> },
}

fn unless_identity(iso: &Isometry3<f64>) -> Option<Isometry3<f64>> {
    (*iso != Isometry3::identity()).then_some(*iso)
}

impl Kinematics {
    pub fn new(model: &RobotModel) -> Self {
        Self {
            poses: vec![Isometry3::identity(); model.links.len()],
            joint_origin: vec![Point3::origin(); model.dof()],
            joint_axis: vec![Vector3::zeros(); model.dof()],
            joint_kind: model.joints.iter().map(|j| j.kind).collect(),
            steps: model
                .links
                .iter()
                .map(|l| match l.joint {
                    None => Step::Fixed(l.pre * l.post),
                    Some(joint) => Step::Moving { joint, pre: unless_identity(&l.pre), post: unless_identity(&l.post) },
                })
                .collect(),
        }
    }

    /// Computes every link pose at `q` (`q.len()` must be `model.dof()`; the caller checks).
    pub fn update(&mut self, model: &RobotModel, q: &[f64]) {
        debug_assert_eq!(q.len(), model.dof());
        for (i, link) in model.links.iter().enumerate() {
            let parent = link.parent.map(|p| self.poses[p]);
            self.poses[i] = match self.steps[i] {
                Step::Fixed(offset) => parent.map_or(offset, |p| p * offset),
                Step::Moving { joint: j, pre, post } => {
                    let at_joint = match (parent, pre) {
                        (Some(p), Some(pre)) => p * pre,
                        (Some(p), None) => p,
                        (None, Some(pre)) => pre,
                        (None, None) => Isometry3::identity(),
                    };
                    let joint = &model.joints[j];
                    self.joint_origin[j] = Point3::from(at_joint.translation.vector);
                    self.joint_axis[j] = at_joint.rotation * joint.axis.into_inner();
                    let moved = match joint.kind {
                        JointKind::Revolute => Isometry3::from_parts(
                            at_joint.translation,
                            at_joint.rotation * UnitQuaternion::from_axis_angle(&joint.axis, q[j]),
                        ),
                        JointKind::Prismatic => Isometry3::from_parts(
                            Translation3::from(at_joint.translation.vector + self.joint_axis[j] * q[j]),
                            at_joint.rotation,
                        ),
                    };
                    post.map_or(moved, |post| moved * post)
                }
            };
        }
    }

    /// Pose of `link` in the base frame, as of the last [`update`](Self::update).
    pub fn pose(&self, link: usize) -> &Isometry3<f64> {
        &self.poses[link]
    }

    /// The linear-velocity Jacobian of a point fixed to `link`, given in the base frame:
    /// `v = J q_dot`. Writes column `j` into `out[j]`; joints that do not move the link get a
    /// zero column. `out.len()` must be `model.dof()`.
    pub fn point_jacobian(&self, model: &RobotModel, link: usize, p_m: &Point3<f64>, out: &mut [Vector3<f64>]) {
        let moved = model.moved_by(link);
        for (j, col) in out.iter_mut().enumerate() {
            *col = if j >= moved {
                Vector3::zeros()
            } else {
                match self.joint_kind[j] {
                    JointKind::Revolute => self.joint_axis[j].cross(&(p_m - self.joint_origin[j])),
                    JointKind::Prismatic => self.joint_axis[j],
                }
            };
        }
    }

    /// The modified Jacobian of Eq. 17 for one point: `J_r = n^T J(q)`, the map from joint
    /// speeds to the point's speed along `n` (the robot-human direction `n_RH`), given
    /// `n_cross_axis[j] = n x axis_j` from [`directed_axes`](Self::directed_axes).
    /// Since `n . (z x r) = r . (n x z)`, one dot product per joint.
    #[inline]
    pub fn directed_row(
        &self,
        model: &RobotModel,
        link: usize,
        p_m: &Point3<f64>,
        n: &Vector3<f64>,
        n_cross_axis: &[Vector3<f64>],
        out: &mut [f64],
    ) {
        let moved = model.moved_by(link);
        for (j, o) in out.iter_mut().enumerate() {
            *o = if j >= moved {
                0.0
            } else {
                match self.joint_kind[j] {
                    JointKind::Revolute => (p_m - self.joint_origin[j]).dot(&n_cross_axis[j]),
                    JointKind::Prismatic => n.dot(&self.joint_axis[j]),
                }
            };
        }
    }

    /// `n x axis_j` for every degree of freedom, the per-tick part of [`directed_row`](Self::directed_row).
    pub fn directed_axes(&self, n: &Vector3<f64>, out: &mut [Vector3<f64>]) {
        for (o, z) in out.iter_mut().zip(&self.joint_axis) {
            *o = n.cross(z);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ur10e_flange_at_zero() {
        let m = UrModel::Ur10e.model();
        let mut k = Kinematics::new(&m);
        k.update(&m, &[0.0; 6]);
        let (a2, a3, d1, d4, d5, d6) = (-0.6127, -0.57155, 0.1807, 0.17415, 0.11985, 0.11655);
        let p = k.pose(m.tip).translation.vector;
        assert!((p - Vector3::new(a2 + a3, -(d4 + d6), d1 - d5)).norm() < 1e-12, "{p}");
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for ur in [UrModel::Ur3e, UrModel::Ur5e, UrModel::Ur10e, UrModel::Ur16e] {
            let m = ur.model();
            let mut k = Kinematics::new(&m);
            let mut kh = Kinematics::new(&m);
            let mut jac = vec![Vector3::zeros(); m.dof()];
            for _ in 0..50 {
                let q: Vec<f64> = (0..m.dof()).map(|_| rng.random_range(-3.0..3.0)).collect();
                k.update(&m, &q);
                for (link, s) in m.spheres() {
                    let p = k.pose(link) * s.centre_m;
                    k.point_jacobian(&m, link, &p, &mut jac);
                    for j in 0..m.dof() {
                        let h = 1e-6;
                        let mut qp = q.clone();
                        qp[j] += h;
                        kh.update(&m, &qp);
                        let pp = kh.pose(link) * s.centre_m;
                        let mut qm = q.clone();
                        qm[j] -= h;
                        kh.update(&m, &qm);
                        let pm = kh.pose(link) * s.centre_m;
                        let fd = (pp - pm) / (2.0 * h);
                        assert!((fd - jac[j]).norm() < 1e-7, "{} link {link} joint {j}: {fd} vs {}", ur.name(), jac[j]);
                    }
                    // The directed row is n^T J.
                    let n = Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    )
                    .normalize();
                    let mut nz = vec![Vector3::zeros(); m.dof()];
                    let mut row = vec![0.0; m.dof()];
                    k.directed_axes(&n, &mut nz);
                    k.directed_row(&m, link, &p, &n, &nz, &mut row);
                    for j in 0..m.dof() {
                        assert!((row[j] - n.dot(&jac[j])).abs() < 1e-12);
                    }
                }
            }
        }
    }
}
