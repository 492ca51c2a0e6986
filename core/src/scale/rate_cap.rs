//! How fast the scaler may run a path and still follow the rest of it: a look-ahead that
//! Eq. 17 does not have.
//!
//! Eq. 17 picks each tick's `alpha` from that tick's rows alone. A path may brake harder than
//! the arm can: Alg. 2's brake to rest at `q_free`, designed for the rate the arm had when the
//! collision was found, is followable only as long as the arm stays that slow. If the bound
//! of the safety layer then rises (the human steps back), the one-tick rows let `alpha` climb
//! towards 1 while the path ahead still brakes; the arm, at the end of its acceleration,
//! overshoots the path's stop, off the checked path (`safety.path_gap_rad` of a replay).
//!
//! A steady rate `r` scales the path's acceleration by `r^2` (`q_ddot = q'' r^2`, with
//! `r_dot = 0`), so the arm can follow a segment at any steady `r <= sqrt(a_j / |q''_j|)`,
//! over the joints and over the segment's exact peak. The cap of a segment is the least of
//! these from it to the next knot at rest, where the path stops by itself and the arm with it
//! (the speed command `alpha q'(s)` is zero there whatever `alpha`). Walking forward, the cap
//! only ever rises up to that knot, so once `alpha` is within it, holding `alpha` stays
//! within it, and the arm follows the path to its stop. A segment within the limits (up to
//! `SLACK`) has cap 1; the planner's timings are, so the cap binds on brakes only.

use super::JointTrajectory;
use crate::robot::RobotModel;

/// Excess over the acceleration limits below which a segment is taken as within them. The
/// planner's timings stay below their limits (blended MotionBenchMaker UR5 trajectories peak
/// at 0.999 of them); the slack is for brakes a few percent over, which the arm then runs at
/// full speed, the scaler's acceleration rows taking the excess, rather than Alg. 2 stopping
/// them past `q_free`.
const SLACK: f64 = 0.05;

/// Per segment of a trajectory, the rate `ds/dt` the scaler may run it at.
#[derive(Debug, Clone, PartialEq)]
pub struct RateCap {
    caps: Vec<f64>,
}

impl RateCap {
    pub fn new(model: &RobotModel, path: &JointTrajectory) -> Self {
        let n = path.segments();
        let mut caps = vec![1.0; n];
        for seg in (0..n).rev() {
            let ahead = if seg + 1 < n && !path.starts_at_rest(seg + 1) { caps[seg + 1] } else { 1.0 };
            caps[seg] = segment_cap(model, path, seg).min(ahead);
        }
        Self { caps }
    }

    /// The least cap over all of `path`: the fastest steady rate at which it is followable
    /// from end to end (how Alg. 2 tells a brake the arm can follow at its rate).
    pub fn steady(model: &RobotModel, path: &JointTrajectory) -> f64 {
        (0..path.segments()).map(|seg| segment_cap(model, path, seg)).fold(1.0, f64::min)
    }

    /// The cap at `s` (the segment that holds it, and those after it up to the next rest).
    pub fn at(&self, path: &JointTrajectory, s: f64) -> f64 {
        self.caps.get(path.segment(s)).copied().unwrap_or(1.0)
    }
}

/// `sqrt(1 / load)` of the joint with the largest `load = |q''_j| / a_j` over the segment, 1
/// when every joint is within `1 + SLACK` of its limit (the slack decides which segments bind,
/// not how fast a binding one is run: at its cap the arm is exactly at its limit).
fn segment_cap(model: &RobotModel, path: &JointTrajectory, seg: usize) -> f64 {
    let load = model
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| path.peak_abs_q_ddot(seg, j) / joint.limits.acceleration)
        .fold(0.0, f64::max);
    if load <= 1.0 + SLACK { 1.0 } else { load.recip().sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;
    use crate::scale::Knot;

    fn knot(t_s: f64, q: f64, v: f64, a: f64) -> Knot {
        let pad = |x: f64| [x, 0.0, 0.0, 0.0, 0.0, 0.0].to_vec();
        Knot { t_s, q: pad(q), q_dot: pad(v), q_ddot: pad(a) }
    }

    /// A stop in 0.1 s from 1 rad/s asks for about 15 rad/s^2 of a 5 rad/s^2 joint: the cap
    /// is about `sqrt(1/3)` from the start of the motion to the stop, and 1 after the rest.
    #[test]
    fn a_hard_stop_caps_the_rate_up_to_it_and_not_after() {
        let model = UrModel::Ur10e.model();
        let t = JointTrajectory::new(&[
            knot(0.0, 0.0, 1.0, 0.0),
            knot(0.5, 0.5, 1.0, 0.0),
            knot(0.6, 0.55, 0.0, 0.0),
            knot(1.6, 1.0, 0.0, 0.0),
        ])
        .unwrap();
        let cap = RateCap::new(&model, &t);
        let peak = t.peak_abs_q_ddot(1, 0);
        assert!(peak > 10.0, "{peak}");
        let expected = (5.0 / peak).sqrt();
        for s in [0.0, 0.3, 0.55] {
            assert!((cap.at(&t, s) - expected).abs() < 1e-12, "{s}: {}", cap.at(&t, s));
        }
        // The last segment moves 0.45 rad in 1 s from rest to rest: within the limits.
        assert_eq!(cap.at(&t, 1.0), 1.0);
        // Sampled, the peak is the exact one.
        let mut a = [0.0; 6];
        let sampled = (0..=10_000)
            .map(|i| {
                t.eval(0.5 + 0.1 * f64::from(i) / 10_000.0, &mut [], &mut [], &mut a);
                a[0].abs()
            })
            .fold(0.0, f64::max);
        assert!(sampled <= peak * (1.0 + 1e-12) && sampled >= peak * (1.0 - 1e-5), "{sampled} vs {peak}");
    }
}
