//! The tight disjunctive baseline after Lippi & Marino (RO-MAN 2021, the paper's ref. [62]): a
//! start-time MILP with big-M non-overlap per actor, tightened (order binaries only where no
//! precedence orders a pair, one per pair shared by the actors, big-M the horizon). Its text is
//! not available here; this is the model the paper map describes, with the same cost trade-off
//! as Eq. 16. The model as such models are usually written is [`solve_literal`](super::solve_literal).

use std::time::Instant;

use good_lp::{Expression, ProblemVariables, Variable, constraint, variable};

use super::check::verify_sequences;
use super::quality::push_quality_rows;
use super::solver::{Milp, ModelSize, solve};
use super::{Actor, Backend, Dag, Job, ScheduleError};

/// A task of an actor's sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencedTask {
    pub task: usize,
    pub start_s: f64,
    pub end_s: f64,
}

/// The baseline's result: each actor's ordered tasks with start times.
#[derive(Debug, Clone, PartialEq)]
pub struct SequencePlan {
    pub human: Vec<SequencedTask>,
    pub robot: Vec<SequencedTask>,
    /// `sum w_ai y_ai + makespan / t_max`.
    pub objective: f64,
    pub makespan_s: f64,
    pub solve_ms: f64,
    pub backend: Backend,
    /// The MILP handed to the solver.
    pub model_size: ModelSize,
}

impl SequencePlan {
    pub fn sequence(&self, a: Actor) -> &[SequencedTask] {
        match a {
            Actor::Human => &self.human,
            Actor::Robot => &self.robot,
        }
    }
}

/// Solves the baseline for `job`:
///
/// `min sum w_ai y_ai + C / t_max` over assignment binaries `y_ai`, start times `S_i >= 0`, the
/// makespan `C`, and an order binary `o_ij` per pair of tasks that no precedence orders and
/// that one actor could both do; with `d_i = sum_a t_ai y_ai`:
/// - `sum_a y_ai = 1`; `S_i + d_i <= S_j` for every precedence `i -> j`; `S_i + d_i <= C`;
/// - for such a pair and an actor `a` able to do both, with `M` the sum of the longest times:
///   `S_i + t_ai <= S_j + M (1 - o_ij) + M (2 - y_ai - y_aj)` and
///   `S_j + t_aj <= S_i + M o_ij + M (2 - y_ai - y_aj)`;
/// - the same job-quality bounds as Eq. 16 on the human's tasks.
///
/// The start times are then compacted (each task as early as its actor and predecessors allow,
/// in the solver's order), which never lengthens the schedule, and the result is checked (no
/// overlap on an actor, precedences met) before it is returned.
pub fn solve_baseline(job: &Job, backend: Backend, limit_s: Option<f64>) -> Result<SequencePlan, ScheduleError> {
    let dag = Dag::new(job)?;
    let n = job.tasks.len();
    let t_max = job.t_max();
    let big_m = job.horizon_s();
    let mut vars = ProblemVariables::new();
    // y_iH where both actors can do the task (y_iR = 1 - y_iH); a constant otherwise.
    let y_human: Vec<Option<Variable>> = job
        .tasks
        .iter()
        .map(|t| (t.human.is_some() && t.robot.is_some()).then(|| vars.add(variable().binary())))
        .collect();
    let y: Vec<[Option<Expression>; 2]> = job
        .tasks
        .iter()
        .zip(&y_human)
        .map(|(t, &v)| {
            let e = |a: Actor| -> Option<Expression> {
                t.capability(a)?;
                Some(match v {
                    Some(v) if a == Actor::Human => Expression::from(v),
                    Some(v) => 1.0 - v,
                    None => Expression::from(1.0),
                })
            };
            [e(Actor::Human), e(Actor::Robot)]
        })
        .collect();
    let s: Vec<Variable> = (0..n).map(|_| vars.add(variable().min(0.0))).collect();
    let c = vars.add(variable().min(0.0));
    let time = |i: usize, a: Actor| job.tasks[i].capability(a).map_or(0.0, |c| c.time_s);
    let ya = |i: usize, a: Actor| y[i][a as usize].clone();
    let duration =
        |i: usize| -> Expression { Actor::BOTH.iter().filter_map(|&a| ya(i, a).map(|e| time(i, a) * e)).sum() };
    let mut objective: Expression = c * (1.0 / t_max);
    for (i, t) in job.tasks.iter().enumerate() {
        for a in Actor::BOTH {
            if let (Some(e), Some(cap)) = (ya(i, a), t.capability(a)) {
                objective += cap.cost * e;
            }
        }
    }
    let mut constraints = Vec::new();
    for i in 0..n {
        constraints.push(constraint!(s[i] + duration(i) <= c));
        for &j in &dag.succs[i] {
            constraints.push(constraint!(s[i] + duration(i) <= s[j]));
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let common: Vec<Actor> =
                Actor::BOTH.into_iter().filter(|&a| ya(i, a).is_some() && ya(j, a).is_some()).collect();
            if common.is_empty() || dag.related(i, j) {
                continue;
            }
            let o = vars.add(variable().binary());
            for a in common {
                let (yi, yj) = (ya(i, a).unwrap_or_default(), ya(j, a).unwrap_or_default());
                let apart = big_m * (2.0 - yi.clone() - yj.clone());
                constraints.push(constraint!(s[i] + time(i, a) <= s[j] + big_m * (1.0 - o) + apart.clone()));
                constraints.push(constraint!(s[j] + time(j, a) <= s[i] + big_m * o + apart));
            }
        }
    }
    push_quality_rows(job, |i| ya(i, Actor::Human).unwrap_or_default(), &mut constraints);
    let both: Vec<(usize, Variable)> = y_human.iter().enumerate().filter_map(|(i, v)| v.map(|v| (i, v))).collect();
    let mut read: Vec<Variable> = both.iter().map(|&(_, v)| v).collect();
    read.extend(&s);
    let milp = Milp { vars, objective, constraints };
    let model_size = milp.size();
    let start = Instant::now();
    let values = solve(milp, backend, &read, limit_s)?;
    let solve_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut actor: Vec<Actor> =
        job.tasks.iter().map(|t| if t.human.is_some() { Actor::Human } else { Actor::Robot }).collect();
    for (k, &(i, _)) in both.iter().enumerate() {
        actor[i] = if values[k] > 0.5 { Actor::Human } else { Actor::Robot };
    }
    let starts = &values[both.len()..];
    let plan = compact(job, &dag, &actor, starts);
    let cost: f64 = (0..n).map(|i| job.tasks[i].capability(actor[i]).map_or(0.0, |c| c.cost)).sum();
    let plan = SequencePlan {
        objective: cost + plan.2 / t_max,
        human: plan.0,
        robot: plan.1,
        makespan_s: plan.2,
        solve_ms,
        backend,
        model_size,
    };
    verify_sequences(job, &dag, &plan, "tight")?;
    Ok(plan)
}

/// Schedules each task as early as its actor and its predecessors allow, taking tasks in the
/// order of `starts` (ties by index). Returns the two sequences and the makespan.
pub(super) fn compact(
    job: &Job,
    dag: &Dag,
    actor: &[Actor],
    starts: &[f64],
) -> (Vec<SequencedTask>, Vec<SequencedTask>, f64) {
    let n = job.tasks.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| starts[a].total_cmp(&starts[b]).then(a.cmp(&b)));
    // A precedence must come first even if the solver's times tie or are off by rounding.
    let mut placed = vec![false; n];
    let mut end = vec![0.0f64; n];
    let mut free = [0.0f64; 2];
    let mut seqs: [Vec<SequencedTask>; 2] = [Vec::new(), Vec::new()];
    let mut remaining = order;
    while !remaining.is_empty() {
        let pos = remaining.iter().position(|&i| dag.preds[i].iter().all(|&p| placed[p])).unwrap_or(0);
        let i = remaining.remove(pos);
        let a = actor[i] as usize;
        let ready = dag.preds[i].iter().map(|&p| end[p]).fold(0.0, f64::max);
        let start_s = ready.max(free[a]);
        let end_s = start_s + job.tasks[i].capability(actor[i]).map_or(0.0, |c| c.time_s);
        end[i] = end_s;
        free[a] = end_s;
        placed[i] = true;
        seqs[a].push(SequencedTask { task: i, start_s, end_s });
    }
    let makespan = end.iter().copied().fold(0.0, f64::max);
    let [h, r] = seqs;
    (h, r, makespan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn mockup_baseline_matches_eq16() {
        let job = Job::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/jobs/mockup.toml")).unwrap();
        let plan = solve_baseline(&job, Backend::best(), None).unwrap();
        assert!((plan.objective - 17.6).abs() < 1e-6, "{}", plan.objective);
        assert!((plan.makespan_s - 156.0).abs() < 1e-6);
    }
}
