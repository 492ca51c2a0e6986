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
//! Event-driven: the caller passes the time, the scaler's nominal time `s` and the latest
//! human obstacles; nothing here reads a clock except to measure how long planning took.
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

use super::timing::rest_knots;
use super::{HumanObstacles, PlanError, Planner};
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
    /// Time limit of a replan (and of a retry), s.
    pub replan_time_limit_s: f64,
}

impl Default for Alg2Config {
    fn default() -> Self {
        Self { horizon_steps: 20, step_s: 0.05, retry_after_s: 1.0, replan_time_limit_s: 0.05 }
    }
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
    Replanned { s_free: f64, planning_us: f64 },
    /// A collision in the horizon and no way around it: tmpFail.
    TmpFail { s_free: f64, planning_us: f64 },
    /// The full plan after `T` in tmpFail, and whether it found a way.
    Retried { solved: bool, planning_us: f64 },
    Finished,
}

/// Counters over a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Alg2Stats {
    /// Wall time of each replan (collision found, plan from `q_free`), us, successful or not.
    pub replan_us: Vec<f64>,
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
    /// Bumped whenever the trajectory changes, so a consumer knows to take the new one.
    version: u64,
}

impl TrajectoryPlanner {
    /// Line 2: plans on the static scene. A start or goal outside the limits or in collision
    /// with the static scene is an error; no path is `Phase::Failed`.
    pub fn start(mut planner: Planner, config: Alg2Config, q_i: &[f64], q_f: &[f64]) -> Result<Self, PlanError> {
        let planned = planner.plan(q_i, q_f, false)?;
        let mut me = Self { planner, config, goal: q_f.to_vec(), knots: Vec::new(), trajectory: None, phase: Phase::Failed, stats: Alg2Stats::default(), version: 0 };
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

    /// `(End_R, Fail)` once the motion is over, `None` while it runs.
    pub fn outcome(&self) -> Option<(bool, bool)> {
        match self.phase {
            Phase::Done => Some((true, false)),
            Phase::Failed => Some((false, true)),
            _ => None,
        }
    }

    /// The current `q_des(s)`, `None` when the task failed before it started.
    pub fn trajectory(&self) -> Option<&JointTrajectory> {
        self.trajectory.as_ref()
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    pub fn stats(&self) -> &Alg2Stats {
        &self.stats
    }

    pub fn planner_mut(&mut self) -> &mut Planner {
        &mut self.planner
    }

    /// One pass of the loop of Alg. 2 (lines 6-19) at time `now_s`, with the scaler at nominal
    /// time `s` and the latest map's human obstacles.
    pub fn update(&mut self, now_s: f64, s: f64, human: HumanObstacles) -> Alg2Event {
        self.planner.checker.set_human(human);
        let Some(end_s) = self.trajectory.as_ref().map(JointTrajectory::end_s) else { return Alg2Event::Clear };
        match self.phase {
            Phase::Done | Phase::Failed => Alg2Event::Clear,
            Phase::TmpFail { since_s } => {
                if now_s - since_s < self.config.retry_after_s {
                    return Alg2Event::Clear;
                }
                self.retry(now_s)
            }
            Phase::Executing if s >= end_s => {
                self.phase = Phase::Done;
                Alg2Event::Finished
            }
            Phase::Executing => match self.first_blocked_step(s) {
                None => Alg2Event::Clear,
                Some(s_free) => self.replan(now_s, s, s_free),
            },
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
            let blocked = chain.windows(2).any(|w| !self.planner.edges.is_free(&mut self.planner.checker, &w[0], &w[1], true));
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
        let solved = self.extend_from_end(t_stop, &q_free);
        let planning_us = began.elapsed().as_secs_f64() * 1e6;
        self.stats.replan_us.push(planning_us);
        if solved {
            Alg2Event::Replanned { s_free, planning_us }
        } else {
            self.stats.tmp_fails += 1;
            self.phase = Phase::TmpFail { since_s: now_s };
            Alg2Event::TmpFail { s_free, planning_us }
        }
    }

    /// Lines 14-17: after `T` in tmpFail, a full plan on the dynamic scene from where the
    /// trajectory ends (where the robot stands or is coming to rest).
    fn retry(&mut self, now_s: f64) -> Alg2Event {
        self.stats.retries += 1;
        let Some(last) = self.knots.last().cloned() else { return Alg2Event::Clear };
        let began = Instant::now();
        let solved = self.extend_from_end(last.t_s, &last.q);
        let planning_us = began.elapsed().as_secs_f64() * 1e6;
        self.phase = if solved { Phase::Executing } else { Phase::TmpFail { since_s: now_s } };
        Alg2Event::Retried { solved, planning_us }
    }

    /// Plans from `q` (the trajectory's last knot, at rest at `t_s`) to the goal on the dynamic
    /// scene and appends the path; whether a path was found.
    fn extend_from_end(&mut self, t_s: f64, q: &[f64]) -> bool {
        let saved = self.planner.config.rrt.time_limit_s;
        self.planner.config.rrt.time_limit_s = self.config.replan_time_limit_s;
        // The endpoint errors (the human at the goal, or `q_free` already too close) are
        // what makes a failure temporary here.
        let planned = self.planner.plan(q, &self.goal, true);
        self.planner.config.rrt.time_limit_s = saved;
        let Ok(planned) = planned else { return false };
        let Some(path) = planned.path else { return false };
        let more = rest_knots(self.planner.checker.model(), &path, t_s);
        self.knots.extend(more.into_iter().skip(1));
        self.rebuild();
        true
    }

    /// Replaces the trajectory after `s` by a brake along it to rest at `q_old(s_free)`; returns
    /// the time at which it is at rest. See the module docs.
    fn brake(&mut self, s: f64, s_free: f64) -> f64 {
        let Some(old) = self.trajectory.take() else { return s };
        let dof = old.dof();
        let is_rest = |k: &Knot| k.q_dot.iter().chain(&k.q_ddot).all(|v| *v == 0.0);
        let rest_before = self.knots.iter().filter(|k| k.t_s >= s && k.t_s <= s_free && is_rest(k)).map(|k| k.t_s).fold(f64::NEG_INFINITY, f64::max);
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
                    q_ddot: if last { vec![0.0; dof] } else { ao.iter().zip(&vo).map(|(a, v)| a * sd * sd + v * sdd).collect() },
                };
                hard |= knot.q_ddot.iter().zip(&self.planner.checker.model().joints).any(|(x, j)| x.abs() > j.limits.acceleration * (1.0 + 1e-9));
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
                let jump = x.iter().zip(y).map(|(p, r)| (p - r).abs()).fold(0.0, f64::max);
                *slot = slot.max(jump);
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
        self.version += 1;
    }
}
