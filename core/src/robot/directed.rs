//! The speed of the robot towards the human: the left-hand side of Eq. 17's safety rows.

use nalgebra::{Point3, Vector3};

use super::{Kinematics, RobotModel};

/// The modified Jacobians `J_ri = n_RH^T J_i(q)` of every speed point of a model (the centres of
/// its spheres), one direction `n_RH` for all of them (paper Eq. 17). Everything is in the
/// model's base frame: `n_RH` must be given there.
///
/// The one place that computes the speed towards the human, `max_i J_ri q_dot`: the scaler's
/// constraints, the audit of a recording and the replay's violation check all read it here.
#[derive(Debug, Clone)]
pub struct DirectedRows {
    dof: usize,
    /// Speed points: link and position in the link frame.
    points: Vec<(usize, Point3<f64>)>,
    /// Row `i` is `rows[i * dof..(i + 1) * dof]`.
    rows: Vec<f64>,
    n_cross_axis: Vec<Vector3<f64>>,
}

impl DirectedRows {
    pub fn new(model: &RobotModel) -> Self {
        let points: Vec<_> = model.spheres().map(|(link, s)| (link, s.centre_m)).collect();
        let dof = model.dof();
        Self { dof, rows: vec![0.0; points.len() * dof], points, n_cross_axis: vec![Vector3::zeros(); dof] }
    }

    /// Number of speed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Fills the rows for direction `n_base` (unit, base frame; zero for no human) at the
    /// configuration `kin` was last updated at.
    pub fn update(&mut self, model: &RobotModel, kin: &Kinematics, n_base: &Vector3<f64>) {
        kin.directed_axes(n_base, &mut self.n_cross_axis);
        for (i, &(link, local)) in self.points.iter().enumerate() {
            let world = kin.pose(link) * local;
            let row = &mut self.rows[i * self.dof..(i + 1) * self.dof];
            kin.directed_row(model, link, &world, n_base, &self.n_cross_axis, row);
        }
    }

    /// Row `i`: the speed of point `i` along `n_RH` per unit of each joint speed.
    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        &self.rows[i * self.dof..(i + 1) * self.dof]
    }

    /// The robot's speed towards the human, `max(0, max_i J_ri q_dot)`, m/s: the quantity
    /// bounded by `v_max` (Eq. 15) and plotted in the paper's Fig. 13. Points moving away
    /// do not count, so a robot at rest or retreating has speed 0.
    pub fn speed_mps(&self, q_dot: &[f64]) -> f64 {
        self.rows.chunks_exact(self.dof).map(|row| dot(row, q_dot)).fold(0.0, f64::max)
    }
}

#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;

    #[test]
    fn speed_is_the_largest_directed_point_speed() {
        let m = UrModel::Ur10e.model();
        let mut k = Kinematics::new(&m);
        let q = [0.3, -1.2, 1.1, -1.0, -1.4, 0.2];
        k.update(&m, &q);
        let n = Vector3::new(0.6, -0.8, 0.0);
        let mut rows = DirectedRows::new(&m);
        rows.update(&m, &k, &n);
        let q_dot = [0.5, -0.2, 0.3, 0.1, 0.0, 0.4];
        let mut jac = vec![Vector3::zeros(); 6];
        let brute = m
            .spheres()
            .map(|(link, s)| {
                let p = k.pose(link) * s.centre_m;
                k.point_jacobian(&m, link, &p, &mut jac);
                (0..6).map(|j| n.dot(&jac[j]) * q_dot[j]).sum::<f64>()
            })
            .fold(0.0, f64::max);
        assert!(brute > 0.0);
        assert!((rows.speed_mps(&q_dot) - brute).abs() < 1e-12);
        assert_eq!(rows.speed_mps(&q_dot.map(|v| -v * 0.0)), 0.0);
        rows.update(&m, &k, &Vector3::zeros());
        assert_eq!(rows.speed_mps(&q_dot), 0.0, "no human, no speed towards it");
    }
}
