//! What an execution leaves behind: the executed Gantt chart and every plan made.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::{Actor, Job, ModelSize};

/// How an executed task ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Finished,
    Failed,
}

/// One executed task, a row of the Gantt chart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GanttRow {
    pub task: String,
    pub actor: Actor,
    /// 1-based executed level (Alg. 1); `None` for the baseline.
    pub level: Option<usize>,
    pub start_s: f64,
    pub end_s: f64,
    pub outcome: Outcome,
}

/// What made a plan: the start of the execution, or one failure or change of Alg. 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Cause {
    /// The plan the execution starts from.
    Nominal,
    /// A task failed (Alg. 1, line 11).
    TaskFailed { task: String, actor: Actor },
    /// A task joined the job (Alg. 1, line 14).
    TaskAdded { task: String },
    /// An actor's time for a task changed (Alg. 1, line 14).
    TimeUpdated { task: String, actor: Actor, time_s: f64 },
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Cause::Nominal => write!(f, "nominal"),
            Cause::TaskFailed { task, actor } => write!(f, "task {task} failed ({})", actor.name()),
            Cause::TaskAdded { task } => write!(f, "task {task} added"),
            Cause::TimeUpdated { task, actor, time_s } => write!(f, "task {task}: {} time {time_s} s", actor.name()),
        }
    }
}

/// One plan: the nominal one the execution starts from, then one per reschedule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reschedule {
    pub at_s: f64,
    /// Wall-clock time the solver took, ms: the one figure that is not deterministic.
    pub solve_ms: f64,
    pub objective: f64,
    /// The new plan's nominal makespan over the tasks left, s.
    pub makespan_s: f64,
    /// The MILP solved for it.
    pub model_size: ModelSize,
    /// What triggered it: everything that happened at `at_s`, in the order applied.
    pub causes: Vec<Cause>,
}

impl Reschedule {
    /// The causes as one text, `"; "`-separated (what `cause` was before it was typed).
    pub fn cause_text(&self) -> String {
        self.causes.iter().map(Cause::to_string).collect::<Vec<_>>().join("; ")
    }
}

/// The result of [`execute`](super::execute()).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Execution {
    /// When the last task finished, s.
    pub executed_makespan_s: f64,
    pub gantt: Vec<GanttRow>,
    /// The nominal plan first, then every reschedule.
    pub plans: Vec<Reschedule>,
    /// Tasks that could not be done (after a shutdown, tasks the human cannot do and what
    /// depends on them).
    pub unfinished: Vec<String>,
    /// The job as it ended: tasks added, capabilities and times changed.
    pub job: Job,
}
