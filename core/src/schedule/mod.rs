//! The scheduling layer (paper Sec. VI-A): the level-based task assignment of Eq. 16, the
//! dynamic scheduler of Alg. 1 that re-solves it when a task fails or the job changes, and the
//! disjunctive baseline after Lippi & Marino it is compared with.
//!
//! - [`Job`]: a DAG of tasks, each with a nominal time and a cost per actor able to do it,
//!   read from TOML and validated.
//! - [`Dag`]: topological order, depths, the longest path and the number of levels L = LP + 1.
//! - [`solve_levels`]: Eq. 16 as a MILP, the model written once for every `good_lp` backend.
//! - [`solve_baseline`]: the start-time, big-M disjunctive MILP ("disjunctive baseline after
//!   Lippi & Marino").
//! - [`execute`]: a simulated execution driven by events (task durations, failures with their
//!   recovery policies, tasks added, times changed), in which Alg. 1 (or the baseline's
//!   sequences) dispatch the tasks and every failure or change triggers a reschedule.

mod baseline;
mod dag;
mod error;
mod events;
mod execute;
mod job;
mod levels;
mod plan;
mod random;
mod record;
mod solver;

#[cfg(test)]
mod exhaustive;

pub use baseline::{SequencePlan, SequencedTask, solve_baseline};
pub use dag::Dag;
pub use error::ScheduleError;
pub use events::{Events, FailurePolicy};
pub use execute::execute;
pub use job::{Actor, Capability, Job, QualityBound, Task};
pub use levels::{LevelPlan, solve_levels};
pub use plan::{Plan, SchedulerKind};
pub use random::random_job;
pub use record::{Cause, Execution, GanttRow, Outcome as TaskOutcome, Reschedule};
pub use solver::Backend;
