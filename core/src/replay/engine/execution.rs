//! Stages 3 and 5 of a tick, the execution layer: Alg. 2 on the maps the planner sees now,
//! then its tick, the dwells and the end of the robot's task; and how a step of a robot task
//! starts (a motion handed to the scaler, or a dwell).

use super::{Engine, Now, Records, secs};
use crate::plan::{Alg2Event, MotionOutcome};
use crate::replay::robot_task::{RobotRun, Stage};
use crate::replay::summary::{EventKind, FailReason, Timings};
use crate::scale::{Eq17Solver, JointTrajectory, PathVelocity, Scaler, ScalerConfig};
use crate::schedule::{Actor, DispatchInput};

impl Engine<'_> {
    /// Stage 3: Alg. 2 on each map whose planner latency has passed, while a motion runs.
    pub(super) fn planner_maps(&mut self, now: Now) {
        let cell = self.inputs.cell;
        while self.planner_maps.front().is_some_and(|(due, _)| *due <= now.ns) {
            let Some((_, map)) = self.planner_maps.pop_front() else { break };
            if let Some(run) = self.robot.as_mut()
                && let Stage::Moving(alg) = &mut run.stage
            {
                let (s, s_dot) = self.scaler.as_ref().map_or((0.0, 1.0), |sc| (sc.s(), sc.s_dot()));
                let human = self.frame.human_obstacles(&map, self.side, cell.safety.d_adm_m);
                let event = alg.on_map(now.s, s, s_dot, human);
                let (out, timings) = (&mut self.out, &mut self.timings);
                handle_alg2(&event, &run.task, alg.trajectory(), self.scaler.as_mut(), out, timings, now.s);
            }
        }
    }

    /// Stage 5: Alg. 2's tick (a motion's end, the retry after `T`), the next step after a
    /// dwell, and the end or failure of the robot's task, for the scheduler's next tick.
    pub(super) fn robot_step(&mut self, now: Now) {
        let Some(mut run) = self.robot.take() else { return };
        let s = self.scaler.as_ref().map_or(0.0, Scaler::s);
        if let Stage::Moving(alg) = &mut run.stage {
            let event = alg.on_tick(now.s, s);
            let (out, timings) = (&mut self.out, &mut self.timings);
            handle_alg2(&event, &run.task, alg.trajectory(), self.scaler.as_mut(), out, timings, now.s);
            if run.motion_outcome() == Some(MotionOutcome::Reached) {
                run.arrived(now.ns);
            }
        }
        if matches!(run.stage, Stage::Dwelling { until_ns } if until_ns <= now.ns) {
            run.step += 1;
            self.start_step(&mut run, now.ns);
        }
        match &run.stage {
            Stage::Done => {
                self.out.event(now.s, EventKind::TaskEnd { task: run.task.clone(), actor: Actor::Robot });
                self.inputs_due.push(DispatchInput::Ended { actor: Actor::Robot });
            }
            Stage::Failed(reason) => {
                self.out.replans.fails += u64::from(matches!(reason, FailReason::Unreachable { .. }));
                let (task, reason) = (run.task.clone(), reason.clone());
                self.out.event(now.s, EventKind::TaskFailed { task, actor: Actor::Robot, reason });
                self.inputs_due.push(DispatchInput::Failed { actor: Actor::Robot, policy: None });
            }
            _ => self.robot = Some(run),
        }
    }

    /// Starts the current step of `run` (a motion, or a dwell), and the following ones while they
    /// take no time; a motion's path goes to the scaler.
    pub(super) fn start_step(&mut self, run: &mut RobotRun, now_ns: i64) {
        loop {
            if let Some(m) = run.begin_step(&self.planner, &self.alg2, self.arm.q(), now_ns) {
                self.timings.plans_us.push(m.planning_us);
                let kind = EventKind::Motion { task: run.task.clone(), pose: m.pose, duration_s: m.duration_s };
                self.out.event(secs(now_ns), kind);
            }
            match &run.stage {
                Stage::Moving(alg) => {
                    if let Some(t) = alg.trajectory() {
                        let path = PathVelocity::new(t.clone());
                        match self.scaler.as_mut() {
                            Some(sc) => sc.start_path(path),
                            None => {
                                let model = &self.inputs.cell.model;
                                self.scaler = Some(Scaler::new(model, path, ScalerConfig::default(), Eq17Solver::Fast))
                            }
                        }
                    }
                    return;
                }
                Stage::Dwelling { until_ns } if *until_ns <= now_ns => run.step += 1,
                _ => return,
            }
        }
    }
}

/// Records what Alg. 2 did and hands a changed trajectory to the scaler.
fn handle_alg2(
    event: &Alg2Event,
    task: &str,
    trajectory: Option<&JointTrajectory>,
    scaler: Option<&mut Scaler>,
    out: &mut Records,
    timings: &mut Timings,
    now_s: f64,
) {
    let changed = match event {
        Alg2Event::Replanned { s_free, late_brake, planning_us } => {
            out.replans.count += 1;
            out.replans.solved += 1;
            out.replans.late_brakes += u64::from(*late_brake);
            timings.replans_us.push(*planning_us);
            out.event(now_s, EventKind::Replan { task: task.to_owned(), s_free: *s_free });
            true
        }
        Alg2Event::TmpFail { s_free, late_brake, planning_us, why } => {
            out.replans.count += 1;
            out.replans.tmp_fails += 1;
            out.replans.late_brakes += u64::from(*late_brake);
            timings.replans_us.push(*planning_us);
            out.event(now_s, EventKind::TmpFail { task: task.to_owned(), s_free: *s_free, why: why.clone() });
            true
        }
        Alg2Event::Retried { solved, planning_us } => {
            out.replans.retries += 1;
            out.replans.retries_solved += u64::from(*solved);
            timings.replans_us.push(*planning_us);
            out.event(now_s, EventKind::Retry { task: task.to_owned(), solved: *solved });
            *solved
        }
        Alg2Event::Clear | Alg2Event::Finished => false,
    };
    if changed && let (Some(sc), Some(t)) = (scaler, trajectory) {
        sc.replace_path(PathVelocity::new(t.clone()));
    }
}
