//! Time parametrization of a joint-space path at the joint velocity and acceleration limits.
//!
//! Each segment is a rest-to-rest quintic (minimum-jerk) move along the straight line between
//! its waypoints, as long as the slowest joint needs: peak speed `15/8 |dq| / T`, peak
//! acceleration `10 / sqrt(3) |dq| / T^2`. The trajectory therefore stays exactly on the path
//! that was collision-checked, is C2 (it stops at every waypoint, so the pieces join at rest),
//! and never exceeds a limit. The cost is the stop at each waypoint, which shortcutting keeps
//! few; a blend through waypoints would leave the checked segments.

use crate::robot::RobotModel;
use crate::scale::{JointTrajectory, Knot};

/// Peak speed of a minimum-jerk move per unit of mean speed.
const PEAK_SPEED: f64 = 1.875;
/// Peak acceleration of a minimum-jerk move, in units of `|dq| / T^2`.
const PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;

/// Shortest duration of a rest-to-rest quintic from `a` to `b` within the model's limits, s.
pub fn segment_duration_s(model: &RobotModel, a: &[f64], b: &[f64]) -> f64 {
    model
        .joints
        .iter()
        .zip(a.iter().zip(b))
        .map(|(j, (x, y))| {
            let d = (y - x).abs();
            (PEAK_SPEED * d / j.limits.velocity).max((PEAK_ACCELERATION * d / j.limits.acceleration).sqrt())
        })
        .fold(0.0, f64::max)
}

/// Knots at rest at every waypoint of `path`, the first at `t0_s`. Waypoints that coincide
/// (a zero-length segment) are merged.
pub fn rest_knots(model: &RobotModel, path: &[Vec<f64>], t0_s: f64) -> Vec<Knot> {
    let zero = vec![0.0; model.dof()];
    let mut knots: Vec<Knot> = Vec::with_capacity(path.len());
    let mut t = t0_s;
    for q in path {
        if let Some(last) = knots.last() {
            let dt = segment_duration_s(model, &last.q, q);
            if dt <= 0.0 {
                continue;
            }
            t += dt;
        }
        knots.push(Knot { t_s: t, q: q.clone(), q_dot: zero.clone(), q_ddot: zero.clone() });
    }
    knots
}

/// `q_des(t)` along `path` from `t = 0`, or `None` when the path does not move.
pub fn time_parametrize(model: &RobotModel, path: &[Vec<f64>]) -> Option<JointTrajectory> {
    let knots = rest_knots(model, path, 0.0);
    JointTrajectory::new(&knots).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;

    #[test]
    fn limits_hold_and_the_path_is_followed() {
        let model = UrModel::Ur10e.model();
        let path = vec![
            vec![0.0; 6],
            vec![1.0, -0.5, 0.3, 0.0, 0.2, -2.0],
            vec![1.0, -0.5, 0.3, 0.0, 0.2, -2.0],
            vec![-0.5, 0.5, 0.0, 1.0, 0.0, 0.0],
        ];
        let traj = time_parametrize(&model, &path).unwrap();
        let knots = rest_knots(&model, &path, 0.0);
        assert_eq!(knots.len(), 3, "the repeated waypoint is merged");
        let (mut q, mut v, mut a) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
        let mut worst_v: f64 = 0.0;
        let mut worst_a: f64 = 0.0;
        let n = 20_000;
        for i in 0..=n {
            let t = traj.duration_s() * i as f64 / n as f64;
            traj.eval(t, &mut q, &mut v, &mut a);
            // On the segment between the knots around t.
            let seg = knots.windows(2).find(|w| t >= w[0].t_s && t <= w[1].t_s).unwrap();
            let (p0, p1) = (&seg[0].q, &seg[1].q);
            let lambda = (q[5] - p0[5]) / (p1[5] - p0[5]);
            for j in 0..6 {
                assert!((q[j] - (p0[j] + lambda * (p1[j] - p0[j]))).abs() < 1e-9, "off the straight segment");
                worst_v = worst_v.max(v[j].abs() / model.joints[j].limits.velocity);
                worst_a = worst_a.max(a[j].abs() / model.joints[j].limits.acceleration);
            }
        }
        assert!(worst_v <= 1.0 + 1e-9 && worst_a <= 1.0 + 1e-9, "speed use {worst_v}, acceleration use {worst_a}");
        // The slowest joint of each segment runs at one of its limits.
        assert!(worst_v.max(worst_a) > 0.999, "speed use {worst_v}, acceleration use {worst_a}");
    }
}
