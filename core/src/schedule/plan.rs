//! A plan of either model, and which model plans.

use serde::Serialize;

use super::{Backend, Job, LevelPlan, ScheduleError, SequencePlan, solve_baseline, solve_levels};

/// Which model plans, and how its plan is dispatched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SchedulerKind {
    /// Eq. 16 and Alg. 1: an actor takes its next task of the current level; a level ends
    /// when both actors have finished it.
    Levels,
    /// The disjunctive baseline: each actor works through its sequence, starting a task as
    /// soon as its predecessors are done.
    Baseline,
}

impl SchedulerKind {
    pub fn name(self) -> &'static str {
        match self {
            SchedulerKind::Levels => "levels",
            SchedulerKind::Baseline => "baseline",
        }
    }
}

/// A plan of either model.
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    Levels(LevelPlan),
    Sequence(SequencePlan),
}

impl Plan {
    /// Solves the model of `kind` for `job`.
    pub fn solve(
        job: &Job,
        kind: SchedulerKind,
        backend: Backend,
        limit_s: Option<f64>,
    ) -> Result<Plan, ScheduleError> {
        Ok(match kind {
            SchedulerKind::Levels => Plan::Levels(solve_levels(job, backend, limit_s)?),
            SchedulerKind::Baseline => Plan::Sequence(solve_baseline(job, backend, limit_s)?),
        })
    }

    /// `(objective, nominal makespan s, solve ms)`.
    pub fn figures(&self) -> (f64, f64, f64) {
        match self {
            Plan::Levels(p) => (p.objective, p.makespan_s, p.solve_ms),
            Plan::Sequence(p) => (p.objective, p.makespan_s, p.solve_ms),
        }
    }
}
