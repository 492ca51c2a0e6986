//! Jobs: the tasks of a collaboration, their actors, times, costs and precedences.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Dag, ScheduleError};
use crate::limits::{COST, Limit, TIME_S};

/// An actor's nominal or actual time for a task, s: above zero, since Alg. 1 waits for a task
/// to end, and at most a day ([`TIME_S`]), so that the MILP's horizon stays solvable.
pub(crate) const TASK_TIME_S: Limit = Limit::above(0.0, TIME_S.max, "s");

/// An actor's cost `w_ai` for a task: not negative (Eq. 16 weighs it against the makespan) and
/// at most [`COST`]'s bound.
pub(crate) const TASK_COST: Limit = Limit::closed(0.0, COST.max, "");

/// `value` inside `limit`, else the message `key: expected ..., got ...`.
pub(crate) fn in_range(limit: Limit, value: f64, key: impl FnOnce() -> String) -> Result<(), String> {
    limit.check(value).map(|_| ()).map_err(|e| format!("{}: {e}", key()))
}

/// Who does a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actor {
    Human,
    Robot,
}

impl Actor {
    pub const BOTH: [Actor; 2] = [Actor::Human, Actor::Robot];

    pub fn name(self) -> &'static str {
        match self {
            Actor::Human => "human",
            Actor::Robot => "robot",
        }
    }

    pub fn other(self) -> Actor {
        match self {
            Actor::Human => Actor::Robot,
            Actor::Robot => Actor::Human,
        }
    }
}

/// An actor's nominal time `t_ai` (s) and cost `w_ai` for a task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capability {
    pub time_s: f64,
    pub cost: f64,
}

/// One task of the job. An actor that is absent cannot do it (the paper's 9999).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    pub id: String,
    #[serde(default)]
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub human: Option<Capability>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<Capability>,
    /// Ids of the tasks that must be done before this one.
    #[serde(default)]
    pub after: Vec<String>,
    /// The human's load per job-quality metric, `k_mi`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub quality: BTreeMap<String, f64>,
}

impl Task {
    pub fn capability(&self, a: Actor) -> Option<&Capability> {
        match a {
            Actor::Human => self.human.as_ref(),
            Actor::Robot => self.robot.as_ref(),
        }
    }

    pub fn capability_mut(&mut self, a: Actor) -> &mut Option<Capability> {
        match a {
            Actor::Human => &mut self.human,
            Actor::Robot => &mut self.robot,
        }
    }

    /// Checks the task on its own (its precedences aside): an id, an actor, and every number
    /// in its range. `key` names the task in errors (`task[2] (id "T3")`, `add[0].task`).
    pub(crate) fn check(&self, key: &str) -> Result<(), String> {
        if self.id.is_empty() {
            return Err(format!("{key}.id: must not be empty"));
        }
        if self.human.is_none() && self.robot.is_none() {
            return Err(format!("{key}: no actor can do it (give human or robot)"));
        }
        for a in Actor::BOTH {
            if let Some(c) = self.capability(a) {
                in_range(TASK_TIME_S, c.time_s, || format!("{key}.{}.time_s", a.name()))?;
                in_range(TASK_COST, c.cost, || format!("{key}.{}.cost", a.name()))?;
            }
        }
        self.quality.iter().try_for_each(|(m, &k)| in_range(COST, k, || format!("{key}.quality.{m}")))
    }
}

/// How errors name the `i`-th task (from 0): `task[2] (id "T3")`.
fn task_key(i: usize, id: &str) -> String {
    if id.is_empty() { format!("task[{i}]") } else { format!("task[{i}] (id {id:?})") }
}

/// Upper bounds on a job-quality metric over the human's tasks: the total `K_m,max` and the
/// average per human task `K_m,av,max`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QualityBound {
    pub total: Option<f64>,
    pub average: Option<f64>,
}

/// A collaborative job: tasks in file order (the order breaks every tie, so results are
/// deterministic) and optional job-quality bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    pub name: String,
    #[serde(rename = "task", default)]
    pub tasks: Vec<Task>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub quality_bounds: BTreeMap<String, QualityBound>,
}

impl Job {
    /// Reads and validates a job file.
    pub fn load(path: &Path) -> Result<Job, ScheduleError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|source| ScheduleError::Read { file: file.clone(), source })?;
        Job::parse(&text, &file)
    }

    /// Parses and validates job TOML; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<Job, ScheduleError> {
        let job: Job = toml::from_str(text)
            .map_err(|e| ScheduleError::Parse { file: file.to_owned(), source: crate::TomlError::from(e) })?;
        job.validate().map_err(|e| match e {
            ScheduleError::Invalid(m) => ScheduleError::Invalid(format!("{file}: {m}")),
            ScheduleError::Cycle(m) => ScheduleError::Cycle(format!("{m} (in {file})")),
            other => other,
        })?;
        Ok(job)
    }

    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.id == id)
    }

    /// The precedence edges `(before, after)` as task indices.
    pub fn edges(&self) -> Result<Vec<(usize, usize)>, ScheduleError> {
        let index: HashMap<&str, usize> = self.tasks.iter().enumerate().map(|(i, t)| (t.id.as_str(), i)).collect();
        let mut edges = Vec::new();
        for (j, t) in self.tasks.iter().enumerate() {
            for a in &t.after {
                let &i = index.get(a.as_str()).ok_or_else(|| {
                    ScheduleError::Invalid(format!("{}.after: unknown task id {a:?}", task_key(j, &t.id)))
                })?;
                edges.push((i, j));
            }
        }
        Ok(edges)
    }

    /// `t_max` of Eq. 16: the largest nominal time over all tasks and the actors able to do
    /// them (inferred; it normalises the makespan term against the costs).
    pub fn t_max(&self) -> f64 {
        self.tasks
            .iter()
            .flat_map(|t| Actor::BOTH.into_iter().filter_map(move |a| t.capability(a)))
            .map(|c| c.time_s)
            .fold(0.0, f64::max)
    }

    /// The horizon `H`, s: the sum over the tasks of the longest time of the actors able to do
    /// them. No schedule that starts every task as early as its actor and its predecessors
    /// allow ends later, so `H` is a valid big-M for the disjunctive models.
    pub fn horizon_s(&self) -> f64 {
        self.tasks
            .iter()
            .map(|t| Actor::BOTH.iter().filter_map(|&a| t.capability(a)).map(|c| c.time_s).fold(0.0, f64::max))
            .sum()
    }

    /// Checks everything that does not need a solver. Errors name the task (`task[2] (id
    /// "T3")`, counted from 0) and the field.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        let invalid = |m: String| Err(ScheduleError::Invalid(m));
        if self.tasks.is_empty() {
            return invalid("the job has no [[task]]".into());
        }
        let mut seen = HashMap::new();
        for (i, t) in self.tasks.iter().enumerate() {
            let key = task_key(i, &t.id);
            t.check(&key).map_err(ScheduleError::Invalid)?;
            if let Some(first) = seen.insert(t.id.as_str(), i) {
                return invalid(format!("{key}: duplicate id (task[{first}] has it too)"));
            }
        }
        for (m, b) in &self.quality_bounds {
            for (name, bound) in [("total", b.total), ("average", b.average)] {
                if let Some(v) = bound {
                    in_range(COST, v, || format!("quality_bounds.{m}.{name}")).map_err(ScheduleError::Invalid)?;
                }
            }
        }
        Dag::new(self)?;
        self.check_quality_bounds()
    }

    /// Bounds no assignment can meet: the human-only tasks alone exceed a total, or push the
    /// average above its bound even with every optional low-load task given to the human.
    fn check_quality_bounds(&self) -> Result<(), ScheduleError> {
        for (m, b) in &self.quality_bounds {
            let k = |t: &Task| t.quality.get(m).copied().unwrap_or(0.0);
            let forced: Vec<&Task> = self.tasks.iter().filter(|t| t.robot.is_none()).collect();
            if let Some(total) = b.total {
                let min_total: f64 = forced.iter().map(|t| k(t)).sum::<f64>()
                    + self
                        .tasks
                        .iter()
                        .filter(|t| t.robot.is_some() && t.human.is_some())
                        .map(|t| k(t).min(0.0))
                        .sum::<f64>();
                if min_total > total + 1e-12 {
                    let ids: Vec<&str> = forced.iter().map(|t| t.id.as_str()).collect();
                    return Err(ScheduleError::Invalid(format!(
                        "quality_bounds.{m}.total = {total} cannot hold: the tasks only the human can do ({}) already load {min_total}",
                        ids.join(", ")
                    )));
                }
            }
            if let Some(avg) = b.average {
                let min_excess: f64 = forced.iter().map(|t| k(t) - avg).sum::<f64>()
                    + self
                        .tasks
                        .iter()
                        .filter(|t| t.robot.is_some() && t.human.is_some())
                        .map(|t| (k(t) - avg).min(0.0))
                        .sum::<f64>();
                if min_excess > 1e-12 {
                    return Err(ScheduleError::Invalid(format!(
                        "quality_bounds.{m}.average = {avg} cannot hold: the human-only tasks average above it whatever else the human takes"
                    )));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        crate::error_chain(&Job::parse(text, "job.toml").unwrap_err())
    }

    const OK: &str = r#"
        name = "t"
        [[task]]
        id = "a"
        human = { time_s = 2.0, cost = 0.5 }
        quality = { fatigue = 0.3 }
        [[task]]
        id = "b"
        robot = { time_s = 3.0, cost = 0.1 }
        after = ["a"]
        [quality_bounds]
        fatigue = { total = 2.0, average = 0.4 }
    "#;

    #[test]
    fn parses_the_documented_shape() {
        let j = Job::parse(OK, "job.toml").unwrap();
        assert_eq!(j.tasks.len(), 2);
        assert_eq!(j.tasks[1].after, ["a"]);
        assert_eq!(j.quality_bounds["fatigue"].average, Some(0.4));
        assert_eq!(j.t_max(), 3.0);
    }

    #[test]
    fn every_validation_error_names_the_task() {
        let dup = OK.replace("id = \"b\"", "id = \"a\"");
        assert!(err(&dup).contains("task[1] (id \"a\"): duplicate id (task[0] has it too)"), "{}", err(&dup));
        let unknown = OK.replace("after = [\"a\"]", "after = [\"zz\"]");
        assert!(err(&unknown).contains("task[1] (id \"b\").after: unknown task id \"zz\""), "{}", err(&unknown));
        let nobody = "name = \"t\"\n[[task]]\nid = \"x\"\n";
        assert!(err(nobody).contains("task[0] (id \"x\"): no actor"), "{}", err(nobody));
        let zero = OK.replace("time_s = 3.0", "time_s = 0.0");
        assert!(err(&zero).contains("task[1] (id \"b\").robot.time_s"), "{}", err(&zero));
        let negative = OK.replace("cost = 0.5", "cost = -1.0");
        assert!(err(&negative).contains("task[0] (id \"a\").human.cost"), "{}", err(&negative));
        let cycle =
            OK.replace("human = { time_s = 2.0, cost = 0.5 }", "human = { time_s = 2.0, cost = 0.5 }\nafter = [\"b\"]");
        let e = err(&cycle);
        assert!(e.contains("cycle") && e.contains("a -> b -> a") || e.contains("b -> a -> b"), "{e}");
        let tight = OK.replace("total = 2.0", "total = 0.1");
        assert!(err(&tight).contains("quality_bounds.fatigue.total"), "{}", err(&tight));
        let avg = OK.replace("average = 0.4", "average = 0.2");
        assert!(err(&avg).contains("quality_bounds.fatigue.average"), "{}", err(&avg));
        assert!(err("name = 3").starts_with("job.toml: "), "{}", err("name = 3"));
        let typo = OK.replace("time_s = 3.0", "tim_s = 3.0");
        assert!(err(&typo).contains("tim_s"), "{}", err(&typo));
    }

    /// A time of 1e308 s reached the MILP and made it infeasible, with no file named.
    #[test]
    fn every_number_is_in_its_range_named_by_file_and_key() {
        for (from, to, key, range) in [
            ("time_s = 3.0", "time_s = 1e308", "task[1] (id \"b\").robot.time_s", "(0, 86400] s"),
            ("time_s = 3.0", "time_s = inf", "task[1] (id \"b\").robot.time_s", "(0, 86400] s, got inf"),
            ("time_s = 3.0", "time_s = nan", "task[1] (id \"b\").robot.time_s", "(0, 86400] s, got NaN"),
            ("time_s = 2.0", "time_s = 86400.5", "task[0] (id \"a\").human.time_s", "(0, 86400] s, got 86400.5"),
            ("cost = 0.1", "cost = 1e7", "task[1] (id \"b\").robot.cost", "[0, 1000000], got 10000000"),
            ("cost = 0.5", "cost = -inf", "task[0] (id \"a\").human.cost", "[0, 1000000], got -inf"),
            ("fatigue = 0.3", "fatigue = 1e300", "task[0] (id \"a\").quality.fatigue", "[-1000000, 1000000]"),
            ("total = 2.0", "total = inf", "quality_bounds.fatigue.total", "[-1000000, 1000000], got inf"),
            ("average = 0.4", "average = nan", "quality_bounds.fatigue.average", "got NaN"),
        ] {
            let e = err(&OK.replace(from, to));
            assert!(e.starts_with(&format!("job.toml: {key}: expected a value in ")) && e.contains(range), "{to}: {e}");
        }
        let day = OK.replace("time_s = 3.0", "time_s = 86400.0").replace("cost = 0.1", "cost = 1e6");
        assert_eq!(Job::parse(&day, "job.toml").unwrap().t_max(), 86_400.0, "the ends are allowed");
    }

    #[test]
    fn the_bundled_jobs_parse() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let sessions =
            std::fs::read_dir(root.join("datasets/sessions")).unwrap().map(|d| d.unwrap().path().join("job.toml"));
        let jobs = ["mockup.toml", "ima-video1.toml"].map(|f| root.join("datasets/jobs").join(f));
        let files: Vec<_> = sessions.filter(|p| p.exists()).chain(jobs).collect();
        assert!(files.len() >= 7, "{files:?}");
        for f in files {
            Job::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        }
    }
}
