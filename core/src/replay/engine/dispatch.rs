//! Stage 4 of a tick: the scheduler. The previous tick's task ends and failures (injected,
//! logged, or the robot's own), the job changes due, a reschedule when the dispatcher makes
//! one, and the assignments whose time has come started on their actor.

use super::timed::Timed;
use super::{Engine, HumanRun, Now, nanos};
use crate::replay::ReplayError;
use crate::replay::robot_task::{RobotRun, Stage, Steps};
use crate::replay::summary::{EventKind, FailReason};
use crate::replay::world::{LoggedSpan, World, logged_finish};
use crate::schedule::{Actor, Assignment, DispatchInput, Events, FailurePolicy};

impl Engine<'_> {
    /// Stage 4, in order: an injected robot failure due, the human's task end, the timed
    /// inputs due, the dispatcher's step, the pending assignments due.
    pub(super) fn dispatch(&mut self, world: &mut dyn World, now: Now) -> Result<(), ReplayError> {
        self.injected_robot_failure(now);
        self.human_end(world, now);
        self.timed_inputs(world, now);
        self.reschedule(now)?;
        self.start_assignments(world, now);
        Ok(())
    }

    fn injected_robot_failure(&mut self, now: Now) {
        let Some(run) = self.robot.as_ref() else { return };
        let due = run.fail_at_ns.is_some_and(|at| now.ns >= at);
        if !due || matches!(run.stage, Stage::Done | Stage::Failed(_)) {
            return;
        }
        let task = run.task.clone();
        let policy = policy_of(self.inputs.events, &task);
        self.out.event(now.s, EventKind::TaskFailed { task, actor: Actor::Robot, reason: FailReason::Injected });
        self.inputs_due.push(DispatchInput::Failed { actor: Actor::Robot, policy });
        self.robot = None;
    }

    fn human_end(&mut self, world: &mut dyn World, now: Now) {
        let ended = match self.human.as_ref().map(|h| h.ends_ns) {
            Some(Some(end)) => end <= now.ns,
            Some(None) => world.human_finished(now.abs_ns),
            None => false,
        };
        if !ended {
            return;
        }
        let Some(h) = self.human.take() else { return };
        match h.fails {
            Some(policy) => {
                world.human_stopped(now.abs_ns);
                let reason = FailReason::Injected;
                self.out.event(now.s, EventKind::TaskFailed { task: h.task, actor: Actor::Human, reason });
                self.inputs_due.push(DispatchInput::Failed { actor: Actor::Human, policy: Some(policy) });
            }
            None => {
                self.out.event(now.s, EventKind::TaskEnd { task: h.task, actor: Actor::Human });
                self.inputs_due.push(DispatchInput::Ended { actor: Actor::Human });
            }
        }
    }

    /// The events file's job changes and the log's task failures, once their time has come.
    fn timed_inputs(&mut self, world: &mut dyn World, now: Now) {
        while let Some((at, t)) = self.timed.get(self.next_timed) {
            if *at > now.ns {
                break;
            }
            match t {
                Timed::Change(c) => self.inputs_due.push(DispatchInput::Changed(c.clone())),
                Timed::RobotFailed { task } => {
                    if self.robot.as_ref().is_some_and(|r| &r.task == task) {
                        self.robot = None;
                        self.logged_failure(now, task.clone(), Actor::Robot);
                    }
                }
                Timed::HumanFailed { task } => {
                    if self.human.as_ref().is_some_and(|h| &h.task == task) {
                        self.human = None;
                        world.human_stopped(now.abs_ns);
                        self.logged_failure(now, task.clone(), Actor::Human);
                    }
                }
            }
            self.next_timed += 1;
        }
    }

    fn logged_failure(&mut self, now: Now, task: String, actor: Actor) {
        let policy = policy_of(self.inputs.events, &task);
        self.out.event(now.s, EventKind::TaskFailed { task, actor, reason: FailReason::Logged });
        self.inputs_due.push(DispatchInput::Failed { actor, policy });
    }

    /// The dispatcher's step on this tick's inputs; its new assignments take effect
    /// `latency.reschedule_s` later when it rescheduled, at once otherwise.
    fn reschedule(&mut self, now: Now) -> Result<(), ReplayError> {
        if self.inputs_due.is_empty() {
            return Ok(());
        }
        let plans_before = self.dispatcher.plans().len();
        let assigned = self.dispatcher.step(now.s, std::mem::take(&mut self.inputs_due))?;
        let rescheduled = self.dispatcher.plans().len() > plans_before;
        if rescheduled {
            for r in &self.dispatcher.plans()[plans_before..] {
                self.timings.reschedules_ms.push(r.solve_ms);
                let kind =
                    EventKind::Reschedule { cause: r.causes.clone(), objective: r.objective, makespan_s: r.makespan_s };
                self.out.event(now.s, kind);
            }
        }
        let due = now.ns.saturating_add(if rescheduled { self.latency.reschedule_ns } else { 0 });
        self.pending.extend(assigned.into_iter().map(|a| (due, a)));
        Ok(())
    }

    /// Starts every pending assignment whose time has come, in the order they were given.
    fn start_assignments(&mut self, world: &mut dyn World, now: Now) {
        let mut k = 0;
        while k < self.pending.len() {
            if self.pending[k].0 > now.ns {
                k += 1;
                continue;
            }
            let (_, a) = self.pending.remove(k);
            self.start(world, now, a);
        }
    }

    fn start(&mut self, world: &mut dyn World, now: Now, a: Assignment) {
        self.out.event(now.s, EventKind::Dispatch { task: a.task.clone(), actor: a.actor, level: a.level });
        let first_time = self.started_tasks.insert(a.task.clone());
        let events = self.inputs.events;
        let failure = events.failures.iter().find(|f| f.task == a.task).filter(|_| first_time);
        let job = self.dispatcher.job();
        let nominal_s = job.index_of(&a.task).and_then(|i| job.tasks[i].capability(a.actor)).map_or(0.0, |c| c.time_s);
        self.nominal_at_dispatch.insert((a.task.clone(), a.actor), nominal_s);
        let fail_after_ns = failure.map(|f| nanos(f.at_s));
        match a.actor {
            Actor::Robot => {
                let cell = self.inputs.cell;
                let fail_at_ns = fail_after_ns.map(|d| now.ns.saturating_add(d));
                let mut run = RobotRun::new(a.task.clone(), fail_at_ns, Steps::of(cell, &a.task, nominal_s));
                self.start_step(&mut run, now.ns);
                self.robot = Some(run);
            }
            Actor::Human => {
                let ends_ns = self.human_ends_ns(world, now, &a.task, nominal_s, fail_after_ns);
                let fails = failure.map(|f| f.policy.clone());
                self.human = Some(HumanRun { task: a.task, ends_ns, fails });
            }
        }
    }

    /// When the human's task ends: at its injected failure, when the world says (a simulated
    /// human), at the log's end of it, or after its duration.
    fn human_ends_ns(
        &self,
        world: &mut dyn World,
        now: Now,
        task: &str,
        nominal_s: f64,
        fail_after_ns: Option<i64>,
    ) -> Option<i64> {
        let work_s = human_duration_s(self.inputs.events, task, nominal_s);
        let duration_ns = nanos(work_s);
        let world_times = world.human_assigned(now.abs_ns, task, work_s);
        let start_ns = self.start_ns;
        let logged = logged_finish(self.inputs.logged, task).map(|s| LoggedSpan {
            started_ns: s.started_ns.map(|t| t - start_ns),
            finished_ns: s.finished_ns - start_ns,
        });
        match (fail_after_ns, logged) {
            (Some(after_ns), _) => Some(now.ns.saturating_add(after_ns.min(duration_ns))),
            _ if world_times => None,
            (None, Some(span)) if span.finished_ns >= now.ns => Some(span.finished_ns),
            (None, Some(span)) => {
                Some(now.ns.saturating_add(span.started_ns.map_or(duration_ns, |s| span.finished_ns - s)))
            }
            (None, None) => Some(now.ns.saturating_add(duration_ns)),
        }
    }
}

/// The events file's recovery policy for `task`, if it has one.
fn policy_of(events: &Events, task: &str) -> Option<FailurePolicy> {
    events.failures.iter().find(|f| f.task == task).map(|f| f.policy.clone())
}

/// The human's time for a task: the events file's actual duration, else the nominal time.
fn human_duration_s(events: &Events, task: &str, nominal_s: f64) -> f64 {
    let d = &events.durations;
    d.get(&(task.to_owned(), Some(Actor::Human)))
        .or_else(|| d.get(&(task.to_owned(), None)))
        .copied()
        .unwrap_or(nominal_s)
}
