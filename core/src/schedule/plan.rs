//! A plan of either model, and which model plans.

use serde::{Deserialize, Serialize};

use super::{
    Backend, Job, LevelPlan, ModelSize, ScheduleError, SequencePlan, solve_baseline, solve_levels, solve_literal,
};

/// Which model plans, and how its plan is dispatched.
///
/// The two baselines plan the same kind of schedule and are dispatched alike; they differ in
/// the MILP only. [`SchedulerKind::baseline`] makes either from a [`BaselineModel`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchedulerKind {
    /// Eq. 16 and Alg. 1: an actor takes its next task of the current level; a level ends
    /// when both actors have finished it.
    Levels,
    /// The tight disjunctive baseline ([`solve_baseline`]): each actor works through its
    /// sequence, starting a task as soon as its predecessors are done.
    Baseline,
    /// The literal disjunctive model after Lippi & Marino ([`solve_literal`]) with its big-M,
    /// dispatched as [`SchedulerKind::Baseline`].
    BaselineLiteral { big_m: f64 },
}

/// Which MILP the baseline solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineModel {
    /// Order binaries only for pairs no precedence orders, one per pair; big-M the horizon.
    #[default]
    Tight,
    /// The literal disjunctive model after Lippi & Marino.
    Literal,
}

impl BaselineModel {
    pub fn name(self) -> &'static str {
        match self {
            BaselineModel::Tight => "tight",
            BaselineModel::Literal => "literal",
        }
    }

    pub fn from_name(name: &str) -> Option<BaselineModel> {
        [BaselineModel::Tight, BaselineModel::Literal].into_iter().find(|m| m.name() == name)
    }
}

impl SchedulerKind {
    /// The baseline scheduler solving `model`; `big_m` is the literal model's (the tight
    /// model takes the horizon).
    pub fn baseline(model: BaselineModel, big_m: f64) -> SchedulerKind {
        match model {
            BaselineModel::Tight => SchedulerKind::Baseline,
            BaselineModel::Literal => SchedulerKind::BaselineLiteral { big_m },
        }
    }

    /// `levels` or `baseline` (either model): how the plan is dispatched.
    pub fn name(self) -> &'static str {
        match self {
            SchedulerKind::Levels => "levels",
            SchedulerKind::Baseline | SchedulerKind::BaselineLiteral { .. } => "baseline",
        }
    }

    /// The baseline's model; `None` for Eq. 16.
    pub fn baseline_model(self) -> Option<BaselineModel> {
        match self {
            SchedulerKind::Levels => None,
            SchedulerKind::Baseline => Some(BaselineModel::Tight),
            SchedulerKind::BaselineLiteral { .. } => Some(BaselineModel::Literal),
        }
    }

    /// The MILP solved: `eq16`, `tight` or `literal`.
    pub fn model_name(self) -> &'static str {
        self.baseline_model().map_or("eq16", BaselineModel::name)
    }

    /// The literal model's big-M.
    pub fn big_m(self) -> Option<f64> {
        match self {
            SchedulerKind::BaselineLiteral { big_m } => Some(big_m),
            _ => None,
        }
    }

    /// Whether plans are dispatched by level (Eq. 16) rather than as sequences (the baselines).
    pub fn is_levels(self) -> bool {
        self == SchedulerKind::Levels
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
            SchedulerKind::BaselineLiteral { big_m } => Plan::Sequence(solve_literal(job, big_m, backend, limit_s)?),
        })
    }

    /// `(objective, nominal makespan s, solve ms)`.
    pub fn figures(&self) -> (f64, f64, f64) {
        match self {
            Plan::Levels(p) => (p.objective, p.makespan_s, p.solve_ms),
            Plan::Sequence(p) => (p.objective, p.makespan_s, p.solve_ms),
        }
    }

    /// The size of the MILP solved.
    pub fn model_size(&self) -> ModelSize {
        match self {
            Plan::Levels(p) => p.model_size,
            Plan::Sequence(p) => p.model_size,
        }
    }
}
