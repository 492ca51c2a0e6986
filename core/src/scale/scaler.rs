//! Alg. 3: one tick of the trajectory scaler.

use nalgebra::Vector3;

use super::{LowPass, PathVelocity, Problem, RateCap, Row, Solution, solve, solve_reference};
use crate::robot::{DirectedRows, Kinematics, RobotModel};

/// Settings of the scaler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalerConfig {
    /// The robot control period `T`, s (500 Hz: 0.002).
    pub period_s: f64,
    /// Cut-off of the low-pass filter on `v_max`, Hz.
    pub filter_cutoff_hz: f64,
    /// The value that stands for "no bound" (no human in the map) inside the filter, m/s: far
    /// above any collaborative robot's speed, and finite so that the filter can smooth the
    /// return from no bound to a bound.
    pub v_unlimited_mps: f64,
}

impl Default for ScalerConfig {
    fn default() -> Self {
        Self { period_s: 0.002, filter_cutoff_hz: 10.0, v_unlimited_mps: 10.0 }
    }
}

/// Which solver a tick uses for Eq. 17.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Eq17Solver {
    /// The exact interval intersection (the real-time path).
    Fast,
    /// `clarabel` on the same problem (the reference, ~100 times slower).
    Clarabel,
}

/// What `receiveSSM()` yields (Alg. 3, line 4), from the safety layer's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyInput {
    /// m/s; infinite for no bound; NaN is taken as a stop.
    pub v_max_mps: f64,
    /// Unit vector from robot to human, in the robot's base frame (zero when there is none;
    /// one that is not finite is taken as a stop).
    /// The safety layer gives it in the cell frame: the replay rotates it into the base frame
    /// (`replay::CellFrame`), the one place frames are converted.
    pub n_rh: Vector3<f64>,
    /// Safety-rated stop: `delta_s = 0`.
    pub stop: bool,
}

/// One tick's figures, the `/replay/scaling` record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickReport {
    pub alpha: f64,
    /// Path parameter after the tick (Eq. 19).
    pub s: f64,
    /// The nominal `s_dot` at the tick's `s`.
    pub s_dot: f64,
    /// `v_max` after the filter, m/s.
    pub v_max_mps: f64,
    /// The robot's speed towards the human, `max_i n_RH . J_i(q) q_dot`, from the measured
    /// state, m/s (the quantity of the paper's Fig. 13).
    pub v_rh_mps: f64,
    /// The same for the command of this tick, `max_i n_RH . J_i(q) q_dot_cmd`, m/s.
    pub v_rh_cmd_mps: f64,
    /// The acceleration limits gave way to safety this tick.
    pub accel_relaxed: bool,
    /// The path's end has been reached.
    pub done: bool,
}

/// Counts over a scaler's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScalerStats {
    pub ticks: u64,
    pub accel_relaxed_ticks: u64,
}

/// The scaler of Alg. 3 for one path. All buffers are sized at construction: a tick allocates
/// nothing (with the fast solver).
///
/// # Example
///
/// A 1 s move of the UR10e closed through the simulated 500 Hz arm: with no human every tick
/// runs at the nominal speed (`alpha = 1`) and the path ends after 500 ticks at its goal. A
/// safety-rated stop mid-path brakes the arm along its path as hard as its acceleration limits
/// allow, then holds it (`alpha = 0`, zero command); with a bound of 1 cm/s, once the arm has
/// braked, the command's speed towards the human keeps within it whichever way the human is.
///
/// ```
/// use hrc_core::robot::{SimConfig, SimulatedArm, UrModel};
/// use hrc_core::scale::{Eq17Solver, JointTrajectory, PathVelocity, SafetyInput, Scaler, ScalerConfig};
/// use nalgebra::Vector3;
///
/// let model = UrModel::Ur10e.model();
/// let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
/// let q1 = [0.6, -1.3, 1.0, -1.2, -1.3, 0.4];
/// let path = PathVelocity::new(JointTrajectory::rest_to_rest(&q0, &q1, 1.0)?);
/// let mut scaler = Scaler::new(&model, path, ScalerConfig::default(), Eq17Solver::Fast);
/// let mut arm = SimulatedArm::new(&model, &q0, SimConfig::default());
///
/// let free = SafetyInput { v_max_mps: f64::INFINITY, n_rh: Vector3::zeros(), stop: false };
/// let stop = SafetyInput { v_max_mps: 0.0, n_rh: Vector3::zeros(), stop: true };
/// let mut ticks = 0;
/// loop {
///     if ticks == 250 {
///         // Mid-path: a stop, then a slow bound, each on a copy of the scaler and the arm,
///         // for 0.4 s (the arm brakes from 1.1 rad/s in about 0.23 s).
///         let bounds = [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y(), Vector3::z(), -Vector3::z()]
///             .map(|n_rh| SafetyInput { v_max_mps: 0.01, n_rh, stop: false });
///         for safety in [stop].iter().chain(&bounds) {
///             let (mut scaler, mut arm) = (scaler.clone(), arm.clone());
///             let mut r = scaler.tick(safety, arm.q(), arm.q_dot());
///             if safety.stop {
///                 assert!(r.accel_relaxed && r.alpha > 0.9, "the arm cannot stop at once: {r:?}");
///             }
///             for _ in 0..200 {
///                 arm.step(scaler.q_dot_cmd());
///                 scaler.follow_measured(arm.q_dot(), r.alpha);
///                 r = scaler.tick(safety, arm.q(), arm.q_dot());
///             }
///             assert!(!r.accel_relaxed && r.v_rh_cmd_mps <= 0.01 + 1e-9, "{r:?}");
///             if safety.stop {
///                 assert_eq!(r.alpha, 0.0);
///                 assert!(scaler.q_dot_cmd().iter().all(|&v| v == 0.0));
///             }
///         }
///     }
///     let r = scaler.tick(&free, arm.q(), arm.q_dot());
///     assert_eq!(r.alpha, 1.0);
///     arm.step(scaler.q_dot_cmd());
///     ticks += 1;
///     if r.done {
///         break;
///     }
/// }
/// assert_eq!(ticks, 500);
/// assert!(arm.q().iter().zip(&q1).all(|(q, goal)| (q - goal).abs() < 1e-3));
/// # Ok::<(), hrc_core::scale::TrajectoryError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Scaler {
    model: RobotModel,
    path: PathVelocity,
    /// How fast the path may be run and still followed to its next stop.
    cap: RateCap,
    config: ScalerConfig,
    solver: Eq17Solver,
    filter: LowPass,
    kin: Kinematics,
    rows: DirectedRows,
    s: f64,
    q_ref: Vec<f64>,
    dq_ds: Vec<f64>,
    q_dot_cmd: Vec<f64>,
    q_c: Vec<f64>,
    problem: Problem,
    stats: ScalerStats,
    /// `s` at the start of the last tick, and what that tick was.
    s_before: f64,
    last: LastTick,
}

#[derive(Debug, Clone, Copy, Default)]
struct LastTick {
    s_dot: f64,
    accel_relaxed: bool,
}

impl Scaler {
    /// A scaler at the start of `path`, whose width must be `model.dof()`.
    pub fn new(model: &RobotModel, path: PathVelocity, config: ScalerConfig, solver: Eq17Solver) -> Self {
        let n = model.dof();
        assert_eq!(path.trajectory().dof(), n, "path and model must have the same joints");
        let rows = DirectedRows::new(model);
        let mut q_c = vec![0.0; n];
        let path_start_s = path.s_start();
        path.eval(path_start_s, &mut q_c, &mut []);
        Self {
            model: model.clone(),
            s: path.s_start(),
            cap: RateCap::new(model, path.trajectory()),
            path,
            config,
            solver,
            filter: LowPass::new(config.filter_cutoff_hz, config.period_s),
            kin: Kinematics::new(model),
            problem: Problem {
                hard: Vec::with_capacity(rows.len() + 2 * n + 1),
                accel: Vec::with_capacity(2 * n),
                delta_s: 1.0,
            },
            rows,
            q_ref: vec![0.0; n],
            dq_ds: vec![0.0; n],
            q_dot_cmd: vec![0.0; n],
            q_c,
            stats: ScalerStats::default(),
            s_before: path_start_s,
            last: LastTick::default(),
        }
    }

    /// Number of speed points of Eq. 17.
    pub fn speed_points(&self) -> usize {
        self.rows.len()
    }

    pub fn s(&self) -> f64 {
        self.s
    }

    /// How fast `s` ran over the last tick, `ds/dt` (the alpha the arm realised times the
    /// nominal `s_dot`; 0 before the first tick of a path). Alg. 2 brakes for it: at a steady
    /// `s_dot` the arm's acceleration along the path is `s_dot^2` times the path's own.
    pub fn s_dot(&self) -> f64 {
        (self.s - self.s_before) / self.config.period_s
    }

    pub fn path(&self) -> &PathVelocity {
        &self.path
    }

    /// Takes a new path and keeps `s`: how the trajectory planner's replans (Alg. 2) reach the
    /// scaler. Alg. 2 merges so that the new path equals the old one up to the current `s` and
    /// is C2 after it, so nothing here needs to know a replan happened.
    pub fn replace_path(&mut self, path: PathVelocity) {
        assert_eq!(path.trajectory().dof(), self.model.dof(), "path and model must have the same joints");
        self.cap = RateCap::new(&self.model, path.trajectory());
        self.path = path;
    }

    /// Starts a new path from its beginning (the next motion of a task), keeping the filter's
    /// state: the bound the safety layer imposes does not reset between motions.
    pub fn start_path(&mut self, path: PathVelocity) {
        self.replace_path(path);
        self.s = self.path.s_start();
        self.s_before = self.s;
        self.path.eval(self.s, &mut self.q_c, &mut []);
        self.q_dot_cmd.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Eq. 19 for a tick the arm could not follow: when the last tick had to give up the
    /// acceleration limits and no command within them followed the path (the arm's speed was
    /// off the path's tangent by more than a tick's acceleration, or the path braked harder
    /// than the arm can), the arm moved by what it could, not by the command, and `s` advances
    /// by the arm's own progress along the path: the joint speed it held over the tick,
    /// `q_dot_after`, projected on `q'(s)`, and never farther along the path than the arm moved
    /// (below). Returns the alpha the arm realised. After a tick the arm followed, `s` stays
    /// where Eq. 19 put it and the commanded alpha is returned; a tick where safety asked for
    /// more than the arm can brake to, and the command braked it within its limits (see
    /// [`solve`](super::solve)), is one the arm followed, and the projection gives Eq. 19's step.
    ///
    /// The projection `ds = t q_dot_after . q' / |q'|^2` is `q'` at the tick's start taken as
    /// constant over `ds`. Near a point where the path is at rest (the end of a brake, where a
    /// retry or a replan goes on) `|q'|` is nearly zero and grows quickly after it: the `ds`
    /// of the arm's speed there is huge (in `hrc bench replan`, blended: 0.7 s of path in one
    /// tick, 0.84 rad of `q_c`, while the arm moved 0.6 mrad; rest-to-rest: a jump to the end of
    /// a motion 2.7 rad away, which then counted as arrived). Since the scaler drives the arm by speed
    /// alone, such a jump of `q_c` stays as an offset of the arm from the trajectory for the
    /// rest of the motion, off the certified curve. So `ds` is cut back (by bisection) to
    /// where `q(s)` has moved no farther from `q(s_before)` than the arm did, `t |q_dot_after|`.
    pub fn follow_measured(&mut self, q_dot_after: &[f64], commanded_alpha: f64) -> f64 {
        let LastTick { s_dot, accel_relaxed } = self.last;
        if !accel_relaxed || s_dot <= 0.0 {
            return commanded_alpha;
        }
        let (mut along, mut norm2, mut speed2) = (0.0, 0.0, 0.0);
        for j in 0..self.dq_ds.len() {
            along += self.dq_ds[j] * q_dot_after[j];
            norm2 += self.dq_ds[j] * self.dq_ds[j];
            speed2 += q_dot_after[j] * q_dot_after[j];
        }
        if norm2 <= 0.0 {
            return commanded_alpha;
        }
        let t = self.config.period_s;
        let mut ds = ((along / norm2).max(0.0) * t).min(self.path.s_end() - self.s_before);
        let travel2 = speed2 * t * t;
        if self.moved2(ds) > travel2 {
            // `moved2(0) = 0`: `lo` always meets the bound.
            let (mut lo, mut hi) = (0.0, ds);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if self.moved2(mid) <= travel2 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            ds = lo;
        }
        self.s = (self.s_before + ds).min(self.path.s_end());
        self.path.eval(self.s, &mut self.q_c, &mut []);
        ds / (s_dot * t)
    }

    /// `|q(s_before + ds) - q(s_before)|^2`, with `q(s_before)` from the last tick (`q_ref`);
    /// `q_c` is the scratch buffer.
    fn moved2(&mut self, ds: f64) -> f64 {
        self.path.eval(self.s_before + ds, &mut self.q_c, &mut []);
        self.q_c.iter().zip(&self.q_ref).map(|(a, b)| (a - b) * (a - b)).sum()
    }

    /// The robot's speed towards the human for joint speeds `q_dot`, at the configuration and
    /// with the `n_RH` of the last tick, m/s ([`DirectedRows::speed_mps`]).
    pub fn speed_towards_human_mps(&self, q_dot: &[f64]) -> f64 {
        self.rows.speed_mps(q_dot)
    }

    pub fn stats(&self) -> ScalerStats {
        self.stats
    }

    /// `q_dot_cmd` of the last tick (Eq. 18).
    pub fn q_dot_cmd(&self) -> &[f64] {
        &self.q_dot_cmd
    }

    /// `q_c = q(s)` after the last tick (Eq. 20), what the planner replans from.
    pub fn q_c(&self) -> &[f64] {
        &self.q_c
    }

    /// Alg. 3, lines 4-9, given the safety state and the measured robot state.
    pub fn tick(&mut self, safety: &SafetyInput, q: &[f64], q_dot: &[f64]) -> TickReport {
        let t = self.config.period_s;
        let n = self.model.dof();
        // A bound or a direction that is not a number is no bound: a stop, as the safety
        // layer's own (the hardest brake the arm follows along its path), not a zero command.
        let direction_known = safety.n_rh.iter().all(|v| v.is_finite());
        let stop = safety.stop || safety.v_max_mps.is_nan() || !direction_known;
        // Line 5: filter; NaN fails safe to 0, "no bound" is the finite stand-in.
        let raw =
            if safety.v_max_mps.is_nan() { 0.0 } else { safety.v_max_mps.max(0.0).min(self.config.v_unlimited_mps) };
        let v_max = self.filter.apply_min(raw);
        let s_dot = self.path.s_dot_nominal(self.s);
        self.path.eval(self.s, &mut self.q_ref, &mut self.dq_ds);
        // The modified Jacobians at the measured configuration, one n_RH for all points.
        self.kin.update(&self.model, q);
        let n_rh = if direction_known { safety.n_rh } else { Vector3::zeros() };
        self.rows.update(&self.model, &self.kin, &n_rh);
        let p = &mut self.problem;
        p.hard.clear();
        p.accel.clear();
        p.delta_s = if stop { 0.0 } else { 1.0 };
        let v_rh = self.rows.speed_mps(q_dot);
        let mut c_max = f64::NEG_INFINITY;
        for i in 0..self.rows.len() {
            let c = s_dot * crate::robot::dot(self.rows.row(i), &self.dq_ds);
            c_max = c_max.max(c);
            p.hard.push(Row { c, b: v_max });
        }
        // Not in Eq. 17: no faster than the arm can follow the path to its next stop.
        p.hard.push(Row { c: s_dot, b: self.cap.at(self.path.trajectory(), self.s) });
        for (j, joint) in self.model.joints.iter().enumerate() {
            let (v_lim, a_lim) = (joint.limits.velocity, joint.limits.acceleration);
            let c = self.dq_ds[j] * s_dot;
            p.hard.push(Row { c, b: v_lim });
            p.hard.push(Row { c: -c, b: v_lim });
            p.accel.push(Row { c, b: q_dot[j] + a_lim * t });
            p.accel.push(Row { c: -c, b: a_lim * t - q_dot[j] });
        }
        let Solution { alpha, accel_relaxed } = match self.solver {
            Eq17Solver::Fast => solve(p),
            Eq17Solver::Clarabel => solve_reference(p),
        };
        for j in 0..n {
            self.q_dot_cmd[j] = self.dq_ds[j] * s_dot * alpha;
        }
        self.s_before = self.s;
        self.last = LastTick { s_dot, accel_relaxed };
        self.s = (self.s + s_dot * alpha * t).min(self.path.s_end());
        // Snap the last nanosecond: summing periods must not leave a sliver of path behind.
        if self.path.s_end() - self.s < 1e-9 {
            self.s = self.path.s_end();
        }
        self.path.eval(self.s, &mut self.q_c, &mut []);
        self.stats.ticks += 1;
        self.stats.accel_relaxed_ticks += u64::from(accel_relaxed);
        TickReport {
            alpha,
            s: self.s,
            s_dot,
            v_max_mps: v_max,
            v_rh_mps: v_rh,
            v_rh_cmd_mps: (c_max * alpha).max(0.0),
            accel_relaxed,
            done: self.s >= self.path.s_end(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::joint_space::max_abs_diff;
    use crate::robot::{SimConfig, SimulatedArm, UrModel};
    use crate::scale::JointTrajectory;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn path(q0: &[f64], q1: &[f64], duration_s: f64) -> PathVelocity {
        PathVelocity::new(JointTrajectory::rest_to_rest(q0, q1, duration_s).unwrap())
    }

    fn free() -> SafetyInput {
        SafetyInput { v_max_mps: f64::INFINITY, n_rh: Vector3::zeros(), stop: false }
    }

    #[test]
    fn no_human_follows_the_path_exactly() {
        let m = UrModel::Ur10e.model();
        let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
        let q1 = [0.8, -1.2, 0.9, -1.3, -1.2, 0.5];
        let mut sc = Scaler::new(&m, path(&q0, &q1, 3.0), ScalerConfig::default(), Eq17Solver::Fast);
        let mut arm = SimulatedArm::new(&m, &q0, SimConfig::default());
        let mut ticks = 0;
        loop {
            let r = sc.tick(&free(), arm.q(), arm.q_dot());
            assert_eq!(r.alpha, 1.0, "tick {ticks}");
            assert!(!r.accel_relaxed);
            arm.step(sc.q_dot_cmd());
            ticks += 1;
            if r.done {
                break;
            }
        }
        assert_eq!(ticks, 1500);
        for j in 0..6 {
            assert!((arm.q()[j] - q1[j]).abs() < 1e-3, "joint {j}: {} vs {}", arm.q()[j], q1[j]);
        }
    }

    /// A UR10e's scaler at the start of a 2 s move, and the move's state halfway (`s = 1`).
    fn halfway() -> (RobotModel, Scaler, [f64; 6], [f64; 6]) {
        let m = UrModel::Ur10e.model();
        let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
        let q1 = [1.0, -1.0, 0.5, -1.3, -1.2, 0.5];
        let base = Scaler::new(&m, path(&q0, &q1, 2.0), ScalerConfig::default(), Eq17Solver::Fast);
        let (mut q_mid, mut v_mid) = ([0.0; 6], [0.0; 6]);
        base.path().eval(1.0, &mut q_mid, &mut v_mid);
        (m, base, q_mid, v_mid)
    }

    /// A stop mid-path, the arm moving as planned: the command is the hardest brake the arm
    /// can follow (one joint's speed falls by a tick of its acceleration limit, no joint's by
    /// more), along the path; at rest, a stop commands zero. And alpha never falls as `v_max`
    /// rises.
    #[test]
    fn a_stop_brakes_as_hard_as_the_arm_can_and_alpha_is_monotone_in_v_max() {
        let (m, base, q_mid, v_mid) = halfway();
        let mut stopped = base.clone();
        stopped.s = 1.0;
        let stop = SafetyInput { stop: true, ..free() };
        let r = stopped.tick(&stop, &q_mid, &v_mid);
        assert!(r.accel_relaxed && r.alpha > 0.9 && r.alpha < 1.0, "{r:?}");
        let t = ScalerConfig::default().period_s;
        let change = |j: usize| (v_mid[j] - stopped.q_dot_cmd()[j]).abs() / (m.joints[j].limits.acceleration * t);
        assert!((0..6).all(|j| change(j) <= 1.0 + 1e-9), "{:?}", stopped.q_dot_cmd());
        assert!((0..6).any(|j| change(j) > 1.0 - 1e-9), "{:?}", stopped.q_dot_cmd());
        for j in 0..6 {
            assert!((stopped.q_dot_cmd()[j] - r.alpha * v_mid[j]).abs() < 1e-12, "along the path");
        }
        let mut at_rest = base.clone();
        at_rest.s = 1.0;
        let r = at_rest.tick(&stop, &q_mid, &[0.0; 6]);
        assert_eq!((r.alpha, r.accel_relaxed), (0.0, false));
        assert!(at_rest.q_dot_cmd().iter().all(|&v| v == 0.0));
        let n = Vector3::new(1.0, 0.3, -0.2).normalize();
        let mut last = -1.0;
        for k in 0..200 {
            let v_max = f64::from(k) * 0.01;
            let mut sc = base.clone();
            sc.s = 1.0;
            let r = sc.tick(&SafetyInput { v_max_mps: v_max, n_rh: n, stop: false }, &q_mid, &v_mid);
            assert!(r.alpha >= last, "alpha must not fall as v_max rises");
            assert!(r.alpha <= 1.0 && r.alpha >= 0.0);
            if !r.accel_relaxed {
                assert!(r.v_rh_cmd_mps <= v_max + 1e-12, "{} > {v_max}", r.v_rh_cmd_mps);
            }
            last = r.alpha;
        }
    }

    /// A bound or a direction that is not a number, mid-path at speed: the tick is the
    /// stop's, the hardest brake the arm can follow along the path, whatever else the input
    /// says; at rest it holds the arm.
    #[test]
    fn a_nan_bound_or_direction_is_a_stop() {
        let (_, mut base, q_mid, v_mid) = halfway();
        base.s = 1.0;
        let tick = |safety: SafetyInput, q_dot: &[f64]| {
            let mut sc = base.clone();
            let r = sc.tick(&safety, &q_mid, q_dot);
            (r.alpha, r.accel_relaxed, sc.q_dot_cmd().to_vec())
        };
        let stop = SafetyInput { stop: true, ..free() };
        let n = Vector3::x();
        for q_dot in [&v_mid[..], &[0.0; 6]] {
            let expected = tick(stop, q_dot);
            for bad in [
                SafetyInput { v_max_mps: f64::NAN, ..free() },
                SafetyInput { v_max_mps: f64::NAN, n_rh: n, stop: false },
                SafetyInput { v_max_mps: 1.0, n_rh: Vector3::new(f64::NAN, 0.0, 0.0), stop: false },
                SafetyInput { v_max_mps: f64::INFINITY, n_rh: Vector3::new(0.0, f64::INFINITY, 0.0), stop: false },
                SafetyInput { v_max_mps: 1.0, n_rh: n * f64::NEG_INFINITY, stop: false },
            ] {
                assert_eq!(tick(bad, q_dot), expected, "{bad:?}");
            }
        }
        assert_eq!(tick(stop, &[0.0; 6]).0, 0.0);
        assert!(tick(stop, &v_mid).1, "at speed the stop brakes");
    }

    fn knot(t_s: f64, q: Vec<f64>, q_dot: Vec<f64>) -> crate::scale::Knot {
        let n = q.len();
        crate::scale::Knot { t_s, q, q_dot, q_ddot: vec![0.0; n] }
    }

    fn along(q0: &[f64], u: &[f64], x: f64) -> Vec<f64> {
        q0.iter().zip(u).map(|(q, u)| q + x * u).collect()
    }

    /// A tick the arm could not follow, just past a point where the path is at rest (the end
    /// of a brake, where Alg. 2 appends a retry): `q'(s)` is nearly zero there, so the arm's
    /// speed projected on it is a huge `ds` by the linearisation, and `q_c` must still move
    /// only as far along the path as the arm did (here exactly that: the path goes on along
    /// the arm's motion), or the arm, driven by speed alone, is left off the path for good.
    #[test]
    fn following_the_arm_past_a_rest_point_moves_q_c_as_far_as_the_arm() {
        let m = UrModel::Ur10e.model();
        let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
        let u = [0.6, 1.0, -0.5, 0.4, 0.3, -0.2];
        let zero = vec![0.0; 6];
        let knots = [
            knot(0.0, q0.to_vec(), zero.clone()),
            knot(1.0, along(&q0, &u, 0.5), zero.clone()),
            knot(2.0, along(&q0, &u, 1.0), zero.clone()),
        ];
        let traj = JointTrajectory::new(&knots).unwrap();
        let mut sc = Scaler::new(&m, PathVelocity::new(traj), ScalerConfig::default(), Eq17Solver::Fast);
        sc.s = 1.0 + 1e-3;
        let mut q_c = [0.0; 6];
        sc.path().eval(sc.s, &mut q_c, &mut []);
        // The arm overshoots the rest point at 0.3 rad/s along the path, faster than it can brake.
        let v_arm: Vec<f64> = u.iter().map(|u| 0.3 * u).collect();
        let r = sc.tick(&free(), &q_c, &v_arm);
        assert!(r.accel_relaxed, "{r:?}");
        let v_after: Vec<f64> = u.iter().map(|u| 0.29 * u).collect();
        sc.follow_measured(&v_after, r.alpha);
        let t = ScalerConfig::default().period_s;
        let arm_moved: Vec<f64> = q_c.iter().zip(&v_after).map(|(q, v)| q + v * t).collect();
        let off = max_abs_diff(sc.q_c(), &arm_moved);
        assert!(off < 1e-9, "q_c is {off} rad from where the arm went (s = {})", sc.s());
        assert!(sc.s() > 1.0 + 1e-3 && sc.s() < 1.2, "{}", sc.s());
    }

    /// A path at cruise speed, 0.5 rad along `u` in 1 s from rest and on to rest 1 rad later,
    /// and the same path braking to rest 25 ms after the cruise: 80 rad/s^2 where the arm
    /// has 5 (Alg. 2's brake when the collision is in the next step and the rate cap is
    /// ignored).
    fn cruise_then_brake(q0: &[f64]) -> (JointTrajectory, JointTrajectory) {
        let u = [0.6, 1.0, -0.5, 0.4, 0.3, -0.2];
        let zero = vec![0.0; 6];
        let start = [knot(0.0, q0.to_vec(), zero.clone()), knot(1.0, along(q0, &u, 0.5), u.to_vec())];
        let cruise = [knot(1.5, along(q0, &u, 1.0), u.to_vec()), knot(2.5, along(q0, &u, 1.5), zero.clone())];
        let brake = [knot(1.025, along(q0, &u, 0.5125), zero.clone()), knot(3.0, along(q0, &u, 1.5125), zero.clone())];
        let [a, b] = [&cruise[..], &brake[..]].map(|rest| JointTrajectory::new(&[&start[..], rest].concat()).unwrap());
        (a, b)
    }

    /// Closed through the simulated arm: at full speed the path is replaced by one that brakes
    /// to rest far harder than the arm can. The arm overshoots the rest point, the path
    /// parameter follows it, and the arm never leaves `q_c = q(s)` by more than a few mrad, to
    /// the end of the path.
    #[test]
    fn the_arm_stays_on_the_path_through_a_hard_brake_to_rest() {
        let m = UrModel::Ur10e.model();
        let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
        let (cruise, brake) = cruise_then_brake(&q0);
        let goal = {
            let mut q = vec![0.0; 6];
            brake.eval(brake.end_s(), &mut q, &mut [], &mut []);
            q
        };
        let mut sc = Scaler::new(&m, PathVelocity::new(cruise), ScalerConfig::default(), Eq17Solver::Fast);
        let mut arm = SimulatedArm::new(&m, &q0, SimConfig::default());
        let (mut worst, mut relaxed) = (0.0f64, 0);
        let mut brake = Some(brake);
        for tick in 0..5000 {
            if sc.s() > 0.99
                && let Some(b) = brake.take()
            {
                sc.replace_path(PathVelocity::new(b));
            }
            let r = sc.tick(&free(), arm.q(), arm.q_dot());
            arm.step(sc.q_dot_cmd());
            sc.follow_measured(arm.q_dot(), r.alpha);
            relaxed += usize::from(r.accel_relaxed);
            let gap = max_abs_diff(arm.q(), sc.q_c());
            worst = worst.max(gap);
            assert!(gap < 5e-3, "tick {tick}: the arm is {gap} rad from q_c at s = {}", sc.s());
            if r.done {
                break;
            }
        }
        assert!(relaxed > 10, "the brake must be beyond the arm: {relaxed} relaxed ticks");
        assert!(sc.s() >= 3.0, "{}", sc.s());
        let off = max_abs_diff(arm.q(), &goal);
        assert!(off < 5e-3, "the arm ends {off} rad from the goal (worst gap {worst})");
    }

    /// The same hard brake, but known from the start, while safety holds the arm slow and then
    /// lets it go (the human steps back) before the brake. Without the rate cap the one-tick
    /// rows let alpha climb to 1 into the brake (11 mrad past the stop in `hrc bench replan`);
    /// with it, the arm runs at the rate it can follow to the stop, gives up no limit, and
    /// stays on the path as closely as at cruise.
    #[test]
    fn a_released_arm_does_not_speed_into_a_brake_it_cannot_follow() {
        let m = UrModel::Ur10e.model();
        let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
        let (cruise, brake) = cruise_then_brake(&q0);
        let gap_with = |traj: JointTrajectory| {
            let mut sc = Scaler::new(&m, PathVelocity::new(traj), ScalerConfig::default(), Eq17Solver::Fast);
            let mut arm = SimulatedArm::new(&m, &q0, SimConfig::default());
            let (mut worst, mut relaxed, mut fastest) = (0.0f64, 0, 0.0f64);
            for tick in 0..10_000 {
                let slow = SafetyInput { v_max_mps: 0.05, n_rh: Vector3::new(1.0, 0.0, 0.0), stop: false };
                let input = if tick < 600 { slow } else { free() };
                let r = sc.tick(&input, arm.q(), arm.q_dot());
                arm.step(sc.q_dot_cmd());
                sc.follow_measured(arm.q_dot(), r.alpha);
                relaxed += usize::from(r.accel_relaxed);
                worst = worst.max(max_abs_diff(arm.q(), sc.q_c()));
                if sc.s() < 1.0 {
                    fastest = fastest.max(r.alpha);
                }
                if r.done {
                    break;
                }
            }
            (worst, relaxed, fastest)
        };
        let cap = (0..6).map(|j| (5.0 / brake.peak_abs_q_ddot(1, j)).sqrt()).fold(1.0, f64::min);
        let (cruise_gap, _, cruise_alpha) = gap_with(cruise);
        let (gap, relaxed, alpha) = gap_with(brake);
        assert_eq!(relaxed, 0, "no limit given up");
        assert!(gap <= cruise_gap * 1.05, "{gap} rad from the path, {cruise_gap} at cruise");
        assert_eq!(cruise_alpha, 1.0, "free, the cruise runs at full speed");
        assert!((alpha - cap).abs() < 1e-9, "free, the brake path runs at {alpha}, its cap {cap}");
    }

    /// A stop where a curved path (knots whose speeds point different ways, as blended
    /// timing gives) is fastest, closed through the simulated arm, and the run resumed to the
    /// end. Even without a stop the arm trails `q_c = q(s)` by up to a millirad (it holds each
    /// tick's command over the tick, while the path's speed changes). Braking as hard as the
    /// arm can along the path adds nothing measurable to that; commanding zero instead, as the
    /// stop asks (the arm then slows down along the speed it had, in a straight line), leaves
    /// it several millirad off the path for the rest of the motion, since the command is a
    /// speed and nothing brings the arm back.
    #[test]
    fn a_stop_on_a_curved_path_keeps_the_arm_on_it() {
        let m = UrModel::Ur10e.model();
        let q0 = [0.0, -1.5, 1.2, -1.0, -1.5, 0.0];
        let zero = vec![0.0; 6];
        let knots = [
            knot(0.0, q0.to_vec(), zero.clone()),
            knot(1.0, along(&q0, &[0.5, 0.0, 0.0, 0.5, 0.0, 0.0], 1.0), vec![1.0, 0.3, 0.0, 0.6, 0.0, 0.0]),
            knot(1.6, along(&q0, &[0.8, 0.4, -0.3, 0.6, 0.2, 0.0], 1.0), vec![0.0, 0.9, -0.6, 0.0, 0.5, 0.0]),
            knot(2.6, along(&q0, &[0.8, 1.0, -0.6, 0.6, 0.5, 0.0], 1.0), zero.clone()),
        ];
        // With a stop at ticks 650-999 or not, and zero commanded during the stop or the
        // scaler's command: the largest gap of the arm from `q_c` over the run, and how far
        // (rad, in joint space) the arm moved during the stop.
        let run = |stops: bool, zero_command: bool| {
            let traj = JointTrajectory::new(&knots).unwrap();
            let mut sc = Scaler::new(&m, PathVelocity::new(traj), ScalerConfig::default(), Eq17Solver::Fast);
            let mut arm = SimulatedArm::new(&m, &q0, SimConfig::default());
            let (mut worst, mut relaxed, mut stopping) = (0.0f64, 0, 0.0);
            for tick in 0..5000 {
                let stop = stops && (650..1000).contains(&tick);
                let r = sc.tick(&SafetyInput { stop, ..free() }, arm.q(), arm.q_dot());
                let before = arm.q().to_vec();
                arm.step(if zero_command && stop { &zero } else { sc.q_dot_cmd() });
                if stop {
                    stopping += arm.q().iter().zip(&before).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
                }
                sc.follow_measured(arm.q_dot(), r.alpha);
                relaxed += usize::from(r.accel_relaxed);
                worst = worst.max(max_abs_diff(arm.q(), sc.q_c()));
                if r.done {
                    break;
                }
            }
            assert!(!stops || relaxed > 20, "the stop must be beyond the arm: {relaxed} relaxed ticks");
            assert!(sc.s() >= 2.6, "{}", sc.s());
            (worst, stopping)
        };
        let ((unstopped, _), (along_path, stopping), (straight, stopping_straight)) =
            (run(false, false), run(true, false), run(true, true));
        assert!(unstopped < 1.1e-3, "{unstopped}");
        assert!(along_path < unstopped + 1e-4, "{along_path} rad off the path, {unstopped} without the stop");
        assert!(straight > unstopped + 4e-3, "{straight} rad off the path, {along_path} braking along it");
        // Part of the acceleration turns the arm with the path: it stops a little later (here
        // 91.2 against 84.1 mrad).
        assert!(stopping > stopping_straight && stopping < 1.15 * stopping_straight, "{stopping} {stopping_straight}");
    }

    /// Seeded random runs of the simulated arm with a human moving about: wherever the
    /// acceleration limits allowed it, the robot's speed towards the human stays below the
    /// bound, and every tick where they did not is counted.
    #[test]
    fn seeded_random_runs_respect_the_bound() {
        let m = UrModel::Ur10e.model();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut relaxed, mut reported, mut total) = (0u64, 0u64, 0u64);
        for _run in 0..20 {
            let q0: Vec<f64> = (0..6).map(|_| rng.random_range(-2.0..2.0)).collect();
            let q1: Vec<f64> = q0.iter().map(|q| q + rng.random_range(-1.5..1.5)).collect();
            let mut sc =
                Scaler::new(&m, path(&q0, &q1, rng.random_range(1.5..4.0)), ScalerConfig::default(), Eq17Solver::Fast);
            let mut arm = SimulatedArm::new(&m, &q0, SimConfig::default());
            let mut v_max = 1.0f64;
            let mut n =
                Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                    .normalize();
            for _ in 0..3000 {
                // The human's effect: the bound jumps now and then, as maps arrive at 15 Hz.
                if rng.random_bool(0.03) {
                    v_max = if rng.random_bool(0.2) { 0.0 } else { rng.random_range(0.0..1.5) };
                    n = Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    )
                    .normalize();
                }
                let input = SafetyInput { v_max_mps: v_max, n_rh: n, stop: rng.random_bool(0.002) };
                let q = arm.q().to_vec();
                let r = sc.tick(&input, &q, arm.q_dot());
                total += 1;
                if r.accel_relaxed {
                    relaxed += 1;
                } else {
                    assert!(r.v_rh_cmd_mps <= r.v_max_mps + 1e-9, "commanded {} above {}", r.v_rh_cmd_mps, r.v_max_mps);
                    // The arm follows the command exactly when acceleration allowed it.
                    arm.step(sc.q_dot_cmd());
                    // DirectedRows is checked against the point Jacobians in its own tests.
                    let worst = sc.speed_towards_human_mps(arm.q_dot());
                    assert!(worst <= r.v_max_mps + 1e-9, "measured {worst} above {}", r.v_max_mps);
                    if r.done {
                        break;
                    }
                    continue;
                }
                arm.step(sc.q_dot_cmd());
                if r.done {
                    break;
                }
            }
            reported += sc.stats().accel_relaxed_ticks;
        }
        assert_eq!(relaxed, reported, "every relaxed tick is counted in the stats");
        assert!(total > 10_000);
        assert!(relaxed > 0, "the runs must provoke conflicts");
    }
}
