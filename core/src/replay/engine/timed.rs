//! What happens to the job at a time, from the events file and the log: changes of the job
//! data, and failures the log reports.

use super::nanos;
use crate::replay::session::{TaskEvent, TaskEventKind};
use crate::schedule::{Actor, Change, Events};

/// A change of the job at a time, from the events file or the log.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Timed {
    Change(Change),
    /// The log says the robot's task failed.
    RobotFailed {
        task: String,
    },
    /// The log says the human's task failed.
    HumanFailed {
        task: String,
    },
}

/// Everything timed, in time order (ns from the session start; ties keep the events file
/// first, then the log, each in its own order). STARTED and FINISHED are not here: they say
/// when the logged human did a task (`world::logged_finish`).
pub(super) fn timed_inputs(events: &Events, logged: &[(i64, TaskEvent)], start_ns: i64) -> Vec<(i64, Timed)> {
    let mut timed: Vec<(i64, Timed)> =
        events.changes.iter().map(|(t, c)| (nanos(*t), Timed::Change(c.clone()))).collect();
    for (t, e) in logged {
        let at = t - start_ns;
        let task = e.task.clone();
        match &e.kind {
            TaskEventKind::Added(t) => timed.push((at, Timed::Change(Change::Add(t.clone())))),
            TaskEventKind::TimeUpdate { time_s } => {
                // A time without an actor cannot be applied: the job's times are per actor.
                if let Some(actor) = e.actor {
                    timed.push((at, Timed::Change(Change::TimeUpdate { task, actor, time_s: *time_s, cost: None })));
                }
            }
            TaskEventKind::Failed => match e.actor {
                Some(Actor::Robot) => timed.push((at, Timed::RobotFailed { task })),
                _ => timed.push((at, Timed::HumanFailed { task })),
            },
            TaskEventKind::Started | TaskEventKind::Finished => {}
        }
    }
    timed.sort_by_key(|(t, _)| *t);
    timed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_and_the_file_merge_in_time_order() {
        let job = crate::schedule::Job::parse(
            "name = \"j\"\n[[task]]\nid = \"a\"\nhuman = { time_s = 5.0, cost = 0.1 }\nrobot = { time_s = 3.0, cost = 0.1 }\n",
            "job.toml",
        )
        .unwrap();
        let events = Events::parse(
            "[[time_update]]\nat_s = 2.0\ntask = \"a\"\nactor = \"human\"\ntime_s = 9.0\n",
            "e.toml",
            &job,
        )
        .unwrap();
        let ev = |task: &str, actor, kind| TaskEvent { task: task.into(), actor, kind };
        let logged = vec![
            (10_500_000_000, ev("a", Some(Actor::Robot), TaskEventKind::Failed)),
            (10_000_000_000, ev("a", Some(Actor::Human), TaskEventKind::Started)),
            (13_000_000_000, ev("a", None, TaskEventKind::TimeUpdate { time_s: 4.0 })),
        ];
        let t = timed_inputs(&events, &logged, 10_000_000_000);
        assert_eq!(t.len(), 2, "STARTED and an update without an actor are not job changes: {t:?}");
        assert_eq!(t[0].0, 500_000_000);
        assert_eq!(t[0].1, Timed::RobotFailed { task: "a".into() });
        assert_eq!(t[1].0, 2_000_000_000);
    }
}
