//! The scheduling layer (paper Sec. VI-A): the level-based task assignment of Eq. 16, the
//! dynamic scheduler of Alg. 1 that re-solves it when a task fails or the job changes, and the
//! disjunctive baseline after Lippi & Marino it is compared with.
//!
//! - [`Job`]: a DAG of tasks, each with a nominal time and a cost per actor able to do it,
//!   read from TOML and validated.
//! - [`Dag`]: topological order, depths, the longest path and the number of levels L = LP + 1.
//! - [`solve_levels`]: Eq. 16 as a MILP, the model written once for every `good_lp` backend.
//! - [`solve_baseline`]: the start-time, big-M disjunctive MILP ("disjunctive baseline after
//!   Lippi & Marino"), tightened.
//! - [`solve_literal`]: the same baseline as such models are usually written ("literal
//!   disjunctive model after Lippi & Marino"): every order binary, a big-M of 1e6; its answers
//!   are checked for overlaps and broken precedences before they are used.
//! - [`Dispatcher`]: Alg. 1 (or the baseline's sequence dispatch) as a state machine driven
//!   from outside: told when tasks end or fail and when the job changes, it re-solves what is
//!   left and says which tasks to start. A closed-loop replay drives it with observed ends.
//! - [`execute()`]: a simulated execution driving the [`Dispatcher`] with events (task
//!   durations, failures with their recovery policies, tasks added, times changed).

mod baseline;
mod check;
mod dag;
mod dispatcher;
mod error;
mod events;
mod execute;
mod job;
mod levels;
mod literal;
mod plan;
mod quality;
mod queues;
mod random;
mod record;
mod solver;

#[cfg(test)]
mod exhaustive;

pub use baseline::{SequencePlan, SequencedTask, solve_baseline};
pub use dag::Dag;
pub use dispatcher::{Assignment, DispatchInput, Dispatcher};
pub use error::ScheduleError;
pub use events::{Change, Events, Failure, FailurePolicy};
pub use execute::execute;
pub use job::{Actor, Capability, Job, QualityBound, Task};
pub use levels::{LevelPlan, solve_levels};
pub use literal::{DEFAULT_BIG_M, solve_literal};
pub use plan::{BaselineModel, Plan, SchedulerKind};
pub use random::random_job;
pub use record::{Cause, Execution, GanttRow, Outcome as TaskOutcome, Reschedule};
pub use solver::{Backend, ModelSize};
