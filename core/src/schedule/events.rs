//! Events of a simulated execution, from TOML: what happens that the nominal job does not say.

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use super::job::{TASK_COST, TASK_TIME_S, in_range};
use super::{Actor, Capability, Job, ScheduleError, Task};
use crate::limits::TIME_S;

/// How a failed task is recovered (Alg. 1, line 11: `setChangeJobData`).
#[derive(Debug, Clone, PartialEq)]
pub enum FailurePolicy {
    /// A recovery task joins the job with the highest priority (it precedes every remaining
    /// task) and the failed task is taken from the actor that failed it, when the other can
    /// do it (the mock-up: "move home", then T3 by the human).
    Recovery(Task),
    /// An assistance task for the human joins the job before the failed task, which is then
    /// retried (IMA: "Mission assistance", a failure the robot can undo).
    Assistance(Task),
    /// A shutdown task for the human joins the job with the highest priority and everything
    /// left goes to the human (IMA: "System shutdown", a failure the robot cannot undo).
    Shutdown(Task),
}

/// A failure: `at_s` seconds into the first execution of `task`.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    pub task: String,
    pub at_s: f64,
    pub policy: FailurePolicy,
}

/// A change of the job data at a time of the execution (Alg. 1, line 14).
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    Add(Task),
    TimeUpdate { task: String, actor: Actor, time_s: f64, cost: Option<f64> },
}

/// Everything an events file says.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Events {
    pub failures: Vec<Failure>,
    /// Actual durations different from the nominal ones, by task id and actor (`None`: any).
    pub durations: HashMap<(String, Option<Actor>), f64>,
    /// Changes with their times, in file order.
    pub changes: Vec<(f64, Change)>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    failure: Vec<FailureEntry>,
    #[serde(default)]
    duration: Vec<DurationEntry>,
    #[serde(default)]
    add: Vec<AddEntry>,
    #[serde(default)]
    time_update: Vec<TimeUpdateEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FailureEntry {
    task: String,
    at_s: f64,
    policy: String,
    recovery: Option<Task>,
    assistance: Option<Task>,
    shutdown: Option<Task>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DurationEntry {
    task: String,
    actor: Option<Actor>,
    time_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AddEntry {
    at_s: f64,
    task: Task,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TimeUpdateEntry {
    at_s: f64,
    task: String,
    actor: Actor,
    time_s: f64,
    cost: Option<f64>,
}

impl Events {
    pub fn load(path: &Path, job: &Job) -> Result<Events, ScheduleError> {
        Events::load_in_cell(path, job, &|_| true)
    }

    /// [`load`](Events::load) for a cell: `has_motions` says which tasks the cell gives the
    /// robot's motions for (its `[[robot_task]]`), and an `[[add]]` the robot may do must be
    /// one of them, as a job's task must.
    pub fn load_in_cell(path: &Path, job: &Job, has_motions: &dyn Fn(&str) -> bool) -> Result<Events, ScheduleError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|source| ScheduleError::Read { file: file.clone(), source })?;
        Events::parse_in_cell(&text, &file, job, has_motions)
    }

    /// Parses an events file against the job it applies to; `file` names it in errors.
    pub fn parse(text: &str, file: &str, job: &Job) -> Result<Events, ScheduleError> {
        Events::parse_in_cell(text, file, job, &|_| true)
    }

    /// [`parse`](Events::parse) for a cell, as [`load_in_cell`](Events::load_in_cell).
    pub fn parse_in_cell(
        text: &str,
        file: &str,
        job: &Job,
        has_motions: &dyn Fn(&str) -> bool,
    ) -> Result<Events, ScheduleError> {
        let parsed: File = toml::from_str(text)
            .map_err(|e| ScheduleError::Parse { file: file.to_owned(), source: crate::TomlError::from(e) })?;
        parsed.check(job, has_motions).map_err(|m| ScheduleError::Invalid(format!("{file}: {m}")))
    }
}

/// The ids of the tasks the job has and the events add (by `[[add]]` or a failure's policy),
/// with where each comes from: an id given twice would make the dispatcher refuse the second
/// task when it joins, mid-run.
struct Ids(HashMap<String, String>);

impl Ids {
    fn of(job: &Job) -> Ids {
        Ids(job.tasks.iter().enumerate().map(|(i, t)| (t.id.clone(), format!("task[{i}] of the job"))).collect())
    }

    fn claim(&mut self, t: &Task, key: &str) -> Result<(), String> {
        match self.0.insert(t.id.clone(), key.to_owned()) {
            Some(first) => Err(format!("{key}.id: {:?} is already the id of {first}", t.id)),
            None => Ok(()),
        }
    }
}

impl File {
    /// Every entry checked against `job`, in file order within each kind; errors name the
    /// entry and the key (`duration[0].time_s`, counted from 0).
    fn check(self, job: &Job, has_motions: &dyn Fn(&str) -> bool) -> Result<Events, String> {
        let mut targets: Vec<&str> = job.tasks.iter().map(|t| t.id.as_str()).collect();
        targets.extend(self.add.iter().map(|a| a.task.id.as_str()));
        let known = |id: &str, key: &str| {
            if targets.contains(&id) { Ok(()) } else { Err(format!("{key}: unknown task id {id:?}")) }
        };
        let mut ids = Ids::of(job);
        let mut events = Events::default();
        for (k, f) in self.failure.iter().enumerate() {
            let at = |key: &str| format!("failure[{k}].{key}");
            known(&f.task, &at("task"))?;
            if let Some(j) = self.failure[..k].iter().position(|g| g.task == f.task) {
                return Err(format!(
                    "{}: task {:?} fails already in failure[{j}] (a task fails once, in its first execution)",
                    at("task"),
                    f.task
                ));
            }
            in_range(TIME_S, f.at_s, || at("at_s"))?;
            let (policy, key) = f.policy(k)?;
            let (FailurePolicy::Recovery(t) | FailurePolicy::Assistance(t) | FailurePolicy::Shutdown(t)) = &policy;
            t.check(&key)?;
            ids.claim(t, &key)?;
            events.failures.push(Failure { task: f.task.clone(), at_s: f.at_s, policy });
        }
        for (k, d) in self.duration.into_iter().enumerate() {
            let at = |key: &str| format!("duration[{k}].{key}");
            known(&d.task, &at("task"))?;
            in_range(TASK_TIME_S, d.time_s, || at("time_s"))?;
            let actor = d.actor.map_or("any actor", Actor::name);
            if events.durations.insert((d.task.clone(), d.actor), d.time_s).is_some() {
                return Err(format!("duration[{k}]: a second duration of task {:?} for {actor}", d.task));
            }
        }
        for (k, a) in self.add.iter().enumerate() {
            let at = |key: &str| format!("add[{k}].{key}");
            in_range(TIME_S, a.at_s, || at("at_s"))?;
            a.task.check(&at("task"))?;
            ids.claim(&a.task, &at("task"))?;
            for p in &a.task.after {
                known(p, &at("task.after"))?;
            }
            // A failure's recovery needs none: the replay moves it to the pose named like it, or
            // home, or has it wait its time in place.
            if a.task.robot.is_some() && !has_motions(&a.task.id) {
                return Err(format!(
                    "{}: the robot may do task {:?}, but the cell has no [[robot_task]] with id = {:?} (remove robot, or describe its motions in the cell)",
                    at("task.robot"),
                    a.task.id,
                    a.task.id
                ));
            }
            events.changes.push((a.at_s, Change::Add(a.task.clone())));
        }
        for (k, u) in self.time_update.into_iter().enumerate() {
            let at = |key: &str| format!("time_update[{k}].{key}");
            known(&u.task, &at("task"))?;
            in_range(TIME_S, u.at_s, || at("at_s"))?;
            in_range(TASK_TIME_S, u.time_s, || at("time_s"))?;
            if let Some(c) = u.cost {
                in_range(TASK_COST, c, || at("cost"))?;
            }
            events
                .changes
                .push((u.at_s, Change::TimeUpdate { task: u.task, actor: u.actor, time_s: u.time_s, cost: u.cost }));
        }
        // Stable: equal times keep file order.
        events.changes.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(events)
    }
}

impl FailureEntry {
    /// The policy of the `k`-th failure, and the key of its task (`failure[0].recovery`, or
    /// `failure[0].policy` for a default task).
    fn policy(&self, k: usize) -> Result<(FailurePolicy, String), String> {
        let at = |key: &str| format!("failure[{k}].{key}");
        let or_default = |given: &Option<Task>, key: &str, name: &str, time_s: f64| match given {
            Some(t) => (t.clone(), at(key)),
            None => (self.default_task(key, name, time_s), at("policy")),
        };
        match self.policy.as_str() {
            "recovery" => match &self.recovery {
                Some(t) => Ok((FailurePolicy::Recovery(t.clone()), at("recovery"))),
                None => Err(format!(
                    "{}: policy \"recovery\" needs recovery = {{ id = ..., robot = {{ time_s = ..., cost = ... }} }}",
                    at("recovery")
                )),
            },
            "assistance" => {
                let (t, key) = or_default(&self.assistance, "assistance", "mission assistance", 100.0);
                Ok((FailurePolicy::Assistance(t), key))
            }
            "shutdown" => {
                let (t, key) = or_default(&self.shutdown, "shutdown", "system shutdown", 0.1);
                Ok((FailurePolicy::Shutdown(t), key))
            }
            other => Err(format!("{}: expected recovery, assistance or shutdown, got {other:?}", at("policy"))),
        }
    }

    /// Table I's "Mission assistance" and "System shutdown", the defaults of those policies.
    fn default_task(&self, suffix: &str, name: &str, time_s: f64) -> Task {
        Task {
            id: format!("{}-{suffix}", self.task),
            name: name.into(),
            human: Some(Capability { time_s, cost: 0.1 }),
            robot: None,
            after: Vec::new(),
            quality: Default::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const JOB: &str = r#"
        name = "j"
        [[task]]
        id = "a"
        human = { time_s = 2.0, cost = 0.1 }
        robot = { time_s = 3.0, cost = 0.1 }
        [[task]]
        id = "b"
        human = { time_s = 4.0, cost = 0.2 }
        after = ["a"]
    "#;

    const RECOVERY: &str = "[[failure]]\ntask = \"a\"\nat_s = 1.0\npolicy = \"recovery\"\n\
                            recovery = { id = \"home\", robot = { time_s = 3.0, cost = 0.1 } }\n";

    fn add(at_s: &str, task: &str) -> String {
        format!("[[add]]\nat_s = {at_s}\ntask = {{ {task} }}\n")
    }

    fn err(text: &str) -> String {
        let job = Job::parse(JOB, "job.toml").unwrap();
        crate::error_chain(&Events::parse(text, "e.toml", &job).unwrap_err())
    }

    fn assert_names(text: &str, key: &str, rest: &str) {
        let e = err(text);
        assert!(
            e.starts_with(&format!("e.toml: {key}: ")) && e.contains(rest),
            "{text}\n{e:?} should name {key} and {rest:?}"
        );
    }

    /// A duration of 1e10 s overflowed the replay's nanosecond clock and ended the task in one
    /// tick; 1e308 made the MILP infeasible with no file named.
    #[test]
    fn every_time_and_cost_is_in_its_range() {
        let day = "expected a value in [0, 86400] s";
        let task = "expected a value in (0, 86400] s";
        let human = "id = \"d\", human = { time_s = 1e308, cost = 0.1 }";
        let update = |at: &str, time: &str, cost: &str| {
            format!("[[time_update]]\nat_s = {at}\ntask = \"b\"\nactor = \"human\"\ntime_s = {time}\ncost = {cost}\n")
        };
        for (text, key, rest) in [
            (
                "[[duration]]\ntask = \"b\"\ntime_s = 1e10\n".to_owned(),
                "duration[0].time_s",
                format!("{task}, got 10000000000"),
            ),
            ("[[duration]]\ntask = \"b\"\ntime_s = 0.0\n".into(), "duration[0].time_s", format!("{task}, got 0")),
            (
                "[[failure]]\ntask = \"a\"\nat_s = inf\npolicy = \"shutdown\"\n".into(),
                "failure[0].at_s",
                format!("{day}, got inf"),
            ),
            (RECOVERY.replace("time_s = 3.0", "time_s = 1e308"), "failure[0].recovery.robot.time_s", task.into()),
            (add("nan", "id = \"d\", human = { time_s = 1.0, cost = 0.1 }"), "add[0].at_s", format!("{day}, got NaN")),
            (add("1.0", human), "add[0].task.human.time_s", task.into()),
            (update("-1.0", "1.0", "0.1"), "time_update[0].at_s", format!("{day}, got -1")),
            (update("1.0", "1e308", "0.1"), "time_update[0].time_s", task.into()),
            (update("1.0", "1.0", "inf"), "time_update[0].cost", "expected a value in [0, 1000000], got inf".into()),
        ] {
            assert_names(&text, key, &rest);
        }
        let job = Job::parse(JOB, "job.toml").unwrap();
        let ends = format!("[[duration]]\ntask = \"b\"\ntime_s = 86400.0\n{}", update("86400.0", "86400.0", "1e6"));
        assert_eq!(Events::parse(&ends, "e.toml", &job).unwrap().durations.len(), 1, "the ends are allowed");
    }

    /// A clashing id was accepted and refused mid-run, by the dispatcher, naming no file.
    #[test]
    fn ids_the_events_add_are_new_and_unique() {
        let d = "id = \"d\", human = { time_s = 1.0, cost = 0.1 }";
        let home = d.replace("\"d\"", "\"home\"");
        let job_id = d.replace("\"d\"", "\"a\"");
        for (text, key, rest) in [
            (add("1.0", &job_id), "add[0].task.id", "\"a\" is already the id of task[0] of the job"),
            (add("1.0", d) + &add("2.0", d), "add[1].task.id", "\"d\" is already the id of add[0].task"),
            (
                format!("{RECOVERY}{}", add("1.0", &home)),
                "add[0].task.id",
                "\"home\" is already the id of failure[0].recovery",
            ),
            (
                RECOVERY.replace("\"home\"", "\"b\""),
                "failure[0].recovery.id",
                "\"b\" is already the id of task[1] of the job",
            ),
            (
                format!("{RECOVERY}{}", RECOVERY.replace("\"home\"", "\"h2\"")),
                "failure[1].task",
                "fails already in failure[0]",
            ),
            (
                "[[duration]]\ntask = \"b\"\ntime_s = 1.0\n".repeat(2),
                "duration[1]",
                "a second duration of task \"b\" for any actor",
            ),
        ] {
            assert_names(&text, key, rest);
        }
    }

    /// The same task in job.toml is refused without its motions; from events it was done in
    /// place, the robot not moving.
    #[test]
    fn a_task_added_for_the_robot_needs_its_motions() {
        let job = Job::parse(JOB, "job.toml").unwrap();
        let text = add("1.0", "id = \"m\", robot = { time_s = 2.0, cost = 0.1 }");
        let none = |_: &str| false;
        let e = Events::parse_in_cell(&text, "e.toml", &job, &none).unwrap_err().to_string();
        assert!(e.starts_with("e.toml: add[0].task.robot: ") && e.contains("no [[robot_task]] with id = \"m\""), "{e}");
        assert!(Events::parse_in_cell(&text, "e.toml", &job, &|id| id == "m").is_ok());
        assert!(Events::parse(&text, "e.toml", &job).is_ok(), "without a cell nothing says the motions");
        let human = add("1.0", "id = \"h\", human = { time_s = 2.0, cost = 0.1 }");
        assert!(Events::parse_in_cell(&human, "e.toml", &job, &none).is_ok());
        let recovery = Events::parse_in_cell(RECOVERY, "e.toml", &job, &none).unwrap();
        assert_eq!(recovery.failures.len(), 1, "a recovery (home) needs no [[robot_task]]");
    }
}
