//! Alg. 2 of the paper, the trajectory planner of the flexible execution layer.
//!
//! 1. `plan(q_i, q_f, static)`: a trajectory on the static scene only. None found means the
//!    goal is unreachable whatever the human does: `Admissible = false`, the task fails
//!    (`End_R = false`, `Fail = true`).
//! 2. At each map update, `checkTraj(q_c, h_P)`: the trajectory from the current nominal time
//!    `s` to `s + h_P * step_s` is checked against the dynamic scene (static + human with
//!    `d_adm`), along the path itself, with the planner's certified edge checks.
//! 3. On a collision in step `k`, `q_free` is the trajectory at the end of step `k - 1`, and
//!    `replan(q_des, q_free, q_f)` merges: the trajectory is braked along its own path so that it
//!    comes to rest exactly at `q_free`, and the new piece, planned from `q_free` on the
//!    dynamic scene, starts there at rest. Position, velocity and acceleration stay continuous
//!    (see [`brake`](TrajectoryPlanner) below) and the merged trajectory only ever runs on
//!    checked segments.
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
//! zero at `q_free`. The brake is stored as knots every `BRAKE_KNOT_S` with the exact values:
//! the old trajectory is on one straight segment there, so the quintic pieces between the
//! knots are on it too.

use std::time::Instant;

use super::joint_space::max_abs_diff;
use super::timing::rest_knots;
use super::{Budget, HumanObstacles, PlanError, Planner};
use crate::scale::{JointTrajectory, Knot};

/// Spacing of the knots that store a brake, nominal s.
const BRAKE_KNOT_S: f64 = 0.01;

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
}

impl Default for Alg2Config {
    fn default() -> Self {
        Self { horizon_steps: 20, step_s: 0.05, retry_after_s: 1.0, replan_budget: Budget::Seconds(0.05) }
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
    /// A collision in the horizon; the trajectory was replanned from `q_free` at `s_free`.
    Replanned {
        s_free: f64,
        planning_us: f64,
    },
    /// A collision in the horizon and no way around it: tmpFail.
    TmpFail {
        s_free: f64,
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
    /// Brakes that had to exceed the joint acceleration limits to stop at `q_free` (the
    /// collision was too close for the limits; the scaler's own limits still apply).
    pub hard_brakes: usize,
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
            me.knots = rest_knots(me.planner.checker.model(), &path, 0.0);
            me.phase = Phase::Executing;
            me.rebuild();
        }
        Ok(me)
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
    /// them; a collision there brakes and replans.
    pub fn on_map(&mut self, now_s: f64, s: f64, human: HumanObstacles) -> Alg2Event {
        self.planner.checker.set_human(human);
        match self.phase {
            Phase::Executing if self.trajectory.as_ref().is_some_and(|t| s < t.end_s()) => {
                match self.first_blocked_step(s) {
                    None => Alg2Event::Clear,
                    Some(s_free) => self.replan(now_s, s, s_free),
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
        let end = traj.end_s();
        let dof = traj.dof();
        let mut prev = vec![0.0; dof];
        traj.eval(s, &mut prev, &mut [], &mut []);
        let mut prev_s = s;
        for k in 1..=self.config.horizon_steps {
            let next_s = (s + k as f64 * self.config.step_s).min(end);
            if next_s <= prev_s {
                break;
            }
            // The path between the two samples: through every knot in between.
            let mut chain = vec![prev.clone()];
            chain.extend(self.knots.iter().filter(|kn| kn.t_s > prev_s && kn.t_s < next_s).map(|kn| kn.q.clone()));
            let mut q = vec![0.0; dof];
            traj.eval(next_s, &mut q, &mut [], &mut []);
            chain.push(q.clone());
            let blocked =
                chain.windows(2).any(|w| !self.planner.edges.is_free(&mut self.planner.checker, &w[0], &w[1], true));
            if blocked {
                return Some(prev_s);
            }
            prev = q;
            prev_s = next_s;
        }
        None
    }

    /// Lines 8-12: brake to rest at `q_free`, plan from there on the dynamic scene, merge.
    fn replan(&mut self, now_s: f64, s: f64, s_free: f64) -> Alg2Event {
        let t_stop = self.brake(s, s_free);
        let q_free = self.knots.last().map(|k| k.q.clone()).unwrap_or_default();
        let began = Instant::now();
        let result = self.extend_from_end(t_stop, &q_free);
        let planning_us = began.elapsed().as_secs_f64() * 1e6;
        match result {
            Ok(()) => Alg2Event::Replanned { s_free, planning_us },
            Err(why) => {
                self.stats.tmp_fails += 1;
                self.phase = Phase::TmpFail { since_s: now_s };
                Alg2Event::TmpFail { s_free, planning_us, why }
            }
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
        let more = rest_knots(self.planner.checker.model(), &path, t_s);
        self.knots.extend(more.into_iter().skip(1));
        self.rebuild();
        Ok(())
    }

    /// Replaces the trajectory after `s` by a brake along it to rest at `q_old(s_free)`; returns
    /// the time at which it is at rest. See the module docs.
    fn brake(&mut self, s: f64, s_free: f64) -> f64 {
        let Some(old) = self.trajectory.take() else { return s };
        let dof = old.dof();
        let is_rest = |k: &Knot| k.q_dot.iter().chain(&k.q_ddot).all(|v| *v == 0.0);
        let rest_before = self
            .knots
            .iter()
            .filter(|k| k.t_s >= s && k.t_s <= s_free && is_rest(k))
            .map(|k| k.t_s)
            .fold(f64::NEG_INFINITY, f64::max);
        let s_a = rest_before.max(s);
        let (mut q, mut v, mut a) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
        old.eval(s_a, &mut q, &mut v, &mut a);
        let before = [q.clone(), v.clone(), a.clone()];
        let moving = v.iter().chain(&a).any(|x| x.abs() > 1e-9);
        let mut delta = s_free - s_a;
        if moving && delta < 1e-6 {
            // The collision is in the very next step: stop as soon as the brake allows.
            delta = self.config.step_s / 4.0;
        }
        self.knots.retain(|k| k.t_s < s_a);
        self.knots.push(Knot { t_s: s_a, q, q_dot: v, q_ddot: a });
        if delta > 1e-9 {
            let pieces = ((2.0 * delta / BRAKE_KNOT_S).ceil() as usize).max(2);
            let (mut qo, mut vo, mut ao) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
            let mut hard = false;
            for i in 1..=pieces {
                let tau = i as f64 / pieces as f64;
                let sigma = s_a + delta * (2.0 * tau - 2.0 * tau.powi(3) + tau.powi(4));
                let sd = (1.0 - tau).powi(2) * (1.0 + 2.0 * tau);
                let sdd = (12.0 * tau * tau - 12.0 * tau) / (4.0 * delta);
                old.eval(sigma, &mut qo, &mut vo, &mut ao);
                let last = i == pieces;
                let knot = Knot {
                    t_s: s_a + 2.0 * delta * tau,
                    q: qo.clone(),
                    q_dot: if last { vec![0.0; dof] } else { vo.iter().map(|x| x * sd).collect() },
                    q_ddot: if last {
                        vec![0.0; dof]
                    } else {
                        ao.iter().zip(&vo).map(|(a, v)| a * sd * sd + v * sdd).collect()
                    },
                };
                hard |= knot
                    .q_ddot
                    .iter()
                    .zip(&self.planner.checker.model().joints)
                    .any(|(x, j)| x.abs() > j.limits.acceleration * (1.0 + 1e-9));
                self.knots.push(knot);
            }
            self.stats.hard_brakes += usize::from(hard);
        } else if let Some(k) = self.knots.last_mut() {
            // Already at rest at q_free.
            k.q_dot.iter_mut().chain(k.q_ddot.iter_mut()).for_each(|x| *x = 0.0);
        }
        self.rebuild();
        if let Some(new) = &self.trajectory {
            let (mut q, mut v, mut a) = (vec![0.0; dof], vec![0.0; dof], vec![0.0; dof]);
            new.eval(s_a, &mut q, &mut v, &mut a);
            for (slot, (x, y)) in self.stats.junction_jump.iter_mut().zip([&q, &v, &a].into_iter().zip(&before)) {
                *slot = slot.max(max_abs_diff(x, y));
            }
        }
        self.knots.last().map_or(s, |k| k.t_s)
    }

    fn rebuild(&mut self) {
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

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Point3, Translation3};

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

    /// A map and a tick at the same time, as the replay engine calls them.
    fn update(alg: &mut TrajectoryPlanner, now_s: f64, s: f64, human: HumanObstacles) -> Alg2Event {
        match alg.on_map(now_s, s, human) {
            Alg2Event::Clear => alg.on_tick(now_s, s),
            event => event,
        }
    }

    #[test]
    fn a_motion_that_ends_between_maps_is_noticed_at_the_tick() {
        let mut alg =
            TrajectoryPlanner::start(planner(Scene::default(), 20_000), Alg2Config::default(), &START, &GOAL).unwrap();
        let end = alg.trajectory().unwrap().end_s();
        assert_eq!(alg.on_map(0.0, 0.0, HumanObstacles::empty()), Alg2Event::Clear);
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
            let e = alg.on_map(0.0, 0.2, human_at(tool_at(&mid), 0.15));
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
        let e = alg.on_map(0.0, 0.2, human_at(tool_at(&mid), 0.15));
        let Alg2Event::TmpFail { why: Blocked::Refused(message), .. } = e else { panic!("{e:?}") };
        assert!(
            message.starts_with("the goal configuration: joint ") && message.contains(": 9 is outside"),
            "{message}"
        );
    }

    #[test]
    fn a_human_on_the_path_is_avoided_and_the_merge_is_c2() {
        let mut alg =
            TrajectoryPlanner::start(planner(Scene::default(), 20_000), Alg2Config::default(), &START, &GOAL).unwrap();
        assert_eq!(alg.phase(), Phase::Executing, "admissible on the static map");
        let old = alg.trajectory().unwrap().clone();
        // The robot is moving when the human steps onto the middle of its path, 1 s ahead.
        let s_now = 0.4;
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
        // Two walls along +x and -x through the base axis, floor to ceiling, leave only a
        // cylinder of 0.12 m around the axis, which the wrist's offset cannot pass.
        let mut scene = Scene::default();
        for x in [1.31, -1.31] {
            scene.push_box(
                format!("wall{x}"),
                [2.38, 0.02, 6.0],
                &Isometry3::from_parts(Translation3::new(x, 0.0, 0.5), Default::default()),
            );
        }
        let start = [std::f64::consts::FRAC_PI_2, -1.6, 1.4, -1.4, -1.5, 0.0];
        let goal = [-std::f64::consts::FRAC_PI_2, -1.6, 1.4, -1.4, -1.5, 0.0];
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
        use crate::robot::{SimConfig, SimulatedArm};
        use crate::scale::{Eq17Solver, PathVelocity, SafetyInput, Scaler, ScalerConfig};
        let model = UrModel::Ur10e.model();
        let mut alg =
            TrajectoryPlanner::start(planner(Scene::default(), 20_000), Alg2Config::default(), &START, &GOAL).unwrap();
        let old = alg.trajectory().unwrap().clone();
        let human = human_at(tool_at(&eval(&old, old.end_s() / 2.0)[0]), 0.15);
        let mut scaler = Scaler::new(&model, PathVelocity::new(old), ScalerConfig::default(), Eq17Solver::Fast);
        let mut arm = SimulatedArm::new(&model, &START, SimConfig::default());
        let free = SafetyInput { v_max_mps: f64::INFINITY, n_rh: nalgebra::Vector3::zeros(), stop: false };
        let (mut replanned, mut prev_cmd) = (false, START.map(|_| 0.0).to_vec());
        let mut worst_step: f64 = 0.0;
        for tick in 0..5000 {
            // A map every 33 ticks (15 Hz); the human appears at the fifth.
            if tick % 33 == 0
                && tick >= 132
                && matches!(
                    update(&mut alg, tick as f64 * 0.002, scaler.s(), human.clone()),
                    Alg2Event::Replanned { .. }
                )
            {
                scaler.replace_path(PathVelocity::new(alg.trajectory().unwrap().clone()));
                replanned = true;
            }
            let r = scaler.tick(&free, arm.q(), arm.q_dot());
            assert_eq!(r.alpha, 1.0, "tick {tick}: the scaler had to slow down");
            assert!(!r.accel_relaxed, "tick {tick}");
            let cmd = scaler.q_dot_cmd().to_vec();
            worst_step = worst_step.max(max_diff(&cmd, &prev_cmd));
            prev_cmd = cmd;
            arm.step(scaler.q_dot_cmd());
            if r.done {
                break;
            }
        }
        assert!(replanned);
        assert_eq!(alg.stats().hard_brakes, 0);
        // The commanded speed never changes by more than the acceleration limit allows in a tick.
        assert!(worst_step <= 5.0 * 0.002 * (1.0 + 1e-6), "{worst_step}");
        assert!(max_diff(arm.q(), &GOAL) < 1e-3, "{:?}", arm.q());
    }

    #[test]
    fn seeded_runs_are_reproducible() {
        let run = || {
            let mut alg =
                TrajectoryPlanner::start(planner(Scene::default(), 20_000), Alg2Config::default(), &START, &GOAL)
                    .unwrap();
            let mid = eval(alg.trajectory().unwrap(), 1.0)[0].clone();
            update(&mut alg, 0.0, 0.2, human_at(tool_at(&mid), 0.15));
            let t = alg.trajectory().unwrap().clone();
            (0..200).map(|i| eval(&t, t.end_s() * f64::from(i) / 199.0)[0].clone()).collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }
}
