//! A simulated execution of a job: [`Dispatcher`] (Alg. 1, or the baseline's sequences)
//! driven by an events file, each task lasting its nominal time (or the one the events give)
//! and the events' failures and changes happening at their times.

use std::collections::HashSet;

use super::{
    Actor, Assignment, Backend, DispatchInput, Dispatcher, Events, Execution, FailurePolicy, Job, Plan, ScheduleError,
    SchedulerKind, Task,
};

/// A task being done in the simulation: when it ends, and whether it fails then.
#[derive(Debug, Clone, Copy)]
struct Run<'e> {
    end_s: f64,
    /// The policy of the failure that ends it, if it fails.
    failure: Option<&'e FailurePolicy>,
}

/// # Example
///
/// A three-task job: the robot is faster and cheaper at `a`, which `b` (robot only) and `c`
/// (human only) follow. The Eq. 16 plan gives `a` to the robot, then runs `b` and `c` side by
/// side. When `a` fails 1 s in and the policy is a shutdown, the human shuts the robot down
/// (the added task `a-shutdown`), takes `a` over and does `c`; `b`, which only the robot can
/// do, is left undone.
///
/// ```
/// use hrc_core::schedule::{Actor, Backend, Events, Job, Plan, SchedulerKind, execute};
///
/// let job = Job::parse(
///     r#"
///     name = "small"
///     [[task]]
///     id = "a"
///     human = { time_s = 10.0, cost = 0.5 }
///     robot = { time_s = 5.0, cost = 0.1 }
///     [[task]]
///     id = "b"
///     robot = { time_s = 5.0, cost = 0.1 }
///     after = ["a"]
///     [[task]]
///     id = "c"
///     human = { time_s = 4.0, cost = 0.2 }
///     after = ["a"]
///     "#,
///     "small.toml",
/// )?;
/// let backend = Backend::best();
/// let nominal = Plan::solve(&job, SchedulerKind::Levels, backend, None)?;
/// let run = execute(&job, &Events::default(), SchedulerKind::Levels, backend, nominal.clone())?;
/// let actor = |id: &str| run.gantt.iter().find(|g| g.task == id).map(|g| g.actor);
/// assert_eq!((actor("a"), actor("b"), actor("c")), (Some(Actor::Robot), Some(Actor::Robot), Some(Actor::Human)));
/// assert_eq!(run.executed_makespan_s, 10.0);
/// assert!(run.unfinished.is_empty());
///
/// let fails = Events::parse("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"shutdown\"\n", "e.toml", &job)?;
/// let run = execute(&job, &fails, SchedulerKind::Levels, backend, nominal)?;
/// let rows: Vec<_> = run.gantt.iter().map(|g| (g.task.as_str(), g.actor)).collect();
/// assert_eq!(rows, [("a", Actor::Robot), ("a-shutdown", Actor::Human), ("a", Actor::Human), ("c", Actor::Human)]);
/// assert_eq!(run.unfinished, ["b"]);
/// # Ok::<(), hrc_core::schedule::ScheduleError>(())
/// ```
///
/// Executes `job` under `events` from time 0 until every task is done (or cannot be),
/// starting from `nominal`, a plan of the model of `kind` for the whole job.
///
/// A task lasts its duration in `events` for its actor (or for any actor), else its current
/// nominal time for that actor; a failure of `events` ends the first execution of its task
/// `at_s` into it (or at its end, if sooner). Changes happen at their times; at equal times
/// ends and failures are applied first.
pub fn execute(
    job: &Job,
    events: &Events,
    kind: SchedulerKind,
    backend: Backend,
    nominal: Plan,
) -> Result<Execution, ScheduleError> {
    let (mut dispatcher, first) = Dispatcher::new(job, kind, backend, nominal, 0.0);
    let mut running: [Option<Run>; 2] = [None, None];
    let mut started = HashSet::new();
    start(&mut running, &mut started, events, dispatcher.job(), first, 0.0);
    let mut next_change = 0;
    let mut now_s: f64 = 0.0;
    loop {
        let end_s = running.iter().flatten().map(|r| r.end_s).fold(f64::INFINITY, f64::min);
        let change_s = events.changes.get(next_change).map_or(f64::INFINITY, |c| c.0.max(now_s));
        if end_s.is_infinite() && change_s.is_infinite() {
            break;
        }
        now_s = end_s.min(change_s);
        let mut inputs = Vec::new();
        for actor in Actor::BOTH {
            let Some(run) = running[actor as usize].take_if(|r| r.end_s <= now_s) else { continue };
            inputs.push(match run.failure {
                Some(policy) => DispatchInput::Failed { actor, policy: Some(policy.clone()) },
                None => DispatchInput::Ended { actor },
            });
        }
        while let Some((_, c)) = events.changes.get(next_change).filter(|(t, _)| *t <= now_s) {
            inputs.push(DispatchInput::Changed(c.clone()));
            next_change += 1;
        }
        let assigned = dispatcher.step(now_s, inputs)?;
        start(&mut running, &mut started, events, dispatcher.job(), assigned, now_s);
    }
    Ok(dispatcher.into_execution())
}

/// Starts `assigned` at `now_s`: sets when each ends and whether it fails. `started` holds the
/// tasks executed before (a failure strikes a task's first execution only).
fn start<'e>(
    running: &mut [Option<Run<'e>>; 2],
    started: &mut HashSet<String>,
    events: &'e Events,
    job: &Job,
    assigned: Vec<Assignment>,
    now_s: f64,
) {
    for Assignment { actor, task, .. } in assigned {
        let t = job.index_of(&task).map(|i| &job.tasks[i]).expect("the dispatcher assigns tasks of its job");
        let duration_s = duration(events, t, actor);
        let first = started.insert(task);
        let failure = events.failures.iter().find(|f| f.task == t.id).filter(|_| first);
        let fail_s = failure.map(|f| f.at_s.min(duration_s));
        running[actor as usize] =
            Some(Run { end_s: now_s + fail_s.unwrap_or(duration_s), failure: failure.map(|f| &f.policy) });
    }
}

/// How long `actor` takes for `task`: the events' duration, else the nominal time.
fn duration(events: &Events, task: &Task, actor: Actor) -> f64 {
    let d = &events.durations;
    d.get(&(task.id.clone(), Some(actor)))
        .or_else(|| d.get(&(task.id.clone(), None)))
        .copied()
        .unwrap_or_else(|| task.capability(actor).map_or(0.0, |c| c.time_s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::{Cause, TaskOutcome as Outcome};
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
            (
                "[[failure]]\ntask = \"zz\"\nat_s = 1.0\npolicy = \"shutdown\"\n",
                "failure[0].task: unknown task id \"zz\"",
            ),
            ("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"explode\"\n", "policy: expected recovery"),
            ("[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"recovery\"\n", "needs recovery"),
            ("[[duration]]\ntask = \"a\"\ntime_s = -1.0\n", "duration[0].time_s"),
            ("[[nonsense]]\n", "e.toml"),
        ] {
            let e = Events::parse(text, "e.toml", &job).unwrap_err().to_string();
            assert!(e.contains(needle), "{e:?} should contain {needle:?}");
        }
    }
}
