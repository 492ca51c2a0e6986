//! Alg. 2's horizon check (`checkTraj`): the first step of a trajectory that collides, each
//! step certified as a chain of straight edges (rest-to-rest) or as a curve under a speed
//! bound (blended).

use crate::plan::{Planner, Timing};
use crate::scale::{JointTrajectory, Knot};

/// `checkTraj`: the start of the first step (`step_s` long, from `from_s`; the last one ends at
/// `to_s`) of `traj` (through `knots`) that collides with the dynamic scene (or with the static
/// one alone, `dynamic = false`), if any.
///
/// `Timing::RestToRest`: every piece between knots lies on the straight segment between them
/// (a rest-to-rest quintic, or a brake along one), so a step is certified as the chain of
/// straight edges from the step's start through the knots inside it to its end
/// ([`EdgeChecker::is_free`](super::EdgeChecker::is_free), exact there). `Timing::Blended`:
/// the pieces are quintics off any chord, so a step `[t0, t1]` is certified as the curve
/// `eval(t) = q(t0 + t (t1 - t0))`, `t` in `[0, 1]`, with
/// [`EdgeChecker::curve_is_free`](super::EdgeChecker::curve_is_free) and
/// `speed = (t1 - t0) max |q_dot|` from [`speed_bound`].
pub(super) fn first_blocked(
    planner: &mut Planner,
    traj: &JointTrajectory,
    knots: &[Knot],
    (from_s, to_s): (f64, f64),
    step_s: f64,
    timing: Timing,
    dynamic: bool,
) -> Option<f64> {
    let dof = traj.dof();
    let (mut prev, mut q, mut speed) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
    traj.eval(from_s, &mut prev, &mut [], &mut []);
    let mut t0 = from_s;
    for k in 1.. {
        let t1 = (from_s + f64::from(k) * step_s).min(to_s);
        if t1 <= t0 {
            break;
        }
        let free = match timing {
            Timing::RestToRest => {
                let inside = knots.iter().filter(|kn| kn.t_s > t0 && kn.t_s < t1).map(|kn| kn.q.as_slice());
                traj.eval(t1, &mut q, &mut [], &mut []);
                let chain: Vec<&[f64]> = std::iter::once(prev.as_slice()).chain(inside).chain([q.as_slice()]).collect();
                chain.windows(2).all(|w| planner.edges.is_free(&mut planner.checker, w[0], w[1], dynamic))
            }
            Timing::Blended => {
                speed_bound(traj, knots, t0, t1, &mut speed);
                let span = t1 - t0;
                speed.iter_mut().for_each(|v| *v *= span);
                planner.edges.curve_is_free(&mut planner.checker, &speed, dynamic, |t, q| {
                    traj.eval(t0 + t * span, q, &mut [], &mut []);
                })
            }
        };
        if !free {
            return Some(t0);
        }
        std::mem::swap(&mut prev, &mut q);
        t0 = t1;
    }
    None
}

/// Per joint, an upper bound of `|q_dot_j|` over `[t0, t1]` of `traj`, rad/s (or m/s), into
/// `out`. Between two knots the trajectory is one quintic, and so is its restriction to any
/// sub-interval `[u0, u1]`, `h = u1 - u0`, fixed by `(q, q_dot, q_ddot)` at its ends; its
/// Bezier control points are `P0 = q0`, `P1 = q0 + h v0 / 5`, `P2 = q0 + 2 h v0 / 5 + h^2 a0 / 20`,
/// `P3 = q1 - 2 h v1 / 5 + h^2 a1 / 20`, `P4 = q1 - h v1 / 5`, `P5 = q1`, and its derivative is
/// the quartic Bezier curve with control points `5 (P_{i+1} - P_i) / h`, inside their convex
/// hull. So `max_i 5 |P_{i+1} - P_i| / h` bounds `|q_dot|` on the sub-interval, exactly (no
/// limit or sampling assumed), and tightly for short ones. The sub-intervals are `[t0, t1]`
/// cut at the knots inside it; the ends come from `traj.eval`, the knots' values are exact.
pub(super) fn speed_bound(traj: &JointTrajectory, knots: &[Knot], t0: f64, t1: f64, out: &mut [f64]) {
    let dof = traj.dof();
    let at = |t_s: f64| {
        let (mut q, mut q_dot, mut q_ddot) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
        traj.eval(t_s, &mut q, &mut q_dot, &mut q_ddot);
        Knot { t_s, q, q_dot, q_ddot }
    };
    let (first, last) = (at(t0), at(t1));
    let inside = &knots[knots.partition_point(|k| k.t_s <= t0)..knots.partition_point(|k| k.t_s < t1)];
    let chain: Vec<&Knot> = std::iter::once(&first).chain(inside).chain(std::iter::once(&last)).collect();
    out.iter_mut().for_each(|v| *v = 0.0);
    for w in chain.windows(2) {
        let (a, b) = (w[0], w[1]);
        let h = b.t_s - a.t_s;
        for j in 0..dof {
            let bound = if h < 1e-9 {
                // Too short for the control points' differences to be resolved in f64: the
                // speed changes by at most |q_ddot| h there (a few nrad/s).
                a.q_dot[j].abs().max(b.q_dot[j].abs()) + a.q_ddot[j].abs().max(b.q_ddot[j].abs()) * h + 1e-9
            } else {
                let p = [
                    a.q[j],
                    a.q[j] + h * a.q_dot[j] / 5.0,
                    a.q[j] + 2.0 * h * a.q_dot[j] / 5.0 + h * h * a.q_ddot[j] / 20.0,
                    b.q[j] - 2.0 * h * b.q_dot[j] / 5.0 + h * h * b.q_ddot[j] / 20.0,
                    b.q[j] - h * b.q_dot[j] / 5.0,
                    b.q[j],
                ];
                p.windows(2).map(|d| (d[1] - d[0]).abs()).fold(0.0, f64::max) * 5.0 / h
            };
            // A relative 1e-9 covers the rounding of the control points and of `traj.eval`.
            out[j] = out[j].max(bound * (1.0 + 1e-9));
        }
    }
}
