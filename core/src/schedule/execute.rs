//! A simulated execution of a job: the dynamic scheduler of Alg. 1 (or the baseline's
//! sequences) dispatching tasks to the two actors, event by event, with time as an input.

use std::collections::VecDeque;

use super::events::{Change, Failure};
use super::record::{Cause, Execution, GanttRow, Outcome, Reschedule};
use super::{Actor, Backend, Events, FailurePolicy, Job, Plan, ScheduleError, SchedulerKind, Task};

#[derive(Debug, Clone)]
struct Run {
    task: usize,
    start_s: f64,
    end_s: f64,
    fails: bool,
    /// Plan-local level of the task (carried-over tasks count in the new plan's first).
    slot: usize,
}

/// The dispatch state of a plan, over full-job task indices.
#[derive(Debug, Clone)]
enum Dispatch {
    Levels { queues: Vec<[VecDeque<usize>; 2]>, current: usize, base: usize },
    Sequences { queues: [VecDeque<usize>; 2] },
}

struct Sim<'e> {
    job: Job,
    events: &'e Events,
    kind: SchedulerKind,
    backend: Backend,
    done: Vec<bool>,
    abandoned: Vec<bool>,
    started: Vec<bool>,
    running: [Option<Run>; 2],
    dispatch: Dispatch,
    gantt: Vec<GanttRow>,
    plans: Vec<Reschedule>,
    level_base: usize,
}

/// Executes `job` under `events` from time 0 until every task is done (or cannot be),
/// starting from `nominal`, a plan of the model of `kind` for the whole job.
pub fn execute(
    job: &Job,
    events: &Events,
    kind: SchedulerKind,
    backend: Backend,
    nominal: Plan,
) -> Result<Execution, ScheduleError> {
    let n = job.tasks.len();
    let mut sim = Sim {
        job: job.clone(),
        events,
        kind,
        backend,
        done: vec![false; n],
        abandoned: vec![false; n],
        started: vec![false; n],
        running: [None, None],
        dispatch: Dispatch::Sequences { queues: [VecDeque::new(), VecDeque::new()] },
        gantt: Vec::new(),
        plans: Vec::new(),
        level_base: 0,
    };
    let everything: Vec<usize> = (0..n).collect();
    sim.install(nominal, &everything, 0.0, vec![Cause::Nominal]);
    sim.run()?;
    let executed_makespan_s = sim.gantt.iter().map(|g| g.end_s).fold(0.0, f64::max);
    let unfinished = (0..sim.job.tasks.len()).filter(|&i| !sim.done[i]).map(|i| sim.job.tasks[i].id.clone()).collect();
    Ok(Execution { executed_makespan_s, gantt: sim.gantt, plans: sim.plans, unfinished, job: sim.job })
}

impl Sim<'_> {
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

    /// Solves the chosen model over the remaining tasks and makes it the plan.
    fn plan(&mut self, at_s: f64, causes: Vec<Cause>) -> Result<(), ScheduleError> {
        let remaining = self.remaining();
        // Levels consumed by the previous plan keep their numbers in the Gantt chart.
        if let Dispatch::Levels { current, base, .. } = &self.dispatch {
            self.level_base = base + current;
        }
        for r in self.running.iter_mut().flatten() {
            r.slot = 0;
        }
        if remaining.is_empty() {
            self.dispatch = Dispatch::Sequences { queues: [VecDeque::new(), VecDeque::new()] };
            return Ok(());
        }
        let sub = self.sub_job(&remaining);
        let plan = Plan::solve(&sub, self.kind, self.backend, None).map_err(|e| at(at_s, e))?;
        self.install(plan, &remaining, at_s, causes);
        Ok(())
    }

    /// Makes `plan`, over the tasks `tasks` (its index `k` is task `tasks[k]`), the one to
    /// dispatch.
    fn install(&mut self, plan: Plan, tasks: &[usize], at_s: f64, causes: Vec<Cause>) {
        let (objective, makespan_s, solve_ms) = plan.figures();
        let map = |k: usize| tasks[k];
        self.dispatch = match &plan {
            Plan::Levels(p) => Dispatch::Levels {
                queues: p
                    .levels
                    .iter()
                    .map(|(h, r)| [h.iter().map(|&i| map(i)).collect(), r.iter().map(|&i| map(i)).collect()])
                    .collect(),
                current: 0,
                base: self.level_base,
            },
            Plan::Sequence(p) => {
                let q = |a: Actor| p.sequence(a).iter().map(|s| map(s.task)).collect();
                Dispatch::Sequences { queues: [q(Actor::Human), q(Actor::Robot)] }
            }
        };
        self.plans.push(Reschedule { at_s, solve_ms, objective, makespan_s, causes });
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

    fn duration(&self, i: usize, a: Actor) -> f64 {
        let id = &self.job.tasks[i].id;
        let d = &self.events.durations;
        d.get(&(id.clone(), Some(a)))
            .or_else(|| d.get(&(id.clone(), None)))
            .copied()
            .unwrap_or_else(|| self.job.tasks[i].capability(a).map_or(0.0, |c| c.time_s))
    }

    fn failure_of(&self, i: usize) -> Option<&Failure> {
        self.events.failures.iter().find(|f| f.task == self.job.tasks[i].id)
    }

    fn start(&mut self, a: Actor, i: usize, slot: usize, now: f64) {
        let duration = self.duration(i, a);
        let first = !self.started[i];
        self.started[i] = true;
        let fail_at = self.failure_of(i).filter(|_| first).map(|f| f.at_s.min(duration));
        self.running[a as usize] = Some(Run {
            task: i,
            start_s: now,
            end_s: now + fail_at.unwrap_or(duration),
            fails: fail_at.is_some(),
            slot,
        });
    }

    /// Alg. 1, lines 6-8 and 18-20: free actors take their next task; levels advance when
    /// both actors are done with the current one.
    fn dispatch(&mut self, now: f64) {
        loop {
            let mut started = false;
            for a in Actor::BOTH {
                if self.running[a as usize].is_some() {
                    continue;
                }
                let next = match &self.dispatch {
                    Dispatch::Levels { queues, current, .. } => {
                        queues.get(*current).and_then(|q| q[a as usize].front().copied()).map(|i| (i, *current))
                    }
                    Dispatch::Sequences { queues } => queues[a as usize].front().copied().map(|i| (i, 0)),
                };
                let Some((i, slot)) = next else { continue };
                if self.abandoned[i] || self.done[i] {
                    self.pop(a);
                    started = true;
                    continue;
                }
                if !self.preds_done(i) {
                    continue;
                }
                self.pop(a);
                self.start(a, i, slot, now);
                started = true;
            }
            let advanced = match &mut self.dispatch {
                Dispatch::Levels { queues, current, .. } => {
                    let level_busy = self.running.iter().flatten().any(|r| r.slot == *current);
                    if *current < queues.len() && queues[*current].iter().all(VecDeque::is_empty) && !level_busy {
                        *current += 1;
                        true
                    } else {
                        false
                    }
                }
                Dispatch::Sequences { .. } => false,
            };
            if !started && !advanced {
                break;
            }
        }
    }

    fn pop(&mut self, a: Actor) {
        match &mut self.dispatch {
            Dispatch::Levels { queues, current, .. } => {
                queues[*current][a as usize].pop_front();
            }
            Dispatch::Sequences { queues } => {
                queues[a as usize].pop_front();
            }
        }
    }

    fn level_of(&self, slot: usize) -> Option<usize> {
        match self.kind {
            SchedulerKind::Levels => Some(self.level_base + slot + 1),
            SchedulerKind::Baseline => None,
        }
    }

    fn run(&mut self) -> Result<(), ScheduleError> {
        let mut next_change = 0;
        let mut now = 0.0;
        self.dispatch(now);
        loop {
            let end = self.running.iter().flatten().map(|r| r.end_s).fold(f64::INFINITY, f64::min);
            let change = self.events.changes.get(next_change).map_or(f64::INFINITY, |c| c.0.max(now));
            if end.is_infinite() && change.is_infinite() {
                break;
            }
            now = end.min(change);
            let mut causes = Vec::new();
            for a in Actor::BOTH {
                let Some(r) = self.running[a as usize].clone().filter(|r| r.end_s <= now) else { continue };
                self.running[a as usize] = None;
                let id = self.job.tasks[r.task].id.clone();
                let outcome = if r.fails { Outcome::Failed } else { Outcome::Finished };
                self.gantt.push(GanttRow {
                    task: id.clone(),
                    actor: a,
                    level: self.level_of(r.slot),
                    start_s: r.start_s,
                    end_s: now,
                    outcome,
                });
                if r.fails {
                    self.fail(r.task, a)?;
                    causes.push(Cause::TaskFailed { task: id, actor: a });
                } else {
                    self.done[r.task] = true;
                }
            }
            while let Some((t, c)) = self.events.changes.get(next_change) {
                if *t > now {
                    break;
                }
                causes.push(self.change(c)?);
                next_change += 1;
            }
            if !causes.is_empty() {
                self.plan(now, causes)?;
            }
            self.dispatch(now);
        }
        Ok(())
    }

    fn add_task(&mut self, task: Task) -> Result<usize, ScheduleError> {
        if self.job.index_of(&task.id).is_some() {
            return Err(ScheduleError::Invalid(format!("task {:?} is added but exists already", task.id)));
        }
        self.job.tasks.push(task);
        self.done.push(false);
        self.abandoned.push(false);
        self.started.push(false);
        Ok(self.job.tasks.len() - 1)
    }

    /// Alg. 1, line 11: `setChangeJobData` for a failure, by its policy.
    fn fail(&mut self, failed: usize, by: Actor) -> Result<(), ScheduleError> {
        let policy = self.failure_of(failed).map(|f| f.policy.clone());
        let Some(policy) = policy else { return Ok(()) };
        let remaining = self.remaining();
        match policy {
            FailurePolicy::Recovery(t) => {
                let id = t.id.clone();
                self.add_task(Task { after: Vec::new(), ..t })?;
                for i in remaining {
                    self.job.tasks[i].after.push(id.clone());
                }
                let task = &mut self.job.tasks[failed];
                if task.capability(by.other()).is_some() {
                    *task.capability_mut(by) = None;
                }
            }
            FailurePolicy::Assistance(t) => {
                let id = t.id.clone();
                self.add_task(Task { after: Vec::new(), ..t })?;
                self.job.tasks[failed].after.push(id);
            }
            FailurePolicy::Shutdown(t) => {
                let id = t.id.clone();
                self.add_task(Task { after: Vec::new(), robot: None, ..t })?;
                for &i in &remaining {
                    self.job.tasks[i].robot = None;
                    self.job.tasks[i].after.push(id.clone());
                }
                // What the human cannot do is lost, and so is everything after it.
                let mut lost: Vec<usize> =
                    remaining.iter().copied().filter(|&i| self.job.tasks[i].human.is_none()).collect();
                while let Some(i) = lost.pop() {
                    if self.abandoned[i] {
                        continue;
                    }
                    self.abandoned[i] = true;
                    let id = self.job.tasks[i].id.clone();
                    lost.extend((0..self.job.tasks.len()).filter(|&j| self.job.tasks[j].after.contains(&id)));
                }
            }
        }
        Ok(())
    }

    /// Alg. 1, line 14: a change of the job data. Returns the cause for the record.
    fn change(&mut self, c: &Change) -> Result<Cause, ScheduleError> {
        match c {
            Change::Add(t) => {
                self.add_task(t.clone())?;
                Ok(Cause::TaskAdded { task: t.id.clone() })
            }
            Change::TimeUpdate { task, actor, time_s, cost } => {
                let i = self
                    .job
                    .index_of(task)
                    .ok_or_else(|| ScheduleError::Invalid(format!("time_update: unknown task {task:?}")))?;
                let cap = self.job.tasks[i].capability_mut(*actor);
                let Some(cap) = cap.as_mut() else {
                    return Err(ScheduleError::Invalid(format!(
                        "time_update: the {} cannot do task {task:?}",
                        actor.name()
                    )));
                };
                cap.time_s = *time_s;
                if let Some(c) = cost {
                    cap.cost = *c;
                }
                Ok(Cause::TimeUpdated { task: task.clone(), actor: *actor, time_s: *time_s })
            }
        }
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
    use super::*;
    use std::path::Path;

    fn run(job: &Job, events: &Events, kind: SchedulerKind) -> Execution {
        execute(job, events, kind, Backend::Microlp, Plan::solve(job, kind, Backend::Microlp, None).unwrap()).unwrap()
    }

    fn dataset(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/jobs").join(name)
    }

    #[test]
    fn mockup_t3_failure_reschedules_as_the_paper() {
        let job = Job::load(&dataset("mockup.toml")).unwrap();
        let events = Events::load(&dataset("mockup-t3-fails.toml"), &job).unwrap();
        for kind in [SchedulerKind::Levels, SchedulerKind::Baseline] {
            let ex =
                execute(&job, &events, kind, Backend::best(), Plan::solve(&job, kind, Backend::best(), None).unwrap())
                    .unwrap();
            assert_eq!(ex.plans.len(), 2, "{}: nominal and one reschedule", kind.name());
            assert!((ex.plans[0].objective - 17.6).abs() < 1e-6, "{:?}", ex.plans[0]);
            let r = &ex.plans[1];
            assert!((r.objective - 11.2).abs() < 1e-6, "{}: {r:?}", kind.name());
            assert!((r.makespan_s - 108.0).abs() < 1e-6, "{}: {r:?}", kind.name());
            assert!((r.at_s - 68.0).abs() < 1e-9, "T3 starts at 63 s and fails 5 s in");
            assert_eq!(ex.plans[0].causes, [Cause::Nominal]);
            assert_eq!(r.causes, [Cause::TaskFailed { task: "3".into(), actor: Actor::Robot }]);
            assert_eq!(r.cause_text(), "task 3 failed (robot)");
            let t3: Vec<_> = ex.gantt.iter().filter(|g| g.task == "3").collect();
            assert_eq!(t3.len(), 2);
            assert_eq!((t3[0].actor, t3[0].outcome), (Actor::Robot, Outcome::Failed));
            assert_eq!((t3[1].actor, t3[1].outcome), (Actor::Human, Outcome::Finished));
            let home = ex.gantt.iter().find(|g| g.task == "home").unwrap();
            assert_eq!(home.actor, Actor::Robot);
            assert!(t3[1].start_s >= home.end_s, "recovery first");
            assert!(ex.unfinished.is_empty());
            // 63 s before T3, 5 s of failed grasp, then the 108 s plan.
            assert!((ex.executed_makespan_s - 176.0).abs() < 1e-6, "{}", ex.executed_makespan_s);
        }
    }

    #[test]
    fn nominal_execution_is_the_plan_and_respects_precedences() {
        let job = Job::load(&dataset("mockup.toml")).unwrap();
        let ex = run(&job, &Events::default(), SchedulerKind::Levels);
        assert!((ex.executed_makespan_s - 156.0).abs() < 1e-9);
        let end = |id: &str| ex.gantt.iter().find(|g| g.task == id).unwrap().end_s;
        for g in &ex.gantt {
            let t = &job.tasks[job.index_of(&g.task).unwrap()];
            assert!(t.capability(g.actor).is_some());
            for p in &t.after {
                assert!(end(p) <= g.start_s + 1e-9, "{} starts before {p} ends", g.task);
            }
        }
        for a in Actor::BOTH {
            let mut rows: Vec<_> = ex.gantt.iter().filter(|g| g.actor == a).collect();
            rows.sort_by(|x, y| x.start_s.total_cmp(&y.start_s));
            assert!(rows.windows(2).all(|w| w[0].end_s <= w[1].start_s + 1e-9), "an actor does one task at a time");
        }
    }

    const SMALL: &str = r#"
        name = "s"
        [[task]]
        id = "a"
        human = { time_s = 10.0, cost = 0.5 }
        robot = { time_s = 5.0, cost = 0.1 }
        [[task]]
        id = "b"
        robot = { time_s = 5.0, cost = 0.1 }
        after = ["a"]
        [[task]]
        id = "c"
        human = { time_s = 4.0, cost = 0.2 }
        after = ["a"]
    "#;

    #[test]
    fn assistance_shutdown_additions_and_time_updates() {
        let job = Job::parse(SMALL, "s.toml").unwrap();
        let assist =
            Events::parse("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"assistance\"\n", "e.toml", &job).unwrap();
        let ex = run(&job, &assist, SchedulerKind::Levels);
        let a_rows: Vec<_> = ex.gantt.iter().filter(|g| g.task == "a").collect();
        let help = ex.gantt.iter().find(|g| g.task == "a-assistance").unwrap();
        assert_eq!(help.actor, Actor::Human);
        assert!(a_rows[1].start_s >= help.end_s && a_rows[1].outcome == Outcome::Finished);
        assert!(ex.unfinished.is_empty());

        let shutdown =
            Events::parse("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"shutdown\"\n", "e.toml", &job).unwrap();
        let ex = run(&job, &shutdown, SchedulerKind::Levels);
        assert_eq!(ex.unfinished, ["b"], "only the robot could do b");
        assert!(ex.gantt.iter().filter(|g| g.start_s >= 1.0).all(|g| g.actor == Actor::Human));

        let changes = Events::parse(
            "[[add]]\nat_s = 2.0\ntask = { id = \"d\", human = { time_s = 3.0, cost = 0.1 }, after = [\"a\"] }\n[[time_update]]\nat_s = 2.0\ntask = \"c\"\nactor = \"human\"\ntime_s = 9.0\n",
            "e.toml",
            &job,
        )
        .unwrap();
        let ex = run(&job, &changes, SchedulerKind::Baseline);
        assert_eq!(ex.plans.len(), 2);
        let cause = ex.plans[1].cause_text();
        assert!(cause.contains("task d added") && cause.contains("task c"), "{cause}");
        let c = ex.gantt.iter().find(|g| g.task == "c").unwrap();
        assert!((c.end_s - c.start_s - 9.0).abs() < 1e-9);
        assert!(ex.gantt.iter().any(|g| g.task == "d"));
    }

    #[test]
    fn bad_events_are_named() {
        let job = Job::parse(SMALL, "s.toml").unwrap();
        for (text, needle) in [
            ("[[failure]]\ntask = \"zz\"\nat_s = 1.0\npolicy = \"shutdown\"\n", "failure 1: unknown task id \"zz\""),
            ("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"explode\"\n", "policy: expected recovery"),
            ("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"recovery\"\n", "needs recovery"),
            ("[[duration]]\ntask = \"a\"\ntime_s = -1.0\n", "duration 1: time_s"),
            ("[[nonsense]]\n", "e.toml"),
        ] {
            let e = Events::parse(text, "e.toml", &job).unwrap_err().to_string();
            assert!(e.contains(needle), "{e:?} should contain {needle:?}");
        }
    }
}
