//! Stage 8 of a tick: the figures of the run (distance, margin, violations, stops) and what
//! the recorder and the timeline get.

use nalgebra::Vector3;

use super::{ArmStep, Engine, Now, TICK_S, VIOLATION_MPS};
use crate::replay::record::{Recorder, TickRecord};
use crate::replay::summary::{EventKind, TimelineRow};
use crate::safety::SafetyState;
use crate::scale::Scaler;

impl Engine<'_> {
    /// Stage 8: the speed towards the human this tick, its margin to `v_max` (a violation
    /// beyond [`VIOLATION_MPS`]), the time held or slowed, the stop and resume events, the
    /// recorder's tick and events, and the timeline row.
    pub(super) fn figures_and_record(
        &mut self,
        recorder: &mut dyn Recorder,
        now: Now,
        state: &SafetyState,
        step: &ArmStep,
    ) {
        let report = step.report.as_ref();
        let v_rh = self.speed_towards_human_mps(state, report.is_some());
        let has_human = state.v_max_mps.is_finite();
        let margin = has_human.then_some(state.v_max_mps - v_rh);
        if let Some(m) = margin {
            self.out.min_margin_mps = Some(self.out.min_margin_mps.map_or(m, |x: f64| x.min(m)));
        }
        let relaxed = report.is_some_and(|r| r.accel_relaxed);
        if v_rh > state.v_max_mps + VIOLATION_MPS {
            let v = &mut self.out.violations;
            v.count += 1;
            v.duration_s += TICK_S;
            v.worst_mps = v.worst_mps.min(state.v_max_mps - v_rh);
            v.outside_give_ups += u64::from(!relaxed);
        }
        let alpha = step.alpha;
        let motion_left = step.moving && !report.is_some_and(|r| r.done);
        let held = motion_left && alpha <= 0.0;
        if motion_left {
            if held {
                self.out.stop_s += TICK_S;
            } else if alpha < 1.0 {
                self.out.slowed_s += TICK_S;
            }
        }
        self.stop_or_resume(now, state, held);
        let record = TickRecord {
            t_ns: now.abs_ns,
            q: self.arm.q(),
            q_dot: self.arm.q_dot(),
            alpha,
            s: self.scaler.as_ref().filter(|_| report.is_some()).map_or(0.0, Scaler::s),
            s_dot: report.map_or(0.0, |r| r.s_dot),
            v_rh_mps: v_rh,
            v_max_filtered_mps: report.map_or(state.v_max_mps, |r| r.v_max_mps),
            state,
        };
        recorder.tick(&record);
        for e in &self.out.events[self.flushed..] {
            recorder.event(now.abs_ns, e);
        }
        self.flushed = self.out.events.len();
        if self.tick % self.config.timeline_every.max(1) as i64 == 0 {
            let row = TimelineRow {
                t_s: now.s,
                task: self.robot.as_ref().map(|r| r.task.clone()).unwrap_or_default(),
                s: record.s,
                alpha,
                v_max_mps: has_human.then_some(state.v_max_mps),
                v_rh_mps: v_rh,
                margin_mps: margin,
                distance_m: state.distance_m.is_finite().then_some(state.distance_m),
                stop: state.stop,
            };
            self.out.timeline.push(row);
        }
    }

    /// The robot's speed towards the human (along `n_RH`) after this tick's step, m/s: the
    /// scaler's own figure when it commanded the arm, else from the arm's configuration before
    /// the step.
    fn speed_towards_human_mps(&mut self, state: &SafetyState, scaled: bool) -> f64 {
        let q_dot = self.arm.q_dot();
        if state.n_rh == Vector3::zeros() || q_dot.iter().all(|v| *v == 0.0) {
            return 0.0;
        }
        if let (Some(sc), true) = (self.scaler.as_ref(), scaled) {
            return sc.speed_towards_human_mps(q_dot);
        }
        let model = &self.inputs.cell.model;
        let n_rh = self.frame.safety_input(state).n_rh;
        self.kin.update(model, &self.q_before);
        self.rows.update(model, &self.kin, &n_rh);
        self.rows.speed_mps(self.arm.q_dot())
    }

    /// A stop event when the robot becomes held (with the cause, the bound and the distance),
    /// a resume when it moves again.
    fn stop_or_resume(&mut self, now: Now, state: &SafetyState, held: bool) {
        if held == self.was_held {
            return;
        }
        let kind = if held {
            EventKind::Stop {
                cause: state.cause.clone(),
                v_max_mps: state.v_max_mps,
                distance_m: state.distance_m.is_finite().then_some(state.distance_m),
            }
        } else {
            EventKind::Resume
        };
        self.out.event(now.s, kind);
        self.was_held = held;
    }
}
