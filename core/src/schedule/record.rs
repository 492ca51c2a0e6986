//! What an execution leaves behind: the executed Gantt chart and every plan made.

use super::{Actor, Job};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Finished,
    Failed,
}

/// One executed task, a row of the Gantt chart.
#[derive(Debug, Clone, PartialEq)]
pub struct GanttRow {
    pub task: String,
    pub actor: Actor,
    /// 1-based executed level (Alg. 1); `None` for the baseline.
    pub level: Option<usize>,
    pub start_s: f64,
    pub end_s: f64,
    pub outcome: Outcome,
}

/// One plan: the nominal one at time 0, then one per reschedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Reschedule {
    pub at_s: f64,
    pub solve_ms: f64,
    pub objective: f64,
    /// The new plan's nominal makespan over the tasks left, s.
    pub makespan_s: f64,
    /// What triggered it.
    pub cause: String,
}

/// The result of [`execute`](super::execute).
#[derive(Debug, Clone, PartialEq)]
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
