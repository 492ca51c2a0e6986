//! A robot task in execution: its motions (one Alg. 2 motion per pose of the cell's
//! `robot_task`) and the dwell at each pose.

use super::cell::Cell;
use super::summary::FailReason;
use crate::plan::joint_space::max_abs_diff;
use crate::plan::{Alg2Config, Budget, MotionOutcome, Phase, Planner, TrajectoryPlanner};

/// Configurations closer than this (largest joint difference, rad) are the same pose: no motion.
const SAME_POSE_RAD: f64 = 1e-6;

/// What a robot task does: poses in order with their dwell times, or, for a task the cell does
/// not describe (a recovery task added at run time), its nominal time in place.
#[derive(Debug, Clone, PartialEq)]
pub enum Steps {
    Poses(Vec<(String, Vec<f64>, f64)>),
    InPlace { time_s: f64 },
}

impl Steps {
    /// The steps of task `id` in `cell`: its `robot_task`; else a pose named like the task
    /// (the mock-up's "home"); else `nominal_s` in place.
    pub fn of(cell: &Cell, id: &str, nominal_s: f64) -> Steps {
        if let Some(t) = cell.robot_task(id) {
            let poses = t
                .path
                .iter()
                .enumerate()
                .map(|(k, p)| (p.clone(), cell.poses[p].clone(), t.dwell_s.get(k).copied().unwrap_or(0.0)))
                .collect();
            return Steps::Poses(poses);
        }
        match cell.poses.get(id) {
            Some(q) => Steps::Poses(vec![(id.to_owned(), q.clone(), 0.0)]),
            None if id == "home" => Steps::Poses(vec![("home".into(), cell.home.clone(), 0.0)]),
            None => Steps::InPlace { time_s: nominal_s },
        }
    }
}

/// Where the task is.
#[derive(Debug)]
pub enum Stage {
    /// Moving to pose `step` with Alg. 2.
    Moving(Box<TrajectoryPlanner>),
    /// At pose `step` (or working in place) until the time.
    Dwelling {
        until_ns: i64,
    },
    Done,
    Failed(FailReason),
}

/// A robot task from its dispatch to its end.
#[derive(Debug)]
pub struct RobotRun {
    pub task: String,
    /// An injected failure this far into the task, ns.
    pub fail_at_ns: Option<i64>,
    pub steps: Steps,
    /// Index of the current pose.
    pub step: usize,
    pub stage: Stage,
}

/// What starting a step produced, for the engine's records.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionStarted {
    pub pose: String,
    pub duration_s: f64,
    pub planning_us: f64,
}

impl RobotRun {
    pub fn new(task: String, fail_at_ns: Option<i64>, steps: Steps) -> Self {
        Self { task, fail_at_ns, steps, step: 0, stage: Stage::Done }
    }

    /// Starts step `self.step` from configuration `q` at `now_ns`: a motion to its pose, or the
    /// dwell when the robot is there already. Past the last step the task is done.
    pub fn begin_step(
        &mut self,
        planner: &Planner,
        alg2: &Alg2Config,
        q: &[f64],
        now_ns: i64,
    ) -> Option<MotionStarted> {
        match &self.steps {
            Steps::InPlace { time_s } => {
                self.stage =
                    if self.step == 0 { Stage::Dwelling { until_ns: after_ns(now_ns, *time_s) } } else { Stage::Done };
                None
            }
            Steps::Poses(poses) => {
                let Some((name, goal, dwell_s)) = poses.get(self.step).cloned() else {
                    self.stage = Stage::Done;
                    return None;
                };
                if max_abs_diff(q, &goal) < SAME_POSE_RAD {
                    self.stage = Stage::Dwelling { until_ns: after_ns(now_ns, dwell_s) };
                    return None;
                }
                let began = std::time::Instant::now();
                let started = TrajectoryPlanner::start(planner.clone(), alg2.clone(), q, &goal);
                let planning_us = began.elapsed().as_secs_f64() * 1e6;
                match started {
                    Err(e) => {
                        self.stage =
                            Stage::Failed(FailReason::Refused(format!("pose {name:?}: {}", crate::error_chain(&e))));
                        None
                    }
                    Ok(alg) if alg.phase() == Phase::Failed => {
                        self.stage = Stage::Failed(FailReason::Unreachable { pose: name });
                        None
                    }
                    Ok(alg) => {
                        let duration_s = alg.trajectory().map_or(0.0, |t| t.duration_s());
                        self.stage = Stage::Moving(Box::new(alg));
                        Some(MotionStarted { pose: name, duration_s, planning_us })
                    }
                }
            }
        }
    }

    /// The motion reached its pose: dwell there.
    pub fn arrived(&mut self, now_ns: i64) {
        let dwell_s = match &self.steps {
            Steps::Poses(p) => p.get(self.step).map_or(0.0, |s| s.2),
            Steps::InPlace { .. } => 0.0,
        };
        self.stage = Stage::Dwelling { until_ns: after_ns(now_ns, dwell_s) };
    }

    /// How the current motion ended, if it did.
    pub fn motion_outcome(&self) -> Option<MotionOutcome> {
        match &self.stage {
            Stage::Moving(alg) => alg.outcome(),
            _ => None,
        }
    }
}

/// Alg. 2's settings in a replay: the cell's horizon, retry and timing, and a budget in samples.
pub fn alg2_config(cell: &Cell) -> Alg2Config {
    Alg2Config {
        horizon_steps: cell.plan.horizon_steps,
        step_s: cell.plan.step_s,
        retry_after_s: cell.plan.retry_s,
        replan_budget: Budget::Samples(cell.plan.budget),
        timing: cell.plan.timing,
    }
}

/// `now_ns` plus `time_s`, at the end of the clock when that is beyond it: a huge time
/// (refused by the cell's ranges, but this is the last word) must never wrap into the past
/// and end a task early.
fn after_ns(now_ns: i64, time_s: f64) -> i64 {
    now_ns.saturating_add((time_s * 1e9).round() as i64)
}

#[cfg(test)]
mod tests {
    use super::after_ns;

    /// Before, `now + 1e12 s` on a clock already running wrapped into the past in a release
    /// build (and a dwell of 1e12 s finished its task early).
    #[test]
    fn huge_dwells_end_at_the_end_of_the_clock() {
        assert_eq!(after_ns(2_000_000_000, 1.5), 3_500_000_000);
        assert_eq!(after_ns(i64::MAX - 10, 1e12), i64::MAX);
        assert_eq!(after_ns(1, 1e300), i64::MAX);
        assert_eq!(after_ns(7, f64::NAN), 7);
    }
}
