//! Eq. 16: the level-based task assignment.

use std::time::Instant;

use good_lp::{Expression, ProblemVariables, Variable, constraint, variable};

use super::quality::push_quality_rows;
use super::solver::{Milp, ModelSize, solve};
use super::{Actor, Backend, Dag, Job, ScheduleError};

/// The result of Eq. 16: per level, the tasks of each actor (task indices in job order).
/// Levels empty for both actors are dropped; the levels keep their order.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelPlan {
    /// `levels[l] = (human tasks, robot tasks)`.
    pub levels: Vec<(Vec<usize>, Vec<usize>)>,
    /// `sum w_ai x_ail + makespan / t_max`, recomputed from the assignment.
    pub objective: f64,
    /// Sum over levels of the busier actor's nominal time, s.
    pub makespan_s: f64,
    pub solve_ms: f64,
    pub backend: Backend,
    /// The MILP handed to the solver.
    pub model_size: ModelSize,
}

impl LevelPlan {
    /// The plan's level (0-based) of every task.
    pub fn level_of(&self, n: usize) -> Vec<Option<usize>> {
        let mut v = vec![None; n];
        for (l, (h, r)) in self.levels.iter().enumerate() {
            h.iter().chain(r).for_each(|&i| v[i] = Some(l));
        }
        v
    }
}

/// Cost and nominal makespan of a level assignment.
pub(super) fn evaluate(job: &Job, levels: &[(Vec<usize>, Vec<usize>)]) -> (f64, f64) {
    let mut cost = 0.0;
    let mut makespan = 0.0;
    for (h, r) in levels {
        let load = |tasks: &[usize], a: Actor| {
            tasks.iter().map(|&i| job.tasks[i].capability(a).map_or(0.0, |c| c.time_s)).sum::<f64>()
        };
        cost += h.iter().map(|&i| job.tasks[i].human.map_or(0.0, |c| c.cost)).sum::<f64>();
        cost += r.iter().map(|&i| job.tasks[i].robot.map_or(0.0, |c| c.cost)).sum::<f64>();
        makespan += load(h, Actor::Human).max(load(r, Actor::Robot));
    }
    (cost, makespan)
}

/// Solves Eq. 16 for `job`:
///
/// `min sum_{l,i,a} w_ai x_ail + (1/t_max) sum_l c_l` subject to: every task once; per level
/// and actor `sum_i t_ai x_ail <= c_l`; a predecessor on a lower level than its successor;
/// the job-quality bounds on the human's tasks (`K_m <= K_m,max`, and the average made linear:
/// `sum_i (k_mi - K_m,av,max) x_Hi <= 0`). L = LP + 1 levels.
///
/// Only the levels a task can take are given variables (its window: after its longest chain
/// of predecessors, early enough for its longest chain of successors); that removes no
/// feasible schedule and most of the binaries.
pub fn solve_levels(job: &Job, backend: Backend, limit_s: Option<f64>) -> Result<LevelPlan, ScheduleError> {
    let dag = Dag::new(job)?;
    let n_levels = dag.levels();
    let t_max = job.t_max();
    let mut vars = ProblemVariables::new();
    // x[i] = (actor, level, var)
    let mut x: Vec<Vec<(Actor, usize, Variable)>> = vec![Vec::new(); job.tasks.len()];
    for (i, t) in job.tasks.iter().enumerate() {
        let (lo, hi) = dag.window(i, n_levels);
        for a in Actor::BOTH {
            if t.capability(a).is_some() {
                for l in lo..=hi {
                    x[i].push((a, l, vars.add(variable().binary())));
                }
            }
        }
    }
    // c[l - 1] is c_l, the span of level l.
    let c: Vec<Variable> = (0..n_levels).map(|_| vars.add(variable().min(0.0))).collect();
    let mut objective = Expression::default();
    for (i, t) in job.tasks.iter().enumerate() {
        for &(a, _, v) in &x[i] {
            objective += t.capability(a).map_or(0.0, |c| c.cost) * v;
        }
    }
    for &cl in &c {
        objective += cl * (1.0 / t_max);
    }
    let mut constraints = Vec::new();
    for xi in &x {
        let once: Expression = xi.iter().map(|&(_, _, v)| v).sum();
        constraints.push(constraint!(once == 1.0));
    }
    for l in 1..=n_levels {
        for a in Actor::BOTH {
            let mut load = Expression::default();
            let mut any = false;
            for (i, t) in job.tasks.iter().enumerate() {
                for &(aa, ll, v) in &x[i] {
                    if aa == a && ll == l {
                        load += t.capability(a).map_or(0.0, |c| c.time_s) * v;
                        any = true;
                    }
                }
            }
            if any {
                constraints.push(constraint!(load <= c[l - 1]));
            }
        }
    }
    let level_expr = |i: usize| -> Expression { x[i].iter().map(|&(_, l, v)| l as f64 * v).sum() };
    for (j, preds) in dag.preds.iter().enumerate() {
        for &i in preds {
            constraints.push(constraint!(level_expr(i) + 1.0 <= level_expr(j)));
        }
    }
    let human_of =
        |i: usize| -> Expression { x[i].iter().filter(|(a, _, _)| *a == Actor::Human).map(|&(_, _, v)| v).sum() };
    push_quality_rows(job, human_of, &mut constraints);
    let read: Vec<Variable> = x.iter().flatten().map(|&(_, _, v)| v).collect();
    let milp = Milp { vars, objective, constraints };
    let model_size = milp.size();
    let start = Instant::now();
    let values = solve(milp, backend, &read, limit_s)?;
    let solve_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut by_level = vec![(Vec::new(), Vec::new()); n_levels + 1];
    let mut k = 0;
    for (i, xi) in x.iter().enumerate() {
        for &(a, l, _) in xi {
            if values[k] > 0.5 {
                match a {
                    Actor::Human => by_level[l].0.push(i),
                    Actor::Robot => by_level[l].1.push(i),
                }
            }
            k += 1;
        }
    }
    let levels: Vec<_> = by_level.into_iter().filter(|(h, r)| !h.is_empty() || !r.is_empty()).collect();
    let (cost, makespan_s) = evaluate(job, &levels);
    Ok(LevelPlan { levels, objective: cost + makespan_s / t_max, makespan_s, solve_ms, backend, model_size })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    pub(crate) fn mockup() -> Job {
        Job::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/jobs/mockup.toml")).unwrap()
    }

    #[test]
    fn mockup_nominal_optimum() {
        let job = mockup();
        for backend in Backend::available() {
            let plan = solve_levels(&job, backend, None).unwrap();
            assert!((plan.objective - 17.6).abs() < 1e-9, "{}: {}", backend.name(), plan.objective);
            assert!((plan.makespan_s - 156.0).abs() < 1e-9);
            // Every task once, precedences on increasing levels.
            let level = plan.level_of(job.tasks.len());
            assert!(level.iter().all(Option::is_some));
            for (i, j) in job.edges().unwrap() {
                assert!(level[i] < level[j], "{} before {}", job.tasks[i].id, job.tasks[j].id);
            }
        }
    }
}

#[cfg(test)]
mod quality_tests {
    use super::*;
    use crate::schedule::{DEFAULT_BIG_M, solve_baseline, solve_literal};

    /// Without bounds the human takes both "a" and "b" (cheaper); the fatigue bounds forbid it.
    const JOB: &str = r#"
        name = "q"
        [[task]]
        id = "a"
        human = { time_s = 5.0, cost = 0.1 }
        robot = { time_s = 5.0, cost = 3.0 }
        quality = { fatigue = 0.6 }
        [[task]]
        id = "b"
        human = { time_s = 5.0, cost = 0.1 }
        robot = { time_s = 5.0, cost = 3.0 }
        quality = { fatigue = 0.6 }
        [[task]]
        id = "c"
        human = { time_s = 5.0, cost = 0.1 }
        quality = { fatigue = 0.1 }
    "#;

    fn human_tasks_levels(job: &Job) -> usize {
        solve_levels(job, Backend::Microlp, None).unwrap().levels.iter().map(|(h, _)| h.len()).sum()
    }

    fn human_tasks_baseline(job: &Job) -> usize {
        let tight = solve_baseline(job, Backend::Microlp, None).unwrap().human.len();
        let literal = solve_literal(job, DEFAULT_BIG_M, Backend::Microlp, None).unwrap().human.len();
        assert_eq!(tight, literal, "the literal model meets the bounds as the tight one");
        tight
    }

    #[test]
    fn quality_bounds_bind_both_models() {
        let free = Job::parse(JOB, "q.toml").unwrap();
        assert_eq!(human_tasks_levels(&free), 3);
        assert_eq!(human_tasks_baseline(&free), 3);
        let total = Job::parse(&format!("{JOB}\n[quality_bounds]\nfatigue = {{ total = 1.0 }}\n"), "q.toml").unwrap();
        assert_eq!(human_tasks_levels(&total), 2, "0.6 + 0.6 + 0.1 > 1.0");
        assert_eq!(human_tasks_baseline(&total), 2);
        let average =
            Job::parse(&format!("{JOB}\n[quality_bounds]\nfatigue = {{ average = 0.35 }}\n"), "q.toml").unwrap();
        // c alone (0.1) or c with one of a, b (0.35 on average) are allowed; all three are not.
        assert_eq!(human_tasks_levels(&average), 2);
        assert_eq!(human_tasks_baseline(&average), 2);
    }
}
