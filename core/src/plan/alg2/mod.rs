//! Alg. 2 of the paper, the trajectory planner of the flexible execution layer.
//!
//! 1. `plan(q_i, q_f, static)`: a trajectory on the static scene only. None found means the
//!    goal is unreachable whatever the human does: `Admissible = false`, the task fails
//!    (`End_R = false`, `Fail = true`).
//! 2. At each map update, `checkTraj(q_c, h_P)`: the trajectory from the current nominal time
//!    `s` to `s + h_P * step_s` is checked against the dynamic scene (static + human with
//!    `d_adm`), along the curve the scaler follows, with the planner's certified curve check
//!    (see the horizon check below).
//! 3. On a collision in step `k`, `q_free` is the trajectory at the end of step `k - 1`, and
//!    `replan(q_des, q_free, q_f)` merges: the trajectory is braked along its own path so that it
//!    comes to rest exactly at `q_free`, and the new piece, planned from `q_free` on the
//!    dynamic scene, starts there at rest. Position, velocity and acceleration stay continuous
//!    (see [`brake`](TrajectoryPlanner) below) and the merged trajectory only ever runs on
//!    checked segments. When the arm cannot stop at `q_free` within its acceleration limits,
//!    it stops farther along its path, the nearest point where it can (a late brake, below).
//! 4. A failed replan is temporary (`tmpFail`): the trajectory ends at `q_free`; after `T`
//!    (`retry_after_s`) a full plan from there on the dynamic scene is tried, and again every
//!    `T` until one succeeds.
//!
//! Event-driven, with two inputs the caller drives: [`TrajectoryPlanner::on_map`] when a new
//! map (new human obstacles) arrives, which checks the horizon and replans, and
//! [`TrajectoryPlanner::on_tick`] at the control rate, which notices the end of the motion
//! (between maps too) and runs the retry after `T`. The caller passes the time and the
//! scaler's nominal time `s`; nothing here reads a clock except to measure how long planning
//! took, and with a [`Budget::Samples`] budget the result does not depend on the machine.
//!
//! The brake. With `s_a` the current `s` (or the last rest knot before `q_free` if the
//! trajectory stops there anyway) and `D = s_free - s_a`, the new trajectory on
//! `[s_a, s_a + 2D]` is `q_old(sigma(s))` with `sigma = s_a + D p(tau)`, `tau = (s - s_a) / 2D`,
//! `p(tau) = 2 tau - 2 tau^3 + tau^4`. `p' = 2 (1 - tau)^2 (1 + 2 tau) >= 0`, so `sigma` runs
//! forward from `s_a` to `s_free` without overshoot; `sigma_dot` goes from 1 to 0 and
//! `sigma_ddot` is 0 at both ends, so `q`, `q_dot = q_old' sigma_dot` and
//! `q_ddot = q_old'' sigma_dot^2 + q_old' sigma_ddot` match the old trajectory at `s_a` and are
//! zero at `q_free`. The brake is stored as knots every `BRAKE_KNOT_S` with the exact values.
//!
//! Its peak deceleration is about `3 |q_dot| / (4 D)`, so a collision found close ahead of a
//! fast arm asks for more than the arm has. The paper's Alg. 2 brakes there anyway; but the
//! scaler commands speeds within the acceleration limits, so the arm would overshoot `q_free`
//! while `q_c` stopped there, and run the new piece offset from it, off every checked path.
//! So `D` is the smallest value from `s_free - s_a` on whose brake the scaler can run at
//! `s_dot`, how fast it runs `s` when the collision is found. A steady `s_dot` scales a
//! path's acceleration by `s_dot^2`, so the test is the scaler's own
//! ([`RateCap`](crate::scale::RateCap)), which also keeps the scaler from running the brake
//! any faster later; a slowed arm stops sooner, a held one at `q_free`. A brake longer than
//! `s_free - s_a` is late ([`Alg2Stats::late_brakes`], `late_brake` in the events): it stops
//! past `q_free`, in the step found blocked, and its curve is certified on the static scene
//! only, as the old trajectory there was. What keeps the human safe there is what does
//! everywhere, the speed bound of the safety layer (Eq. 15); the replan starts where the arm
//! stops, and is a `tmpFail` (`Blocked::Start`) when that is within `d_adm` of the human.
//! When even a brake up to the old trajectory's next stop of its own (a waypoint at rest, or
//! its end) is too hard, the arm keeps to the old trajectory up to that stop, which is within
//! the limits.
//!
//! On a rest-to-rest old trajectory the knots lie on one straight segment, and so do the
//! quintic pieces between them: the brake runs on certified segments. On a blended one the
//! pieces leave the old curve slightly, so the brake's own curve is certified against the
//! dynamic scene with the horizon check's curve check (below), and
//! rebuilt with knots four times denser while it is not, down to `MIN_BRAKE_KNOT_S`; a brake
//! not certified even then is kept (stopping is the safest motion there is) and counted in
//! [`Alg2Stats::uncertified_brakes`]. Position, velocity and acceleration stay continuous at
//! the merge whatever the spacing: the first brake knot is the old trajectory's state at `s_a`.
//!
//! Timing ([`Alg2Config::timing`]): the first plan, the replans and the retries are timed
//! rest-to-rest (a stop at every waypoint) or blended (through the waypoints, TOPP-RA along
//! the certified segments and arcs, knots at 500 Hz; see [`timing`](super::timing)). A blended
//! piece starts and ends at rest, so it joins the brake or the end of the trajectory as a
//! rest-to-rest one does.
//!
//! The horizon check. Between knots the trajectory is a quintic. With rest-to-rest knots it
//! lies on the straight segment between them, so a step is certified as the straight edges
//! through the knots inside it (exact). A blended trajectory's quintics leave every chord, so
//! each step `[t0, t1]` is certified as the curve `q(t0 + t (t1 - t0))`, `t` in `[0, 1]`, by
//! `EdgeChecker::curve_is_free`, which needs `speed[j] >= |dq_j/dt|` on it: `(t1 - t0)` times
//! a bound of `|q_dot_j|` over the step from the Bezier control points of each quintic piece
//! in it (a polynomial's derivative lies in the convex hull of its own control points). That
//! bound holds for any knots, with no appeal to the joint limits or to sampling, so a brake
//! along a blended trajectory is certified the same way. (The curve check would be sound for
//! rest-to-rest knots too, but it probes other configurations than the chords and so moves the
//! replans of the recorded sessions; rest-to-rest keeps the exact chord check.)

use std::time::Instant;

use super::timing::rest_knots;
use super::{Budget, HumanObstacles, PlanError, Planner, Timing};
use crate::scale::{JointTrajectory, Knot};

mod brake;
mod horizon;

use self::horizon::first_blocked;

#[derive(Debug, Clone, PartialEq)]
pub struct Alg2Config {
    /// `h_P`: steps of the trajectory checked ahead of the current configuration.
    pub horizon_steps: usize,
    /// Nominal time of one step, s.
    pub step_s: f64,
    /// `T`: wait after a failed replan before a full plan on the dynamic scene, s.
    pub retry_after_s: f64,
    /// What a replan (and a retry) may spend: samples for replays (the same on any machine),
    /// seconds on a live cell.
    pub replan_budget: Budget,
    /// How the first plan, the replans and the retries are timed.
    pub timing: Timing,
}

impl Default for Alg2Config {
    fn default() -> Self {
        Self {
            horizon_steps: 20,
            step_s: 0.05,
            retry_after_s: 1.0,
            replan_budget: Budget::Seconds(0.05),
            timing: Timing::RestToRest,
        }
    }
}

/// How a motion ended (Alg. 2, lines 21-26).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionOutcome {
    /// The goal was reached: `End_R = true`, `Fail = false`.
    Reached,
    /// The goal is unreachable on the static map: `End_R = false`, `Fail = true`.
    Unreachable,
}

/// Where Alg. 2 is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// `Admissible`, `tmpFail = false`: the trajectory leads to the goal.
    Executing,
    /// `tmpFail`: the last replan failed at `since_s`; the trajectory ends short of the goal.
    TmpFail { since_s: f64 },
    /// The goal was reached: `End_R = true`, `Fail = false`.
    Done,
    /// The goal is unreachable on the static map: `End_R = false`, `Fail = true`.
    Failed,
}

/// What one update did.
#[derive(Debug, Clone, PartialEq)]
pub enum Alg2Event {
    /// The horizon is clear (or nothing is to be checked).
    Clear,
    /// A collision in the horizon; the trajectory was replanned from `q_free` at `s_free`, or
    /// from where a late brake stopped (`late_brake`: the arm could not stop at `q_free`
    /// within its acceleration limits).
    Replanned {
        s_free: f64,
        late_brake: bool,
        planning_us: f64,
    },
    /// A collision in the horizon and no way around it: tmpFail.
    TmpFail {
        s_free: f64,
        late_brake: bool,
        planning_us: f64,
        why: Blocked,
    },
    /// The full plan after `T` in tmpFail, and whether it found a way.
    Retried {
        solved: bool,
        planning_us: f64,
    },
    Finished,
}

/// Why a replan found no way.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "why", content = "detail")]
pub enum Blocked {
    /// The goal is within `d_adm` of the human (the human stands where the robot must go).
    Goal,
    /// `q_free` itself is within `d_adm` (the human came at the robot faster than the horizon).
    Start,
    /// Both ends are free but no path was found within the replan budget.
    NoPath,
    /// The planner refused the query for another reason (a configuration outside the joint
    /// limits, say), which it names.
    Refused(String),
}

/// Counters over a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Alg2Stats {
    pub tmp_fails: usize,
    pub retries: usize,
    /// Brakes that could not stop the arm at `q_free` within its acceleration limits (the
    /// collision was too close for them at the scaler's rate) and stopped farther along the
    /// old trajectory (see the module docs).
    pub late_brakes: usize,
    /// Brakes whose curve the certified check did not accept even with the densest knots
    /// (see the module docs): the robot still brakes along it, the safest motion it has.
    pub uncertified_brakes: usize,
    /// Largest jump, over all merges, between the old and the new trajectory at the junction:
    /// position, velocity, acceleration.
    pub junction_jump: [f64; 3],
}

/// Alg. 2 for one motion from `q_i` to `q_f`.
#[derive(Debug, Clone)]
pub struct TrajectoryPlanner {
    planner: Planner,
    config: Alg2Config,
    goal: Vec<f64>,
    knots: Vec<Knot>,
    trajectory: Option<JointTrajectory>,
    phase: Phase,
    stats: Alg2Stats,
}

impl TrajectoryPlanner {
    /// Line 2: plans on the static scene. A start or goal outside the limits or in collision
    /// with the static scene is an error; no path is `Phase::Failed`.
    pub fn start(mut planner: Planner, config: Alg2Config, q_i: &[f64], q_f: &[f64]) -> Result<Self, PlanError> {
        let planned = planner.plan(q_i, q_f, false)?;
        let mut me = Self {
            planner,
            config,
            goal: q_f.to_vec(),
            knots: Vec::new(),
            trajectory: None,
            phase: Phase::Failed,
            stats: Alg2Stats::default(),
        };
        if let Some(path) = planned.path {
            me.knots = me.timed_knots(&path, 0.0, false);
            me.phase = Phase::Executing;
            me.rebuild(0);
        }
        Ok(me)
    }

    /// Knots along `path` from `t0_s` as the configuration's timing says, blends certified on
    /// the static scene or with the human too (`dynamic`). A path TOPP-RA cannot time is
    /// timed rest-to-rest, which always can.
    fn timed_knots(&mut self, path: &[Vec<f64>], t0_s: f64, dynamic: bool) -> Vec<Knot> {
        let blended = match self.config.timing {
            Timing::Blended => self.planner.time_blended(path, dynamic),
            Timing::RestToRest => None,
        };
        match blended {
            Some(b) => b.knots.into_iter().map(|k| Knot { t_s: k.t_s + t0_s, ..k }).collect(),
            None => rest_knots(self.planner.checker.model(), path, t0_s),
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// How the motion ended, `None` while it runs.
    pub fn outcome(&self) -> Option<MotionOutcome> {
        match self.phase {
            Phase::Done => Some(MotionOutcome::Reached),
            Phase::Failed => Some(MotionOutcome::Unreachable),
            _ => None,
        }
    }

    /// The current `q_des(s)`, `None` when the task failed before it started.
    pub fn trajectory(&self) -> Option<&JointTrajectory> {
        self.trajectory.as_ref()
    }

    pub fn stats(&self) -> &Alg2Stats {
        &self.stats
    }

    pub fn planner_mut(&mut self) -> &mut Planner {
        &mut self.planner
    }

    /// A new map at `now_s` (Alg. 2, lines 6-13): its human obstacles replace the previous
    /// ones, and the `h_P` steps ahead of the scaler's nominal time `s` are checked against
    /// them; a collision there brakes and replans. `s_dot` is how fast the scaler runs `s`
    /// ([`Scaler::s_dot`](crate::scale::Scaler::s_dot)), for which the brake keeps within the
    /// arm's acceleration limits; 1 (full speed) is the safe value when it is not known.
    pub fn on_map(&mut self, now_s: f64, s: f64, s_dot: f64, human: HumanObstacles) -> Alg2Event {
        self.planner.checker.set_human(human);
        match self.phase {
            Phase::Executing if self.trajectory.as_ref().is_some_and(|t| s < t.end_s()) => {
                match self.first_blocked_step(s) {
                    None => Alg2Event::Clear,
                    Some(s_free) => self.replan(now_s, s, s_dot, s_free),
                }
            }
            _ => Alg2Event::Clear,
        }
    }

    /// A control tick at `now_s` with the scaler at `s` (Alg. 2, lines 14-19): the end of
    /// the motion is noticed here, between maps too, and after `T` in tmpFail the full plan on
    /// the dynamic map (the latest map's obstacles) is tried.
    pub fn on_tick(&mut self, now_s: f64, s: f64) -> Alg2Event {
        let Some(end_s) = self.trajectory.as_ref().map(JointTrajectory::end_s) else { return Alg2Event::Clear };
        match self.phase {
            Phase::TmpFail { since_s } if now_s - since_s >= self.config.retry_after_s => self.retry(now_s),
            Phase::Executing if s >= end_s => {
                self.phase = Phase::Done;
                Alg2Event::Finished
            }
            _ => Alg2Event::Clear,
        }
    }

    /// The start time of the first step of the horizon that collides, if any.
    fn first_blocked_step(&mut self, s: f64) -> Option<f64> {
        let traj = self.trajectory.as_ref()?;
        let to_s = (s + self.config.horizon_steps as f64 * self.config.step_s).min(traj.end_s());
        first_blocked(&mut self.planner, traj, &self.knots, (s, to_s), self.config.step_s, self.config.timing, true)
    }

    /// Lines 8-12: brake to rest at `q_free`, plan from there on the dynamic scene, merge.
    /// `planning_us` counts the brake too, whose search for a followable stop is part of it.
    fn replan(&mut self, now_s: f64, s: f64, s_dot: f64, s_free: f64) -> Alg2Event {
        let began = Instant::now();
        let (t_stop, late_brake) = self.brake(s, s_dot, s_free);
        let q_free = self.knots.last().map(|k| k.q.clone()).unwrap_or_default();
        let result = self.extend_from_end(t_stop, &q_free);
        let planning_us = began.elapsed().as_secs_f64() * 1e6;
        match result {
            Ok(()) => {
                self.certify_junction(t_stop, late_brake);
                Alg2Event::Replanned { s_free, late_brake, planning_us }
            }
            Err(why) => {
                self.stats.tmp_fails += 1;
                self.phase = Phase::TmpFail { since_s: now_s };
                Alg2Event::TmpFail { s_free, late_brake, planning_us, why }
            }
        }
    }

    /// The brake's last piece ends with the new motion's acceleration rather than the rest it
    /// was certified with (see [`extend_from_end`](Self::extend_from_end)): a blended
    /// trajectory's piece up to `t_stop` is certified again, and counted in
    /// [`Alg2Stats::uncertified_brakes`] if the check rejects it (on the static scene after a
    /// late brake, as the brake itself). A rest-to-rest motion leaves at rest: nothing changed.
    fn certify_junction(&mut self, t_stop: f64, late_brake: bool) {
        let (Timing::Blended, Some(traj)) = (self.config.timing, self.trajectory.as_ref()) else { return };
        let at = self.knots.partition_point(|k| k.t_s < t_stop);
        let Some(before) = at.checked_sub(1).map(|i| self.knots[i].t_s) else { return };
        let span = (before, t_stop);
        let (step_s, dynamic) = (self.config.step_s, !late_brake);
        if first_blocked(&mut self.planner, traj, &self.knots, span, step_s, Timing::Blended, dynamic).is_some() {
            self.stats.uncertified_brakes += 1;
        }
    }

    /// Lines 14-17: after `T` in tmpFail, a full plan on the dynamic scene from where the
    /// trajectory ends (where the robot stands or is coming to rest).
    fn retry(&mut self, now_s: f64) -> Alg2Event {
        self.stats.retries += 1;
        let Some(last) = self.knots.last().cloned() else { return Alg2Event::Clear };
        let began = Instant::now();
        let solved = self.extend_from_end(last.t_s, &last.q).is_ok();
        let planning_us = began.elapsed().as_secs_f64() * 1e6;
        self.phase = if solved { Phase::Executing } else { Phase::TmpFail { since_s: now_s } };
        Alg2Event::Retried { solved, planning_us }
    }

    /// Plans from `q` (the trajectory's last knot, at rest at `t_s`) to the goal on the dynamic
    /// scene and appends the path, or says why there is none.
    fn extend_from_end(&mut self, t_s: f64, q: &[f64]) -> Result<(), Blocked> {
        let saved = self.planner.config.rrt.clone();
        self.config.replan_budget.apply(&mut self.planner.config.rrt);
        // The endpoint errors (the human at the goal, or `q_free` already too close) are
        // what makes a failure temporary here.
        let planned = self.planner.plan(q, &self.goal, true);
        self.planner.config.rrt = saved;
        let planned = planned.map_err(|e| match e {
            PlanError::InCollision { which: "goal", .. } => Blocked::Goal,
            PlanError::InCollision { .. } => Blocked::Start,
            other => Blocked::Refused(crate::error_chain(&other)),
        })?;
        let path = planned.path.ok_or(Blocked::NoPath)?;
        // The new piece's first knot is `q` at `t_s`, where the trajectory ends at rest
        // already; its acceleration replaces the rest's (a blended motion leaves with one: a
        // zero there would make its first quintic overshoot the limits to catch up).
        let mut more = self.timed_knots(&path, t_s, true).into_iter();
        let changed = self.knots.len().saturating_sub(1);
        if let (Some(first), Some(last)) = (more.next(), self.knots.last_mut()) {
            last.q_dot = first.q_dot;
            last.q_ddot = first.q_ddot;
        }
        self.knots.extend(more);
        self.rebuild(changed);
        Ok(())
    }

    /// The trajectory through the knots again, after a change to those from index `changed`
    /// on: the pieces before knot `changed - 1` are kept ([`JointTrajectory::splice`]).
    fn rebuild(&mut self, changed: usize) {
        if let (Some(first), Some(trajectory)) = (changed.checked_sub(1), self.trajectory.as_mut())
            && self.knots.len() >= 2
            && trajectory.splice(first, &self.knots[first..]).is_ok()
        {
            return;
        }
        self.trajectory = match self.knots.len() {
            0 => None,
            1 => {
                // A trajectory that stays where it is: a second knot a moment later.
                let mut k = self.knots[0].clone();
                k.t_s += 1e-3;
                let first = self.knots[0].clone();
                JointTrajectory::new(&[first, k]).ok()
            }
            _ => JointTrajectory::new(&self.knots).ok(),
        };
    }
}

/// A knot at rest: zero speed and acceleration, exactly (a waypoint of a rest-to-rest motion,
/// the end of a motion or of a brake).
fn is_rest(k: &Knot) -> bool {
    k.q_dot.iter().chain(&k.q_ddot).all(|v| *v == 0.0)
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Point3, Translation3};

    use super::brake::{BRAKE_KNOT_S, MAX_BRAKE_PIECES, MIN_BRAKE_KNOT_S};
    use super::horizon::speed_bound;
    use super::*;
    use crate::plan::{CollisionChecker, PlannerConfig, RrtConfig, Scene};
    use crate::robot::{Kinematics, UrModel};

    const START: [f64; 6] = [-1.2, -1.6, 1.4, -1.4, -1.5, 0.0];
    const GOAL: [f64; 6] = [1.2, -1.6, 1.4, -1.4, -1.5, 0.0];

    fn planner(scene: Scene, max_samples: usize) -> Planner {
        let checker = CollisionChecker::new(UrModel::Ur10e.model(), scene, None);
        Planner::new(
            checker,
            PlannerConfig {
                rrt: RrtConfig { seed: 5, max_samples, time_limit_s: 5.0, ..RrtConfig::default() },
                ..PlannerConfig::default()
            },
        )
    }

    /// A block of human cells (5 cm) around `centre`, `half_m` on each side, `d_adm` 0.1 m.
    fn human_at(centre: Point3<f64>, half_m: f64) -> HumanObstacles {
        let mut cells = Vec::new();
        let n = (half_m / 0.05).round() as i32;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    cells.push(centre + nalgebra::Vector3::new(f64::from(i), f64::from(j), f64::from(k)) * 0.05);
                }
            }
        }
        HumanObstacles::from_centres(&cells, 0.05, 0.1)
    }

    fn tool_at(q: &[f64]) -> Point3<f64> {
        let model = UrModel::Ur10e.model();
        let mut k = Kinematics::new(&model);
        k.update(&model, q);
        Point3::from(k.pose(model.tip).translation.vector)
    }

    fn eval(t: &JointTrajectory, s: f64) -> [Vec<f64>; 3] {
        let (mut q, mut v, mut a) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
        t.eval(s, &mut q, &mut v, &mut a);
        [q, v, a]
    }

    use crate::plan::joint_space::max_abs_diff as max_diff;

    /// A map and a tick at the same time, as the replay engine calls them, the scaler running
    /// `s` at full speed.
    fn update(alg: &mut TrajectoryPlanner, now_s: f64, s: f64, human: HumanObstacles) -> Alg2Event {
        update_at(alg, now_s, s, 1.0, human)
    }

    fn update_at(alg: &mut TrajectoryPlanner, now_s: f64, s: f64, s_dot: f64, human: HumanObstacles) -> Alg2Event {
        match alg.on_map(now_s, s, s_dot, human) {
            Alg2Event::Clear => alg.on_tick(now_s, s),
            event => event,
        }
    }

    #[test]
    fn a_motion_that_ends_between_maps_is_noticed_at_the_tick() {
        let mut alg =
            TrajectoryPlanner::start(planner(Scene::default(), 20_000), Alg2Config::default(), &START, &GOAL).unwrap();
        let end = alg.trajectory().unwrap().end_s();
        assert_eq!(alg.on_map(0.0, 0.0, 1.0, HumanObstacles::empty()), Alg2Event::Clear);
        assert_eq!(alg.on_tick(end - 0.01, end - 0.01), Alg2Event::Clear);
        assert_eq!(alg.on_tick(end, end), Alg2Event::Finished, "no map needed to finish");
        assert_eq!(alg.outcome(), Some(MotionOutcome::Reached));
    }

    #[test]
    fn a_sample_budget_gives_the_same_replan_whatever_the_clock() {
        let run = |budget| {
            let config = Alg2Config { replan_budget: budget, ..Alg2Config::default() };
            let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
            let mid = eval(alg.trajectory().unwrap(), 1.0)[0].clone();
            let e = alg.on_map(0.0, 0.2, 1.0, human_at(tool_at(&mid), 0.15));
            assert!(matches!(e, Alg2Event::Replanned { .. }), "{e:?}");
            alg.trajectory().unwrap().end_s()
        };
        assert_eq!(run(Budget::Samples(5_000)), run(Budget::Samples(5_000)));
    }

    #[test]
    fn a_refused_replan_keeps_its_cause() {
        let mut alg =
            TrajectoryPlanner::start(planner(Scene::default(), 20_000), Alg2Config::default(), &START, &GOAL).unwrap();
        let mut outside = GOAL;
        outside[0] = 9.0;
        alg.goal = outside.to_vec();
        let mid = eval(alg.trajectory().unwrap(), 1.0)[0].clone();
        let e = alg.on_map(0.0, 0.2, 1.0, human_at(tool_at(&mid), 0.15));
        let Alg2Event::TmpFail { why: Blocked::Refused(message), .. } = e else { panic!("{e:?}") };
        assert!(
            message.starts_with("the goal configuration: joint ") && message.contains(": 9 is outside"),
            "{message}"
        );
    }

    /// A brake however long (the largest `plan.step_s` a cell allows, and far beyond it) is
    /// stored in a bounded number of knots; a replan with the largest step still runs.
    #[test]
    fn a_brake_of_any_length_has_a_bounded_number_of_knots() {
        let config = Alg2Config { step_s: 1.0, horizon_steps: 10_000, ..Alg2Config::default() };
        let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
        let old = alg.trajectory().unwrap().clone();
        let [q, q_dot, q_ddot] = eval(&old, 0.5);
        let from = Knot { t_s: 0.5, q, q_dot, q_ddot };
        for delta in [0.25, 1e4, 1e308, f64::INFINITY, f64::NAN] {
            for spacing_s in [BRAKE_KNOT_S, MIN_BRAKE_KNOT_S] {
                let knots = alg.brake_knots(&old, &from, delta, spacing_s);
                assert!((3..=MAX_BRAKE_PIECES + 1).contains(&knots.len()), "{delta}: {}", knots.len());
            }
        }
        let mid = eval(&old, 1.0)[0].clone();
        let e = alg.on_map(0.0, 0.9, 1.0, human_at(tool_at(&mid), 0.15));
        assert!(matches!(e, Alg2Event::Replanned { .. } | Alg2Event::TmpFail { .. }), "{e:?}");
    }

    #[test]
    fn a_human_on_the_path_is_avoided_and_the_merge_is_c2() {
        a_human_on_the_path_is_avoided_with(Timing::RestToRest);
    }

    #[test]
    fn a_human_on_a_blended_path_is_avoided_and_the_merge_is_c2() {
        a_human_on_the_path_is_avoided_with(Timing::Blended);
    }

    fn a_human_on_the_path_is_avoided_with(timing: Timing) {
        let config = Alg2Config { timing, ..Alg2Config::default() };
        let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
        assert_eq!(alg.phase(), Phase::Executing, "admissible on the static map");
        let old = alg.trajectory().unwrap().clone();
        // The robot is moving when the human steps onto the middle of its path, 1 s ahead, early
        // enough for it to stop at `q_free` within its limits at full speed.
        let s_now = 0.1;
        let mid = eval(&old, old.end_s() / 2.0)[0].clone();
        assert!(matches!(update(&mut alg, 0.0, s_now, HumanObstacles::empty()), Alg2Event::Clear));
        let event = update(&mut alg, 0.5, s_now, human_at(tool_at(&mid), 0.15));
        let Alg2Event::Replanned { s_free, .. } = event else { panic!("{event:?}") };
        assert!(s_free > s_now, "{s_free}");
        let new = alg.trajectory().unwrap().clone();
        // Unchanged up to now, and continuous in position, velocity and acceleration after.
        for i in 0..=40 {
            let s = s_now * f64::from(i) / 40.0;
            let (o, n) = (eval(&old, s), eval(&new, s));
            for k in 0..3 {
                assert!(max_diff(&o[k], &n[k]) < 1e-9, "derivative {k} differs at s = {s}");
            }
        }
        let jump = alg.stats().junction_jump;
        assert!(jump.iter().all(|j| *j < 1e-9), "{jump:?}");
        let h = 1e-7;
        let mut s = s_now;
        while s < new.end_s() {
            let (l, r) = (eval(&new, s - h), eval(&new, s + h));
            assert!(
                max_diff(&l[0], &r[0]) < 1e-5 && max_diff(&l[1], &r[1]) < 1e-4 && max_diff(&l[2], &r[2]) < 1e-2,
                "a jump at s = {s}"
            );
            s += 1e-3;
        }
        // The new trajectory keeps d_adm from the human wherever it goes, and ends at the goal.
        let end = eval(&new, new.end_s())[0].clone();
        assert!(max_diff(&end, &GOAL) < 1e-12);
        let checker = &mut alg.planner_mut().checker;
        let mut s = s_now;
        while s <= new.end_s() {
            assert!(checker.is_free(&eval(&new, s)[0], true), "collides with the human at s = {s}");
            s += 0.005;
        }
        // Run it out: the goal is reached.
        assert!(matches!(update(&mut alg, 1.0, new.end_s(), human_at(tool_at(&mid), 0.15)), Alg2Event::Finished));
        assert_eq!(alg.outcome(), Some(MotionOutcome::Reached));
        assert_eq!(alg.stats().uncertified_brakes, 0);
    }

    #[test]
    fn a_human_at_the_goal_is_a_tmp_fail_until_they_leave() {
        let config = Alg2Config { retry_after_s: 1.0, ..Alg2Config::default() };
        let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
        let at_goal = human_at(tool_at(&GOAL), 0.1);
        let end = alg.trajectory().unwrap().end_s();
        // Close enough to the end that the horizon reaches the goal.
        let s_now = end - 0.5;
        let event = update(&mut alg, 10.0, s_now, at_goal.clone());
        assert!(matches!(event, Alg2Event::TmpFail { why: Blocked::Goal, .. }), "{event:?}");
        assert!(matches!(alg.phase(), Phase::TmpFail { since_s } if since_s == 10.0));
        assert_eq!(alg.outcome(), None, "a temporary failure does not end the task");
        // The trajectory now stops short of the goal, at rest.
        let t = alg.trajectory().unwrap().clone();
        let [q, v, a] = eval(&t, t.end_s());
        assert!(max_diff(&q, &GOAL) > 0.01 && v.iter().chain(&a).all(|x| x.abs() < 1e-12));
        // Before T nothing is tried; after T with the human still there, the retry fails.
        assert!(matches!(update(&mut alg, 10.5, t.end_s(), at_goal.clone()), Alg2Event::Clear));
        assert!(matches!(update(&mut alg, 11.0, t.end_s(), at_goal), Alg2Event::Retried { solved: false, .. }));
        // The human leaves: the next retry after T plans on to the goal.
        assert!(matches!(update(&mut alg, 11.5, t.end_s(), HumanObstacles::empty()), Alg2Event::Clear));
        assert!(matches!(
            update(&mut alg, 12.0, t.end_s(), HumanObstacles::empty()),
            Alg2Event::Retried { solved: true, .. }
        ));
        assert_eq!(alg.phase(), Phase::Executing);
        let t2 = alg.trajectory().unwrap().clone();
        assert!(max_diff(&eval(&t2, t2.end_s())[0], &GOAL) < 1e-12);
        assert!(max_diff(&eval(&t2, s_now)[0], &eval(&t, s_now)[0]) < 1e-12, "the past is kept");
        assert!(matches!(update(&mut alg, 13.0, t2.end_s(), HumanObstacles::empty()), Alg2Event::Finished));
        assert_eq!(alg.stats().tmp_fails, 1);
        assert_eq!(alg.stats().retries, 2);
    }

    #[test]
    fn a_goal_walled_off_on_the_static_map_fails_the_task() {
        // A wall in the plane y = 0 from the floor (z = -0.1 m) up, with one window around
        // the shoulder (|x| < 0.4 m, z < 0.4 m). Every point of that window is nearer to the
        // shoulder joint than the elbow ever is, so the elbow cannot pass from one side to the
        // other: the arm, up and over on the +y side, cannot reach the same pose on -y.
        let mut scene = Scene::default();
        scene.push_box("floor", [6.0, 6.0, 2.0], &Isometry3::translation(0.0, 0.0, -1.1));
        scene.push_box("wall-high", [6.0, 0.02, 6.0], &Isometry3::translation(0.0, 0.0, 3.4));
        for x in [1.65, -1.65] {
            scene.push_box(format!("wall{x}"), [2.5, 0.02, 0.5], &Isometry3::translation(x, 0.0, 0.15));
        }
        let start = [std::f64::consts::FRAC_PI_2, -0.6, 1.4, -1.4, -1.5, 0.0];
        let goal = [-std::f64::consts::FRAC_PI_2, -0.6, 1.4, -1.4, -1.5, 0.0];
        let alg = TrajectoryPlanner::start(planner(scene.clone(), 300), Alg2Config::default(), &start, &goal).unwrap();
        assert_eq!(alg.phase(), Phase::Failed);
        assert_eq!(alg.outcome(), Some(MotionOutcome::Unreachable), "End_R = false, Fail = true");
        assert!(alg.trajectory().is_none());
        // A goal inside an obstacle is not a planning failure but an error that names it.
        let mut blocked = scene;
        blocked.push_box(
            "crate",
            [0.6, 0.6, 0.6],
            &Isometry3::from_parts(Translation3::from(tool_at(&goal).coords), Default::default()),
        );
        let e = TrajectoryPlanner::start(planner(blocked, 300), Alg2Config::default(), &start, &goal).unwrap_err();
        assert!(
            e.to_string().contains("goal configuration is in collision") && e.to_string().contains("\"crate\""),
            "{e}"
        );
    }

    #[test]
    fn the_scaler_does_not_notice_a_replan() {
        the_scaler_does_not_notice_a_replan_with(Timing::RestToRest, 132);
    }

    /// The blended motion is at speed sooner: seen at the fifth map, the human halfway leaves
    /// 0.2 s to stop, and the brake would exceed the acceleration limits (a late brake, past
    /// `q_free`), so the human appears at the second map.
    #[test]
    fn the_scaler_does_not_notice_a_blended_replan() {
        the_scaler_does_not_notice_a_replan_with(Timing::Blended, 33);
    }

    /// The human appears halfway along the motion at tick `appears` (a map every 33 ticks).
    fn the_scaler_does_not_notice_a_replan_with(timing: Timing, appears: usize) {
        use crate::robot::{SimConfig, SimulatedArm};
        use crate::scale::{Eq17Solver, PathVelocity, SafetyInput, Scaler, ScalerConfig};
        let model = UrModel::Ur10e.model();
        let config = Alg2Config { timing, ..Alg2Config::default() };
        let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
        let old = alg.trajectory().unwrap().clone();
        let human = human_at(tool_at(&eval(&old, old.end_s() / 2.0)[0]), 0.15);
        let mut scaler = Scaler::new(&model, PathVelocity::new(old), ScalerConfig::default(), Eq17Solver::Fast);
        let mut arm = SimulatedArm::new(&model, &START, SimConfig::default());
        let free = SafetyInput { v_max_mps: f64::INFINITY, n_rh: nalgebra::Vector3::zeros(), stop: false };
        let (mut events, mut prev_cmd) = (Vec::new(), START.map(|_| 0.0).to_vec());
        let mut worst_step: f64 = 0.0;
        for tick in 0..5000 {
            // A map every 33 ticks (15 Hz).
            if tick % 33 == 0 && tick >= appears {
                let event = update_at(&mut alg, tick as f64 * 0.002, scaler.s(), scaler.s_dot(), human.clone());
                if matches!(event, Alg2Event::Replanned { .. }) {
                    scaler.replace_path(PathVelocity::new(alg.trajectory().unwrap().clone()));
                }
                if event != Alg2Event::Clear {
                    events.push((tick, event));
                }
            }
            let r = scaler.tick(&free, arm.q(), arm.q_dot());
            let why = || format!("tick {tick}: {events:?}, {:?}", alg.stats());
            assert_eq!(r.alpha, 1.0, "the scaler had to slow down: {}", why());
            assert!(!r.accel_relaxed, "{}", why());
            let cmd = scaler.q_dot_cmd().to_vec();
            worst_step = worst_step.max(max_diff(&cmd, &prev_cmd));
            prev_cmd = cmd;
            arm.step(scaler.q_dot_cmd());
            if r.done {
                break;
            }
        }
        assert!(events.iter().any(|(_, e)| matches!(e, Alg2Event::Replanned { .. })), "{events:?}");
        assert_eq!((alg.stats().late_brakes, alg.stats().uncertified_brakes), (0, 0), "{events:?}");
        // The commanded speed never changes by more than the acceleration limit allows in a tick.
        assert!(worst_step <= 5.0 * 0.002 * (1.0 + 1e-6), "{worst_step}");
        assert!(max_diff(arm.q(), &GOAL) < 1e-3, "{:?}", arm.q());
    }

    /// The control-point bound of `|q_dot|` holds over random steps of a blended trajectory
    /// and of a rest-to-rest one (sampled 200 times a step), and is not loose: within 2 % of
    /// the sampled peak on steps of 50 ms.
    #[test]
    fn the_speed_bound_of_a_step_holds_and_is_tight() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for timing in [Timing::RestToRest, Timing::Blended] {
            let config = Alg2Config { timing, ..Alg2Config::default() };
            let alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
            let traj = alg.trajectory().unwrap();
            let (mut bound, mut v) = (vec![0.0; 6], vec![0.0; 6]);
            for _ in 0..200 {
                let t0 = rng.random_range(0.0..traj.end_s() - 0.05);
                let t1 = t0 + 0.05;
                speed_bound(traj, &alg.knots, t0, t1, &mut bound);
                let mut peak = [0.0f64; 6];
                for i in 0..=200 {
                    traj.eval(t0 + (t1 - t0) * f64::from(i) / 200.0, &mut [], &mut v, &mut []);
                    for (p, x) in peak.iter_mut().zip(&v) {
                        *p = p.max(x.abs());
                    }
                }
                for j in 0..6 {
                    assert!(bound[j] >= peak[j], "{timing:?}: joint {j} at {t0} s: {} < {}", bound[j], peak[j]);
                    assert!(bound[j] <= peak[j] * 1.02 + 1e-6, "{timing:?}: joint {j} at {t0} s: {} loose", bound[j]);
                }
            }
        }
    }

    /// Blended timing makes the motion shorter than rest-to-rest along the same plan, and a
    /// replan around the human keeps it blended (the merged motion is still shorter).
    #[test]
    fn blended_motions_are_shorter_before_and_after_a_replan() {
        let run = |timing| {
            let config = Alg2Config { timing, replan_budget: Budget::Samples(5_000), ..Alg2Config::default() };
            let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
            let first = alg.trajectory().unwrap().end_s();
            let mid = eval(alg.trajectory().unwrap(), first / 2.0)[0].clone();
            // Early enough for the arm to stop at `q_free` within its limits at full speed.
            let e = alg.on_map(0.0, 0.1, 1.0, human_at(tool_at(&mid), 0.15));
            assert!(matches!(e, Alg2Event::Replanned { late_brake: false, .. }), "{timing:?}: {e:?}");
            (first, alg.trajectory().unwrap().end_s())
        };
        let (rest, blended) = (run(Timing::RestToRest), run(Timing::Blended));
        assert!(blended.0 < rest.0, "first plan: {blended:?} vs {rest:?}");
        assert!(blended.1 < rest.1, "after the replan: {blended:?} vs {rest:?}");
    }

    /// A human found 0.2 s ahead of a blended motion at full speed: stopping at `q_free` asks
    /// for more than the arm's acceleration (the paper's brake). The brake stops later, on
    /// the old trajectory's path, within the limits; there the arm is within `d_adm` of the
    /// human, so the replan is a tmpFail of a blocked start. At half the rate, the arm brakes
    /// with a quarter of the acceleration, and the same collision stops it at `q_free`.
    #[test]
    fn a_brake_the_arm_cannot_follow_stops_later_within_its_limits() {
        let run = |s_dot| {
            let config =
                Alg2Config { timing: Timing::Blended, replan_budget: Budget::Samples(5_000), ..Alg2Config::default() };
            let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
            let old = alg.trajectory().unwrap().clone();
            let mid = eval(&old, old.end_s() / 2.0)[0].clone();
            let e = alg.on_map(0.0, 0.3, s_dot, human_at(tool_at(&mid), 0.15));
            (old, alg, e)
        };
        let (_, slow, e) = run(0.5);
        assert!(matches!(e, Alg2Event::Replanned { late_brake: false, .. }), "{e:?}");
        assert_eq!(slow.stats().late_brakes, 0);
        let (old, alg, e) = run(1.0);
        let Alg2Event::TmpFail { s_free, late_brake: true, why: Blocked::Start, .. } = e else { panic!("{e:?}") };
        assert_eq!(alg.stats().late_brakes, 1);
        let new = alg.trajectory().unwrap();
        let mut s = 0.3;
        while s <= new.end_s() {
            let a = &eval(new, s)[2];
            assert!(a.iter().all(|x| x.abs() <= 5.0 * 1.05), "{a:?} at s = {s}");
            s += 1e-4;
        }
        // At rest past q_free, on the old trajectory.
        let [stop, v, acc] = eval(new, new.end_s());
        assert!(v.iter().chain(&acc).all(|x| x.abs() < 1e-9), "{v:?} {acc:?}");
        let sigma = (0..=20_000)
            .map(|i| s_free + (old.end_s() - s_free) * f64::from(i) / 20_000.0)
            .min_by(|a, b| max_diff(&eval(&old, *a)[0], &stop).total_cmp(&max_diff(&eval(&old, *b)[0], &stop)))
            .unwrap();
        assert!(sigma > s_free && max_diff(&eval(&old, sigma)[0], &stop) < 1e-3, "{sigma} vs {s_free}");
    }

    #[test]
    fn seeded_runs_are_reproducible() {
        let run = |timing| {
            let config = Alg2Config { timing, ..Alg2Config::default() };
            let mut alg = TrajectoryPlanner::start(planner(Scene::default(), 20_000), config, &START, &GOAL).unwrap();
            let mid = eval(alg.trajectory().unwrap(), 1.0)[0].clone();
            update(&mut alg, 0.0, 0.2, human_at(tool_at(&mid), 0.15));
            let t = alg.trajectory().unwrap().clone();
            (0..200).map(|i| eval(&t, t.end_s() * f64::from(i) / 199.0)[0].clone()).collect::<Vec<_>>()
        };
        for timing in [Timing::RestToRest, Timing::Blended] {
            assert_eq!(run(timing), run(timing), "{timing:?}");
        }
    }
}
