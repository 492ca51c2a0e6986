//! Events of a simulated execution, from TOML: what happens that the nominal job does not say.

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use super::{Actor, Capability, Job, ScheduleError, Task};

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

/// Table I's "Mission assistance" and "System shutdown", the defaults of those policies.
fn default_task(id: String, name: &str, time_s: f64) -> Task {
    Task {
        id,
        name: name.into(),
        human: Some(Capability { time_s, cost: 0.1 }),
        robot: None,
        after: Vec::new(),
        quality: Default::default(),
    }
}

impl Events {
    pub fn load(path: &Path, job: &Job) -> Result<Events, ScheduleError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|source| ScheduleError::Read { file: file.clone(), source })?;
        Events::parse(&text, &file, job)
    }

    /// Parses an events file against the job it applies to; `file` names it in errors.
    pub fn parse(text: &str, file: &str, job: &Job) -> Result<Events, ScheduleError> {
        let parsed: File =
            toml::from_str(text).map_err(|e| ScheduleError::Parse { file: file.to_owned(), message: e.to_string() })?;
        let bad = |m: String| ScheduleError::Invalid(format!("{file}: {m}"));
        let mut ids: Vec<String> = job.tasks.iter().map(|t| t.id.clone()).collect();
        for a in &parsed.add {
            ids.push(a.task.id.clone());
        }
        let known = |id: &str, what: &str| {
            if ids.iter().any(|i| i == id) { Ok(()) } else { Err(bad(format!("{what}: unknown task id {id:?}"))) }
        };
        let mut events = Events::default();
        for (k, f) in parsed.failure.into_iter().enumerate() {
            let what = format!("failure {}", k + 1);
            known(&f.task, &what)?;
            if !(f.at_s.is_finite() && f.at_s >= 0.0) {
                return Err(bad(format!("{what}: at_s: expected a time >= 0 s into the task, got {}", f.at_s)));
            }
            let policy = match f.policy.as_str() {
                "recovery" => FailurePolicy::Recovery(f.recovery.ok_or_else(|| bad(format!("{what}: policy \"recovery\" needs recovery = {{ id = ..., robot = {{ time_s = ..., cost = ... }} }}")))?),
                "assistance" => FailurePolicy::Assistance(f.assistance.unwrap_or_else(|| default_task(format!("{}-assistance", f.task), "mission assistance", 100.0))),
                "shutdown" => FailurePolicy::Shutdown(f.shutdown.unwrap_or_else(|| default_task(format!("{}-shutdown", f.task), "system shutdown", 0.1))),
                other => return Err(bad(format!("{what}: policy: expected recovery, assistance or shutdown, got {other:?}"))),
            };
            let (FailurePolicy::Recovery(t) | FailurePolicy::Assistance(t) | FailurePolicy::Shutdown(t)) = &policy;
            check_task(t).map_err(|m| bad(format!("{what}: {m}")))?;
            events.failures.push(Failure { task: f.task, at_s: f.at_s, policy });
        }
        for (k, d) in parsed.duration.into_iter().enumerate() {
            let what = format!("duration {}", k + 1);
            known(&d.task, &what)?;
            if !(d.time_s.is_finite() && d.time_s > 0.0) {
                return Err(bad(format!("{what}: time_s: expected a time > 0 s, got {}", d.time_s)));
            }
            events.durations.insert((d.task, d.actor), d.time_s);
        }
        for (k, a) in parsed.add.into_iter().enumerate() {
            let what = format!("add {}", k + 1);
            if !(a.at_s.is_finite() && a.at_s >= 0.0) {
                return Err(bad(format!("{what}: at_s: expected a time >= 0 s, got {}", a.at_s)));
            }
            check_task(&a.task).map_err(|m| bad(format!("{what}: {m}")))?;
            for p in &a.task.after {
                known(p, &format!("{what}: after"))?;
            }
            events.changes.push((a.at_s, Change::Add(a.task)));
        }
        for (k, u) in parsed.time_update.into_iter().enumerate() {
            let what = format!("time_update {}", k + 1);
            known(&u.task, &what)?;
            let valid = u.at_s.is_finite()
                && u.at_s >= 0.0
                && u.time_s.is_finite()
                && u.time_s > 0.0
                && u.cost.is_none_or(|c| c.is_finite() && c >= 0.0);
            if !valid {
                return Err(bad(format!("{what}: expected at_s >= 0, time_s > 0 and cost >= 0")));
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

/// A task checked on its own (its precedences aside), as [`Job::validate`] checks a job's.
pub(super) fn check_task(t: &Task) -> Result<(), String> {
    let one = Job {
        name: String::new(),
        tasks: vec![Task { after: Vec::new(), ..t.clone() }],
        quality_bounds: Default::default(),
    };
    one.validate().map_err(|e| e.to_string())
}
