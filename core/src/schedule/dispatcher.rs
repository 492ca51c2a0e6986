//! The dynamic scheduler of Alg. 1 (or the baseline's sequence dispatch) as a state machine
//! driven from outside. The caller says when running tasks end or fail and when the job data
//! change; the dispatcher applies that, re-solves the model over the tasks not yet done when
//! Alg. 1 says so, and answers with the tasks to start. Time is an input: nothing here reads
//! a clock except the solver's wall-time figure ([`Reschedule::solve_ms`]).
//!
//! [`execute`](super::execute()) drives it with nominal (or event-given) durations; a closed-loop
//! replay drives it with the ends it observes.

use serde::Serialize;

use super::events::Change;
use super::queues::Queues;
use super::record::{Cause, Execution, GanttRow, Outcome, Reschedule};
use super::{Actor, Backend, FailurePolicy, Job, Plan, ScheduleError, SchedulerKind};

mod job_data;

/// What the engine tells the dispatcher happened at a time.
#[derive(Debug, Clone, PartialEq)]
pub enum DispatchInput {
    /// The actor's running task ended well.
    Ended { actor: Actor },
    /// The actor's running task failed (Alg. 1, line 11). `policy: None` is an unplanned
    /// failure (e.g. the planner found the goal unreachable): the task is taken from that actor
    /// (its capability for the actor removed) and the job is rescheduled; if the other actor
    /// cannot do it either, it and everything that depends on it are abandoned (unfinished),
    /// and the capability is kept so that the job stays valid.
    Failed { actor: Actor, policy: Option<FailurePolicy> },
    /// A change of the job data (Alg. 1, line 14).
    Changed(Change),
}

/// A task to start now.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Assignment {
    pub actor: Actor,
    /// Task id.
    pub task: String,
    /// 1-based executed level (Alg. 1); `None` for the baseline.
    pub level: Option<usize>,
}

/// A task being done.
#[derive(Debug, Clone)]
struct Run {
    task: usize,
    start_s: f64,
    /// Plan-local level of the task (carried-over tasks count in the new plan's first).
    slot: usize,
}

/// Alg. 1 (or the baseline's sequences) over a job, one [`step`](Dispatcher::step) per time
/// something happens. Between calls it is always fully dispatched: every free actor whose
/// next task could start has been given it.
#[derive(Debug, Clone)]
pub struct Dispatcher {
    /// The job as it is now; task indices below are into its tasks.
    job: Job,
    kind: SchedulerKind,
    backend: Backend,
    done: Vec<bool>,
    abandoned: Vec<bool>,
    /// By `Actor as usize`.
    running: [Option<Run>; 2],
    queues: Queues,
    gantt: Vec<GanttRow>,
    plans: Vec<Reschedule>,
    /// Executed levels of the plans before the current one (their numbers stay in the Gantt
    /// chart).
    level_base: usize,
    /// The time of the last call, s.
    now_s: f64,
}

impl Dispatcher {
    /// Starts from `nominal` (a plan of `kind` for the whole job) at time `now_s`; returns the
    /// first assignments (Alg. 1, lines 6-8).
    ///
    /// # Panics
    ///
    /// If `nominal` is not a plan of `kind`, names a task index outside `job`, or `now_s` is
    /// not finite: all mistakes of the caller, not of the data.
    pub fn new(
        job: &Job,
        kind: SchedulerKind,
        backend: Backend,
        nominal: Plan,
        now_s: f64,
    ) -> (Dispatcher, Vec<Assignment>) {
        let n = job.tasks.len();
        let of_kind = kind.is_levels() == matches!(nominal, Plan::Levels(_));
        assert!(of_kind, "Dispatcher::new: the nominal plan is not one of the {} scheduler", kind.name());
        assert!(now_s.is_finite(), "Dispatcher::new: start time {now_s} s is not finite");
        let mut d = Dispatcher {
            job: job.clone(),
            kind,
            backend,
            done: vec![false; n],
            abandoned: vec![false; n],
            running: [None, None],
            queues: Queues::empty(kind, 0),
            gantt: Vec::new(),
            plans: Vec::new(),
            level_base: 0,
            now_s,
        };
        let everything: Vec<usize> = (0..n).collect();
        d.install(nominal, &everything, now_s, vec![Cause::Nominal]);
        assert!(d.queues.tasks().all(|i| i < n), "Dispatcher::new: the nominal plan names a task outside the job");
        let first = d.dispatch(now_s);
        (d, first)
    }

    /// Applies everything that happened at `now_s`: ends and failures first (in the order
    /// given), then changes (Alg. 1, lines 11 and 14); re-solves the model over the tasks not
    /// yet done once if any failure or change happened (one [`Reschedule`] with all causes,
    /// none if nothing is left to plan); dispatches (Alg. 1, lines 6-8 and 18-20) and returns
    /// the tasks to start now.
    ///
    /// `now_s` must not precede the previous call's time. On an error (an actor ending a
    /// task it does not run, a change naming an unknown task, a re-solve that fails) the
    /// dispatcher is left as it was before the call.
    pub fn step(&mut self, now_s: f64, inputs: Vec<DispatchInput>) -> Result<Vec<Assignment>, ScheduleError> {
        if !(now_s.is_finite() && now_s >= self.now_s) {
            return Err(ScheduleError::Invalid(format!(
                "dispatch at {now_s} s: expected a finite time no earlier than the previous one, {} s",
                self.now_s
            )));
        }
        if inputs.is_empty() {
            // Always fully dispatched between calls: nothing can start that could not before.
            self.now_s = now_s;
            return Ok(Vec::new());
        }
        let mut next = self.clone();
        let started = next.apply(now_s, inputs)?;
        *self = next;
        Ok(started)
    }

    /// The id of the task `actor` is doing.
    pub fn running(&self, actor: Actor) -> Option<&str> {
        self.running[actor as usize].as_ref().map(|r| self.job.tasks[r.task].id.as_str())
    }

    /// Nothing is running and nothing left can be dispatched (what is not done is abandoned,
    /// or waits on what is; a later change may still add work).
    pub fn is_finished(&self) -> bool {
        self.running.iter().all(Option::is_none)
    }

    /// The job as it is now: tasks added, capabilities and times changed.
    pub fn job(&self) -> &Job {
        &self.job
    }

    /// The nominal plan first, then every reschedule.
    pub fn plans(&self) -> &[Reschedule] {
        &self.plans
    }

    /// The executed rows so far, one per task ended or failed, in the order reported.
    pub fn gantt(&self) -> &[GanttRow] {
        &self.gantt
    }

    /// Ids of the tasks not done (running, waiting or abandoned), in job order.
    pub fn unfinished(&self) -> Vec<String> {
        (0..self.job.tasks.len()).filter(|&i| !self.done[i]).map(|i| self.job.tasks[i].id.clone()).collect()
    }

    /// The execution so far; its makespan is the last end in the Gantt chart.
    pub fn into_execution(self) -> Execution {
        let executed_makespan_s = self.gantt.iter().map(|g| g.end_s).fold(0.0, f64::max);
        let unfinished = self.unfinished();
        Execution { executed_makespan_s, gantt: self.gantt, plans: self.plans, unfinished, job: self.job }
    }

    /// [`step`](Dispatcher::step) on a copy of the state, so that an error leaves none of it
    /// applied.
    fn apply(&mut self, now_s: f64, inputs: Vec<DispatchInput>) -> Result<Vec<Assignment>, ScheduleError> {
        self.now_s = now_s;
        let mut causes = Vec::new();
        let mut changes = Vec::new();
        for input in inputs {
            let (actor, failure) = match input {
                DispatchInput::Ended { actor } => (actor, None),
                DispatchInput::Failed { actor, policy } => (actor, Some(policy)),
                DispatchInput::Changed(c) => {
                    changes.push(c);
                    continue;
                }
            };
            let Some(run) = self.running[actor as usize].take() else {
                let what = if failure.is_some() { "fails" } else { "ends" };
                return Err(ScheduleError::Invalid(format!(
                    "dispatch at {now_s} s: the {} {what} a task but runs none",
                    actor.name()
                )));
            };
            let id = self.job.tasks[run.task].id.clone();
            self.gantt.push(GanttRow {
                task: id.clone(),
                actor,
                level: self.level_of(run.slot),
                start_s: run.start_s,
                end_s: now_s,
                outcome: if failure.is_some() { Outcome::Failed } else { Outcome::Finished },
            });
            match failure {
                None => self.done[run.task] = true,
                Some(policy) => {
                    self.fail(run.task, actor, policy)?;
                    causes.push(Cause::TaskFailed { task: id, actor });
                }
            }
        }
        for c in &changes {
            causes.push(self.change(c)?);
        }
        // Tasks added in one step may follow one another in any order, but known tasks only.
        if !changes.is_empty() {
            let mut after = self.job.tasks.iter().flat_map(|t| t.after.iter().map(move |p| (t, p)));
            if let Some((t, p)) = after.find(|(_, p)| self.job.index_of(p).is_none()) {
                return Err(ScheduleError::Invalid(format!("task {:?} is added after unknown task {p:?}", t.id)));
            }
        }
        if !causes.is_empty() {
            self.replan(now_s, causes)?;
        }
        Ok(self.dispatch(now_s))
    }

    fn preds_done(&self, i: usize) -> bool {
        self.job.tasks[i].after.iter().all(|p| self.job.index_of(p).is_some_and(|k| self.done[k]))
    }

    fn is_running(&self, i: usize) -> bool {
        self.running.iter().flatten().any(|r| r.task == i)
    }

    /// Tasks neither done, running nor abandoned.
    fn remaining(&self) -> Vec<usize> {
        (0..self.job.tasks.len()).filter(|&i| !self.done[i] && !self.abandoned[i] && !self.is_running(i)).collect()
    }

    fn level_of(&self, slot: usize) -> Option<usize> {
        self.kind.is_levels().then(|| self.level_base + slot + 1)
    }

    /// Solves the chosen model (Eq. 16 or the baseline) over the remaining tasks and makes it
    /// the plan. With nothing remaining there is nothing to solve and no record.
    fn replan(&mut self, at_s: f64, causes: Vec<Cause>) -> Result<(), ScheduleError> {
        let remaining = self.remaining();
        // Levels consumed by the previous plan keep their numbers in the Gantt chart.
        self.level_base = self.queues.consumed_levels(self.level_base);
        for r in self.running.iter_mut().flatten() {
            r.slot = 0;
        }
        if remaining.is_empty() {
            self.queues = Queues::empty(self.kind, self.level_base);
            return Ok(());
        }
        let sub = self.sub_job(&remaining);
        let plan = Plan::solve(&sub, self.kind, self.backend, None).map_err(|e| at(at_s, e))?;
        self.install(plan, &remaining, at_s, causes);
        Ok(())
    }

    /// Makes `plan`, over the tasks `tasks` (its index `k` is task `tasks[k]`), the one to
    /// dispatch, and records it.
    fn install(&mut self, plan: Plan, tasks: &[usize], at_s: f64, causes: Vec<Cause>) {
        let (objective, makespan_s, solve_ms) = plan.figures();
        let model_size = plan.model_size();
        // An index outside `tasks` (only a caller's nominal plan can have one) maps outside
        // the job, for `new` to refuse.
        self.queues = Queues::of(&plan, |k| tasks.get(k).copied().unwrap_or(usize::MAX), self.level_base);
        self.plans.push(Reschedule { at_s, solve_ms, objective, makespan_s, model_size, causes });
    }

    /// The job over `remaining`: precedences on finished or running tasks dropped (dispatch
    /// still waits for them), and the total quality bounds reduced by what the human has
    /// already carried.
    fn sub_job(&self, remaining: &[usize]) -> Job {
        let ids: Vec<&str> = remaining.iter().map(|&i| self.job.tasks[i].id.as_str()).collect();
        let tasks = remaining
            .iter()
            .map(|&i| {
                let mut t = self.job.tasks[i].clone();
                t.after.retain(|p| ids.contains(&p.as_str()));
                t
            })
            .collect();
        let mut quality_bounds = self.job.quality_bounds.clone();
        for (m, b) in &mut quality_bounds {
            let carried: f64 = self
                .gantt
                .iter()
                .filter(|g| g.actor == Actor::Human && g.outcome == Outcome::Finished)
                .filter_map(|g| self.job.index_of(&g.task))
                .map(|i| self.job.tasks[i].quality.get(m).copied().unwrap_or(0.0))
                .sum();
            if let Some(total) = &mut b.total {
                *total -= carried;
            }
        }
        Job { name: self.job.name.clone(), tasks, quality_bounds }
    }

    /// Alg. 1, lines 6-8 and 18-20: free actors take their next task; levels advance when
    /// both actors are done with the current one. Returns what was started.
    fn dispatch(&mut self, now_s: f64) -> Vec<Assignment> {
        let mut started = Vec::new();
        loop {
            let mut moved = false;
            for a in Actor::BOTH {
                if self.running[a as usize].is_some() {
                    continue;
                }
                let Some((i, slot)) = self.queues.next(a) else { continue };
                if self.abandoned[i] || self.done[i] {
                    self.queues.pop(a);
                    moved = true;
                    continue;
                }
                if !self.preds_done(i) {
                    continue;
                }
                self.queues.pop(a);
                self.running[a as usize] = Some(Run { task: i, start_s: now_s, slot });
                started.push(Assignment { actor: a, task: self.job.tasks[i].id.clone(), level: self.level_of(slot) });
                moved = true;
            }
            let busy: Vec<usize> = self.running.iter().flatten().map(|r| r.slot).collect();
            let advanced = self.queues.advance(&busy);
            if !moved && !advanced {
                break;
            }
        }
        started
    }
}

fn at(at_s: f64, e: ScheduleError) -> ScheduleError {
    match e {
        ScheduleError::Infeasible(m) => ScheduleError::Infeasible(format!("rescheduling at {at_s} s: {m}")),
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::schedule::{Events, Task, execute};

    fn dataset(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/jobs").join(name)
    }

    fn mockup() -> Job {
        Job::load(&dataset("mockup.toml")).unwrap()
    }

    fn start(job: &Job, kind: SchedulerKind) -> (Dispatcher, Vec<Assignment>) {
        let nominal = Plan::solve(job, kind, Backend::Microlp, None).unwrap();
        Dispatcher::new(job, kind, Backend::Microlp, nominal, 0.0)
    }

    /// A task's first run fails `after_s` into it, by the policy given.
    struct Strike<'a> {
        task: &'a str,
        after_s: f64,
        policy: Option<FailurePolicy>,
    }

    /// Drives `d` by hand to its end, each task lasting its nominal time for its actor in the
    /// job as it is then, `strike` failing one.
    fn drive(mut d: Dispatcher, first: Vec<Assignment>, mut strike: Option<Strike>) -> Execution {
        // Per actor: (end s, fails).
        let mut ends: [Option<(f64, bool)>; 2] = [None, None];
        let begin = |ends: &mut [Option<(f64, bool)>; 2], d: &Dispatcher, strike: &Option<Strike>, started, now_s| {
            for a in started {
                let a: Assignment = a;
                assert_eq!(d.running(a.actor), Some(a.task.as_str()));
                let job = d.job();
                let time_s = job.tasks[job.index_of(&a.task).unwrap()].capability(a.actor).unwrap().time_s;
                let fail_s = strike.as_ref().filter(|s| s.task == a.task).map(|s| s.after_s);
                ends[a.actor as usize] = Some((now_s + fail_s.unwrap_or(time_s), fail_s.is_some()));
            }
        };
        begin(&mut ends, &d, &strike, first, 0.0);
        while let Some(now_s) = ends.iter().flatten().map(|e| e.0).min_by(f64::total_cmp) {
            let mut inputs = Vec::new();
            for actor in Actor::BOTH {
                let Some((_, fails)) = ends[actor as usize].take_if(|e| e.0 <= now_s) else { continue };
                inputs.push(if fails {
                    DispatchInput::Failed { actor, policy: strike.take().unwrap().policy }
                } else {
                    DispatchInput::Ended { actor }
                });
            }
            let started = d.step(now_s, inputs).unwrap();
            begin(&mut ends, &d, &strike, started, now_s);
        }
        assert!(d.is_finished());
        assert!(Actor::BOTH.iter().all(|&a| d.running(a).is_none()));
        d.into_execution()
    }

    /// The execution without its wall-clock figures.
    fn timeless(mut ex: Execution) -> Execution {
        ex.plans.iter_mut().for_each(|p| p.solve_ms = 0.0);
        ex
    }

    #[test]
    fn mockup_t3_failure_by_hand_is_what_execute_does() {
        let job = mockup();
        let events = Events::load(&dataset("mockup-t3-fails.toml"), &job).unwrap();
        let recovery = events.failures[0].policy.clone();
        for kind in [SchedulerKind::Levels, SchedulerKind::Baseline] {
            let (d, first) = start(&job, kind);
            let strike = Strike { task: "3", after_s: 5.0, policy: Some(recovery.clone()) };
            let ex = drive(d, first, Some(strike));
            assert_eq!(ex.plans.len(), 2, "{}", kind.name());
            let r = &ex.plans[1];
            assert!((r.at_s - 68.0).abs() < 1e-9, "{}: {r:?}", kind.name());
            assert!((r.objective - 11.2).abs() < 1e-6, "{}: {r:?}", kind.name());
            assert!((r.makespan_s - 108.0).abs() < 1e-6, "{}: {r:?}", kind.name());
            assert_eq!(r.causes, [Cause::TaskFailed { task: "3".into(), actor: Actor::Robot }]);
            assert!((ex.executed_makespan_s - 176.0).abs() < 1e-6, "{}", ex.executed_makespan_s);
            assert!(ex.job.tasks[ex.job.index_of("3").unwrap()].robot.is_none(), "T3 taken from the robot");
            let nominal = Plan::solve(&job, kind, Backend::Microlp, None).unwrap();
            let simulated = execute(&job, &events, kind, Backend::Microlp, nominal).unwrap();
            assert_eq!(timeless(ex), timeless(simulated), "{}: one dispatch, by hand or by execute", kind.name());
        }
    }

    #[test]
    fn an_unplanned_failure_moves_the_task_to_the_other_actor() {
        let job = mockup();
        for kind in [SchedulerKind::Levels, SchedulerKind::Baseline] {
            let (mut d, first) = start(&job, kind);
            // Task 1 (both can do it; the robot is cheaper) comes first: everything follows it.
            assert_eq!(first, [Assignment { actor: Actor::Robot, task: "1".into(), level: d.level_of(0) }]);
            let moved = d.step(3.0, vec![DispatchInput::Failed { actor: Actor::Robot, policy: None }]).unwrap();
            assert_eq!(moved, [Assignment { actor: Actor::Human, task: "1".into(), level: d.level_of(0) }]);
            assert!(d.job().tasks[0].robot.is_none() && d.job().tasks[0].human.is_some());
            assert_eq!(d.plans().len(), 2);
            assert_eq!(d.plans()[1].causes, [Cause::TaskFailed { task: "1".into(), actor: Actor::Robot }]);
            let failed = &d.gantt()[0];
            assert_eq!((failed.task.as_str(), failed.actor, failed.outcome), ("1", Actor::Robot, Outcome::Failed));
            assert_eq!((failed.start_s, failed.end_s), (0.0, 3.0));
            let ex = drive(d, moved, None);
            assert!(ex.unfinished.is_empty(), "{}: {:?}", kind.name(), ex.unfinished);
            let done: Vec<_> = ex.gantt.iter().filter(|g| g.task == "1").map(|g| (g.actor, g.outcome)).collect();
            assert_eq!(done, [(Actor::Robot, Outcome::Failed), (Actor::Human, Outcome::Finished)]);
        }
    }

    #[test]
    fn an_unplanned_failure_nobody_else_can_take_abandons_the_task_and_its_dependants() {
        let job = mockup();
        for kind in [SchedulerKind::Levels, SchedulerKind::Baseline] {
            let (d, first) = start(&job, kind);
            // Task 5, a white shape, is the robot's only; T3 waits on it, T2 on T3, and so on.
            let ex = drive(d, first, Some(Strike { task: "5", after_s: 2.0, policy: None }));
            let mut lost = vec!["2", "3", "4", "5", "8", "9", "10"];
            let later_black = (17..=22).map(|i| i.to_string()).collect::<Vec<_>>();
            lost.extend(later_black.iter().map(String::as_str));
            let mut unfinished = ex.unfinished.clone();
            unfinished.sort();
            lost.sort();
            assert_eq!(unfinished, lost, "{}", kind.name());
            assert!(ex.job.tasks[ex.job.index_of("5").unwrap()].robot.is_some(), "the job stays valid");
            let finished = ex.gantt.iter().filter(|g| g.outcome == Outcome::Finished).count();
            assert_eq!(finished, 22 - lost.len(), "{}: the rest is done", kind.name());
            assert!(ex.gantt.iter().any(|g| g.task == "5" && g.outcome == Outcome::Failed));
        }
    }

    #[test]
    fn a_step_with_nothing_happening_changes_nothing() {
        let job = mockup();
        for kind in [SchedulerKind::Levels, SchedulerKind::Baseline] {
            let (mut d, _) = start(&job, kind);
            let before = format!("{d:?}");
            assert_eq!(d.step(7.5, Vec::new()).unwrap(), []);
            assert_eq!(d.running(Actor::Robot), Some("1"));
            assert_eq!(d.plans().len(), 1);
            assert!(d.gantt().is_empty() && !d.is_finished());
            assert_eq!(format!("{d:?}").replace("now_s: 7.5", "now_s: 0.0"), before, "{}", kind.name());
            // The robot ends T1 at 15 s, then again nothing happens.
            let started = d.step(15.0, vec![DispatchInput::Ended { actor: Actor::Robot }]).unwrap();
            assert!(!started.is_empty());
            let before = format!("{d:?}");
            assert_eq!(d.step(16.0, Vec::new()).unwrap(), []);
            assert_eq!(format!("{d:?}").replace("now_s: 16.0", "now_s: 15.0"), before);
        }
    }

    #[test]
    fn bad_inputs_are_refused_and_leave_the_state_as_it_was() {
        let job = mockup();
        let (mut d, _) = start(&job, SchedulerKind::Levels);
        let before = format!("{d:?}");
        let e = d.step(1.0, vec![DispatchInput::Ended { actor: Actor::Human }]).unwrap_err().to_string();
        assert!(e.contains("the human ends a task but runs none"), "{e}");
        let unknown = Change::TimeUpdate { task: "zz".into(), actor: Actor::Human, time_s: 1.0, cost: None };
        let inputs = vec![DispatchInput::Ended { actor: Actor::Robot }, DispatchInput::Changed(unknown)];
        let e = d.step(15.0, inputs).unwrap_err().to_string();
        assert!(e.contains("unknown task \"zz\""), "{e}");
        let stray = Task { id: "x".into(), after: vec!["nope".into()], ..job.tasks[0].clone() };
        let e = d.step(15.0, vec![DispatchInput::Changed(Change::Add(stray))]).unwrap_err().to_string();
        assert!(e.contains("task \"x\" is added after unknown task \"nope\""), "{e}");
        assert_eq!(format!("{d:?}"), before, "nothing of a refused step is applied");
        let second = Task { id: "y".into(), after: vec!["1".into()], ..job.tasks[0].clone() };
        let first = Task { id: "x".into(), after: vec!["y".into()], ..job.tasks[0].clone() };
        let both = vec![DispatchInput::Changed(Change::Add(first)), DispatchInput::Changed(Change::Add(second))];
        d.clone().step(2.0, both).unwrap();
        d.step(5.0, Vec::new()).unwrap();
        let e = d.step(4.0, Vec::new()).unwrap_err().to_string();
        assert!(e.contains("dispatch at 4 s") && e.contains("previous one, 5 s"), "{e}");
    }
}
