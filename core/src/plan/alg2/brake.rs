//! Alg. 2's brake: the trajectory after the current point replaced by a stop along the same
//! path, at `q_free` or, when the arm cannot stop that soon, as soon as it can (a late brake),
//! stored in knots dense enough for its curve to be certified.

use super::horizon::first_blocked;
use super::{TrajectoryPlanner, is_rest};
use crate::plan::Timing;
use crate::plan::joint_space::max_abs_diff;
use crate::scale::{JointTrajectory, Knot, RateCap};

/// Spacing of the knots that store a brake, nominal s.
pub(super) const BRAKE_KNOT_S: f64 = 0.01;

/// The densest brake knots tried when the brake's curve is not certified, nominal s: a
/// sixteenth of [`BRAKE_KNOT_S`], finer than a blended trajectory's own knots.
pub(super) const MIN_BRAKE_KNOT_S: f64 = BRAKE_KNOT_S / 16.0;

/// The most pieces a brake is stored in: memory and the brake's certification stay bounded
/// whatever `delta` is (a `plan.step_s` of 1e308 once asked for an unbounded count). A brake
/// as long as a whole horizon of the bundled sessions (1 s at [`MIN_BRAKE_KNOT_S`]) takes
/// 3,200; a brake needing more is stored sparser.
pub(super) const MAX_BRAKE_PIECES: usize = 1 << 16;

impl TrajectoryPlanner {
    /// Replaces the trajectory after `s` by a brake along it to rest at `q_old(s_free)`, or
    /// farther along it where the arm cannot stop that soon (a late brake; see the module
    /// docs); returns the time at which it is at rest, and whether the brake is late.
    pub(super) fn brake(&mut self, s: f64, s_dot: f64, s_free: f64) -> (f64, bool) {
        let Some(old) = self.trajectory.take() else { return (s, false) };
        let dof = old.dof();
        let rest_before = self
            .knots
            .iter()
            .filter(|k| k.t_s >= s && k.t_s <= s_free && is_rest(k))
            .map(|k| k.t_s)
            .fold(f64::NEG_INFINITY, f64::max);
        let mut s_a = rest_before.max(s);
        let (mut q, mut v, mut a) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
        old.eval(s_a, &mut q, &mut v, &mut a);
        let before = [q.clone(), v.clone(), a.clone()];
        let moving = v.iter().chain(&a).any(|x| x.abs() > 1e-9);
        let mut delta = s_free - s_a;
        if moving && delta < 1e-6 {
            // The collision is in the very next step: stop as soon as the brake allows.
            delta = self.config.step_s / 4.0;
        }
        let (junction_s, mut from) = (s_a, Knot { t_s: s_a, q, q_dot: v, q_ddot: a });
        let mut late = false;
        if moving {
            // Where the old trajectory comes to rest by itself after `q_free` (a waypoint of a
            // rest-to-rest motion, or its end) within the limits: no brake need go past it.
            let own_stop_s =
                self.knots.iter().find(|k| k.t_s > s_a + delta && is_rest(k)).map_or(old.end_s(), |k| k.t_s);
            match self.shortest_brake(&old, &from, delta, own_stop_s - s_a, s_dot) {
                Some(d) => {
                    late = d > delta;
                    delta = d;
                }
                None => {
                    late = true;
                    s_a = own_stop_s;
                    delta = 0.0;
                    old.eval(s_a, &mut from.q, &mut from.q_dot, &mut from.q_ddot);
                    from.t_s = s_a;
                }
            }
        }
        self.knots.retain(|k| k.t_s < s_a);
        let changed = self.knots.len();
        if delta > 1e-9 {
            // Sparse knots first; denser ones while the certified check rejects the curve
            // they make (the quintics between them leave a curved old trajectory slightly).
            // A late brake runs into the step found blocked: its curve is certified on the
            // static scene, where the old trajectory was.
            let (mut spacing_s, step_s, timing) = (BRAKE_KNOT_S, self.config.step_s, self.config.timing);
            let (knots, certified) = loop {
                let knots = self.brake_knots(&old, &from, delta, spacing_s);
                // A rest-to-rest brake is on the old trajectory's certified segments.
                let certified = timing == Timing::RestToRest
                    || JointTrajectory::new(&knots).is_ok_and(|brake| {
                        let span = (s_a, brake.end_s());
                        first_blocked(&mut self.planner, &brake, &knots, span, step_s, timing, !late).is_none()
                    });
                if certified || spacing_s <= MIN_BRAKE_KNOT_S {
                    break (knots, certified);
                }
                spacing_s /= 4.0;
            };
            self.stats.uncertified_brakes += usize::from(!certified);
            self.knots.extend(knots);
        } else {
            // At rest at q_free, or where the old trajectory stops by itself.
            let zero = vec![0.0; dof];
            self.knots.push(Knot { q_dot: zero.clone(), q_ddot: zero, ..from });
        }
        self.stats.late_brakes += usize::from(late);
        self.trajectory = Some(old);
        self.rebuild(changed);
        if let Some(new) = &self.trajectory {
            let (mut q, mut v, mut a) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
            new.eval(junction_s, &mut q, &mut v, &mut a);
            for (slot, (x, y)) in self.stats.junction_jump.iter_mut().zip([&q, &v, &a].into_iter().zip(&before)) {
                *slot = slot.max(max_abs_diff(x, y));
            }
        }
        (self.knots.last().map_or(s, |k| k.t_s), late)
    }

    /// The shortest brake of the module docs from `from`, in `[delta, cap]` (nominal s), that
    /// the arm follows within its joint acceleration limits while the scaler runs at `s_dot`:
    /// the scaler's own test, [`RateCap::steady`] of the brake at least `s_dot` (a steady
    /// `s_dot` scales the path's acceleration by `s_dot^2`); `None` when not even `cap` does.
    /// The brake's peak acceleration falls about as `1 / delta`, so the search grows `delta`
    /// by the excess and then bisects between the last brake too hard and the first one within
    /// the limits.
    fn shortest_brake(&self, old: &JointTrajectory, from: &Knot, delta: f64, cap: f64, s_dot: f64) -> Option<f64> {
        let model = self.planner.checker.model();
        // The squared excess of the rate over the brake's steady rate (within: at most 1).
        let excess = |d: f64| {
            let knots = self.brake_knots(old, from, d, BRAKE_KNOT_S);
            JointTrajectory::new(&knots).map_or(f64::INFINITY, |brake| (s_dot / RateCap::steady(model, &brake)).powi(2))
        };
        // A rate of 1 measured a few ulp above it (1.0000000000000009) is full speed, which
        // every brake within the limits allows.
        let within = |e: f64| e <= 1.0 + 1e-9;
        let mut e = excess(delta);
        if within(e) {
            return Some(delta);
        }
        let (mut hard, mut d) = (delta, delta);
        let mut good = loop {
            if d >= cap {
                return None;
            }
            d = (d * e.clamp(1.25, 16.0)).min(cap);
            e = excess(d);
            if within(e) {
                break d;
            }
            hard = d;
        };
        for _ in 0..8 {
            let mid = 0.5 * (hard + good);
            if within(excess(mid)) {
                good = mid;
            } else {
                hard = mid;
            }
        }
        Some(good)
    }

    /// The brake of the module docs from `from` (the old trajectory's state at `s_a`) over
    /// `2 delta`, as knots about `spacing_s` apart from `from` on, and at most
    /// [`MAX_BRAKE_PIECES`] of them (sparser on a brake that long).
    pub(super) fn brake_knots(&self, old: &JointTrajectory, from: &Knot, delta: f64, spacing_s: f64) -> Vec<Knot> {
        let (s_a, dof) = (from.t_s, from.q.len());
        // The cast saturates (an infinite count is usize::MAX) and takes NaN to 0.
        let pieces = ((2.0 * delta / spacing_s).ceil() as usize).clamp(2, MAX_BRAKE_PIECES);
        let (mut qo, mut vo, mut ao) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
        let mut knots = vec![from.clone()];
        for i in 1..=pieces {
            let tau = i as f64 / pieces as f64;
            let sigma = s_a + delta * (2.0 * tau - 2.0 * tau.powi(3) + tau.powi(4));
            let sd = (1.0 - tau).powi(2) * (1.0 + 2.0 * tau);
            let sdd = (12.0 * tau * tau - 12.0 * tau) / (4.0 * delta);
            old.eval(sigma, &mut qo, &mut vo, &mut ao);
            let last = i == pieces;
            knots.push(Knot {
                t_s: s_a + 2.0 * delta * tau,
                q: qo.clone(),
                q_dot: if last { vec![0.0; dof] } else { vo.iter().map(|x| x * sd).collect() },
                q_ddot: if last {
                    vec![0.0; dof]
                } else {
                    ao.iter().zip(&vo).map(|(a, v)| a * sd * sd + v * sdd).collect()
                },
            });
        }
        knots
    }
}
