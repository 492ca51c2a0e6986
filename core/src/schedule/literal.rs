//! The literal disjunctive model after Lippi & Marino: the baseline written the way this family
//! of start-time models is usually written, without the tightening of
//! [`solve_baseline`](super::solve_baseline). It is what the paper's 31.6 s reschedule (CBC)
//! compares Eq. 16 with; the Lippi & Marino text is not available here, so the choices below
//! are ours.

use std::time::Instant;

use good_lp::{Expression, ProblemVariables, Variable, constraint, variable};

use super::check::{TOLERANCE_S, verify_sequences};
use super::quality::push_quality_rows;
use super::solver::{Milp, solve};
use super::{Actor, Backend, Dag, Job, ScheduleError, SequencePlan, SequencedTask};

/// The big-M of the literal model unless told otherwise, as such models commonly use.
pub const DEFAULT_BIG_M: f64 = 1e6;

/// Solves the literal disjunctive model after Lippi & Marino for `job` with big-M `big_m`:
///
/// `min sum_{i,a} w_ai y_ai + C / t_max` subject to
/// - `sum_a y_ai = 1` for every task `i`;
/// - `F_i = S_i + sum_a t_ai y_ai`, `S_i >= 0`;
/// - `S_j >= F_i` for every precedence `i -> j`;
/// - for every actor `a` and every pair `i < j` that `a` can both do, an order binary `o_aij`
///   (1: `i` first) and two rows
///   `F_i <= S_j + M (1 - o_aij) + M (2 - y_ai - y_aj)`,
///   `F_j <= S_i + M o_aij + M (2 - y_ai - y_aj)`;
/// - `C >= F_i` for every task; the job-quality bounds of Eq. 16 on the human's tasks.
///
/// # Modelling choices
///
/// 1. Assignment: a binary `y_ai` for every task and every actor able to do it, both of them
///    when both can (not `y_iR = 1 - y_iH`), summing to 1. An actor unable to do a task has no
///    binary; the paper's time of 9999 for it excludes it as well.
/// 2. Order: one binary per actor and per pair `i < j` whether or not a precedence orders the
///    pair (the precedence rows and the order rows then agree only for one value of it), and
///    not shared between the actors. Pairs an actor cannot both do get none for that actor:
///    both rows would hold for any value, and a presolve removes them.
/// 3. Start `S_i` and finish `F_i` times, the finish tied to the start by an equality row.
/// 4. Precedences on start and finish times, the job's direct precedences only (no transitive
///    closure, no longest-path bounds on `S_i`).
/// 5. The makespan `C` above every finish; objective cost + `C / t_max` as Eq. 16 and the
///    tight model; the same quality bounds.
/// 6. `M` a parameter ([`DEFAULT_BIG_M`] = 1e6), not derived from the job. A value below the
///    job's horizon [`Job::horizon_s`] is refused: a row meant to be slack could then bind and
///    cut the optimum.
/// 7. No symmetry breaking, valid inequalities, branching priorities or starting solution; the
///    solver's defaults.
///
/// # What a loose big-M does
///
/// To the LP relaxation: both rows of an order binary are slack as soon as
/// `M (2 - y_ai - y_aj) >= H` (`H` the horizon), i.e. when the two assignment binaries are
/// together `H / M` short of 1 (1e-4 for a 100 s job at M = 1e6), and with both at 1 an order
/// binary at 1/2 relaxes both rows by `M / 2`. The relaxation is then the precedence-only bound
/// (the longest chain, every task at its cheapest actor) and stays there until branching has
/// fixed nearly every binary, so branch and bound enumerates orders; at `M = H` the rows bite at
/// fractional values `M / H` times larger.
///
/// To the integrality tolerance: a solver accepts a binary within its tolerance `eps` of 0 or 1
/// (1e-6 by default for both CBC's `integerTolerance` and HiGHS's `mip_feasibility_tolerance`). In a
/// big-M row that binary moves the right-hand side by `eps M`: 1e-6 at M = 1e6 is 1 s, enough
/// for two tasks to overlap by 1 s on an actor, or for a task to start 1 s before its
/// predecessor ends, in a solution the solver calls optimal; the same goes for the rows'
/// feasibility tolerance, scaled by the coefficients of size `M`.
///
/// The guard: the binaries are rounded; the solver's own times are checked against the rounded
/// binaries (durations, precedences, no overlap on an actor, makespan) to 1e-6 s; the schedule is
/// then rebuilt from the rounded order alone (each task as early as its actor's previous task and
/// its predecessors allow) and checked again (every task once on an able actor, no overlap,
/// precedences met). Any violation is a [`ScheduleError::Rejected`] naming the tasks, the amount,
/// how far the binaries were from 0/1 and the row shift that allows, never a schedule.
pub fn solve_literal(
    job: &Job,
    big_m: f64,
    backend: Backend,
    limit_s: Option<f64>,
) -> Result<SequencePlan, ScheduleError> {
    let dag = Dag::new(job)?;
    let n = job.tasks.len();
    let t_max = job.t_max();
    let horizon = job.horizon_s();
    if !(big_m.is_finite() && big_m > 0.0) {
        return Err(ScheduleError::Invalid(format!("big-M: expected a finite number > 0, got {big_m}")));
    }
    if big_m < horizon {
        return Err(ScheduleError::Invalid(format!(
            "big-M {big_m} is below the horizon of job {:?}, {horizon} s (the sum of each task's longest time): \
             a non-overlap row meant to be slack could bind and cut the optimum; use at least {horizon}",
            job.name
        )));
    }
    let mut vars = ProblemVariables::new();
    let y: Vec<[Option<Variable>; 2]> =
        job.tasks.iter().map(|t| Actor::BOTH.map(|a| t.capability(a).map(|_| vars.add(variable().binary())))).collect();
    let s: Vec<Variable> = (0..n).map(|_| vars.add(variable().min(0.0))).collect();
    let f: Vec<Variable> = (0..n).map(|_| vars.add(variable().min(0.0))).collect();
    let c = vars.add(variable().min(0.0));
    let mut objective: Expression = c * (1.0 / t_max);
    let mut constraints = Vec::new();
    for (i, t) in job.tasks.iter().enumerate() {
        let mut once = Expression::default();
        let mut duration = Expression::default();
        for a in Actor::BOTH {
            if let (Some(v), Some(cap)) = (y[i][a as usize], t.capability(a)) {
                objective += cap.cost * v;
                once += v;
                duration += cap.time_s * v;
            }
        }
        constraints.push(constraint!(once == 1.0));
        constraints.push(constraint!(f[i] == s[i] + duration));
        constraints.push(constraint!(f[i] <= c));
    }
    for (j, preds) in dag.preds.iter().enumerate() {
        for &i in preds {
            constraints.push(constraint!(s[j] >= f[i]));
        }
    }
    // (actor, i, j, o_aij)
    let mut order: Vec<(Actor, usize, usize, Variable)> = Vec::new();
    for a in Actor::BOTH {
        for i in 0..n {
            for j in i + 1..n {
                let (Some(yi), Some(yj)) = (y[i][a as usize], y[j][a as usize]) else { continue };
                let o = vars.add(variable().binary());
                let apart = big_m * (2.0 - yi - yj);
                constraints.push(constraint!(f[i] <= s[j] + big_m * (1.0 - o) + apart.clone()));
                constraints.push(constraint!(f[j] <= s[i] + big_m * o + apart));
                order.push((a, i, j, o));
            }
        }
    }
    let human = |i: usize| y[i][Actor::Human as usize].map_or_else(Expression::default, Expression::from);
    push_quality_rows(job, human, &mut constraints);
    let y_vars: Vec<(usize, Actor, Variable)> = y
        .iter()
        .enumerate()
        .flat_map(|(i, ya)| Actor::BOTH.into_iter().filter_map(move |a| ya[a as usize].map(|v| (i, a, v))))
        .collect();
    let mut read: Vec<Variable> = y_vars.iter().map(|&(_, _, v)| v).collect();
    read.extend(order.iter().map(|&(_, _, _, o)| o));
    read.extend(&s);
    read.extend(&f);
    read.push(c);
    let milp = Milp { vars, objective, constraints };
    let model_size = milp.size();
    let start = Instant::now();
    let values = solve(milp, backend, &read, limit_s)?;
    let solve_ms = start.elapsed().as_secs_f64() * 1e3;

    let (y_val, rest) = values.split_at(y_vars.len());
    let (o_val, rest) = rest.split_at(order.len());
    let (s_val, rest) = rest.split_at(n);
    let (f_val, c_val) = (&rest[..n], rest[n]);
    let raw = Raw {
        y: y_vars.iter().map(|&(i, a, _)| (i, a)).collect(),
        y_val,
        order: order.iter().map(|&(a, i, j, _)| (a, i, j)).collect(),
        o_val,
        s: s_val,
        f: f_val,
        c: c_val,
    };
    let plan = raw.round(job, &dag, big_m, backend)?;
    let cost: f64 = Actor::BOTH
        .iter()
        .flat_map(|&a| plan[a as usize].iter().map(move |t| job.tasks[t.task].capability(a).map_or(0.0, |c| c.cost)))
        .sum();
    let makespan_s = plan.iter().flatten().map(|t| t.end_s).fold(0.0, f64::max);
    let [human, robot] = plan;
    let plan =
        SequencePlan { human, robot, objective: cost + makespan_s / t_max, makespan_s, solve_ms, backend, model_size };
    verify_sequences(job, &dag, &plan, "literal")?;
    Ok(plan)
}

/// The solver's values of the literal model: the assignment binaries `(task, actor)` and the
/// order binaries `(actor, i, j)` with their values, the start and finish times, the makespan.
struct Raw<'a> {
    y: Vec<(usize, Actor)>,
    y_val: &'a [f64],
    order: Vec<(Actor, usize, usize)>,
    o_val: &'a [f64],
    s: &'a [f64],
    f: &'a [f64],
    c: f64,
}

impl Raw<'_> {
    /// Rounds the binaries, checks the solver's times against them and rebuilds the schedule
    /// from the rounded order: each actor's tasks in that order, each task as early as its
    /// actor's previous task and its predecessors allow.
    fn round(
        &self,
        job: &Job,
        dag: &Dag,
        big_m: f64,
        backend: Backend,
    ) -> Result<[Vec<SequencedTask>; 2], ScheduleError> {
        let n = job.tasks.len();
        let id = |i: usize| job.tasks[i].id.as_str();
        let off = self.y_val.iter().chain(self.o_val).map(|&v| v.min(1.0 - v).abs()).fold(0.0, f64::max);
        let reject = |what: String| {
            ScheduleError::Rejected(format!(
                "literal model ({}): {what}; its binaries are up to {off:.1e} from 0/1, which at big-M {big_m} \
                 moves a row by up to {:.3} s: use a smaller --big-m (the horizon, {} s, is enough)",
                backend.name(),
                off * big_m,
                job.horizon_s()
            ))
        };
        let mut actor: Vec<Option<Actor>> = vec![None; n];
        for (&(i, a), &v) in self.y.iter().zip(self.y_val) {
            if v > 0.5
                && let Some(b) = actor[i].replace(a)
            {
                return Err(reject(format!("task {} is assigned to the {} and the {}", id(i), b.name(), a.name())));
            }
        }
        let actor: Vec<Actor> = actor
            .iter()
            .enumerate()
            .map(|(i, a)| a.ok_or_else(|| reject(format!("task {} is assigned to no actor", id(i)))))
            .collect::<Result<_, _>>()?;
        let duration: Vec<f64> = (0..n).map(|i| job.tasks[i].capability(actor[i]).map_or(0.0, |c| c.time_s)).collect();
        // The solver's own times against the rounded binaries.
        for i in 0..n {
            let lasts = self.f[i] - self.s[i];
            if (lasts - duration[i]).abs() > TOLERANCE_S {
                return Err(reject(format!(
                    "task {} lasts {lasts} s in the solution, {} s on the {}",
                    id(i),
                    duration[i],
                    actor[i].name()
                )));
            }
            if self.f[i] > self.c + TOLERANCE_S {
                return Err(reject(format!("task {} ends {} s after the makespan", id(i), self.f[i] - self.c)));
            }
        }
        for (j, preds) in dag.preds.iter().enumerate() {
            for &i in preds {
                if self.s[j] < self.f[i] - TOLERANCE_S {
                    let by = self.f[i] - self.s[j];
                    return Err(reject(format!("task {} starts {by} s before {} ends", id(j), id(i))));
                }
            }
        }
        // before[a][k]: tasks of actor a that the rounded order puts before its k-th task.
        let mut first: Vec<Vec<(usize, usize)>> = vec![Vec::new(); 2];
        for (&(a, i, j), &o) in self.order.iter().zip(self.o_val) {
            if actor[i] != a || actor[j] != a {
                continue;
            }
            let (p, q) = if o > 0.5 { (i, j) } else { (j, i) };
            if self.s[q] < self.f[p] - TOLERANCE_S {
                return Err(reject(format!(
                    "tasks {} and {} overlap by {} s on the {}",
                    id(p),
                    id(q),
                    self.f[p] - self.s[q],
                    a.name()
                )));
            }
            first[a as usize].push((p, q));
        }
        // Each actor's sequence: its tasks by the number of its tasks ordered before them; a
        // consistent order gives every task a different count.
        let mut seq: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
        for a in Actor::BOTH {
            let mine: Vec<usize> = (0..n).filter(|&i| actor[i] == a).collect();
            let mut rank = vec![0usize; n];
            for &(_, q) in &first[a as usize] {
                rank[q] += 1;
            }
            let mut by_rank = mine.clone();
            by_rank.sort_by_key(|&i| (rank[i], i));
            if by_rank.iter().enumerate().any(|(k, &i)| rank[i] != k) {
                return Err(reject(format!("the order binaries of the {} do not round to one order", a.name())));
            }
            seq[a as usize] = by_rank;
        }
        // Earliest times over precedences and sequence arcs, by Kahn's algorithm.
        let mut arcs: Vec<Vec<usize>> = dag.succs.clone();
        let mut indegree: Vec<usize> = dag.preds.iter().map(Vec::len).collect();
        for sq in &seq {
            for w in sq.windows(2) {
                arcs[w[0]].push(w[1]);
                indegree[w[1]] += 1;
            }
        }
        let mut ready: Vec<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
        let mut start = vec![0.0f64; n];
        let mut placed = 0;
        while let Some(i) = ready.pop() {
            placed += 1;
            for &j in &arcs[i] {
                start[j] = start[j].max(start[i] + duration[i]);
                indegree[j] -= 1;
                if indegree[j] == 0 {
                    ready.push(j);
                }
            }
        }
        if placed < n {
            return Err(reject("the rounded order contradicts a precedence".into()));
        }
        Ok(seq.map(|sq| {
            sq.into_iter()
                .map(|i| SequencedTask { task: i, start_s: start[i], end_s: start[i] + duration[i] })
                .collect()
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::exhaustive::baseline_optimum;
    use crate::schedule::{Events, ModelSize, Plan, SchedulerKind, execute, random_job, solve_baseline, solve_levels};
    use std::path::Path;

    /// a (both actors), b (both, after a), c (the human only).
    const THREE: &str = r#"
        name = "three"
        [[task]]
        id = "a"
        human = { time_s = 4.0, cost = 0.5 }
        robot = { time_s = 5.0, cost = 0.2 }
        [[task]]
        id = "b"
        human = { time_s = 3.0, cost = 0.4 }
        robot = { time_s = 6.0, cost = 0.3 }
        after = ["a"]
        [[task]]
        id = "c"
        human = { time_s = 2.0, cost = 0.1 }
    "#;

    /// No two tasks of an actor overlap, counted pair by pair (not through the checker).
    fn assert_no_overlap(plan: &SequencePlan, what: &str) {
        for a in Actor::BOTH {
            let seq = plan.sequence(a);
            for (k, p) in seq.iter().enumerate() {
                for q in &seq[k + 1..] {
                    let overlap = p.end_s.min(q.end_s) - p.start_s.max(q.start_s);
                    assert!(overlap <= 1e-9, "{what}: tasks {} and {} overlap by {overlap} s", p.task, q.task);
                }
            }
        }
    }

    #[test]
    fn model_sizes_match_a_count_by_hand() {
        let job = Job::parse(THREE, "three.toml").unwrap();
        // Literal: binaries y_aH y_aR y_bH y_bR y_cH (5) and o_H(a,b) o_H(a,c) o_H(b,c) o_R(a,b)
        // (4; o_H(a,b) and o_R(a,b) although a precedence orders a and b) = 9; continuous
        // S_a S_b S_c F_a F_b F_c C = 7; rows: 3 assignment + 3 finish (F = S + d) + 3 makespan
        // + 1 precedence (S_b >= F_a) + 2 per order binary (8) = 18.
        let literal = solve_literal(&job, DEFAULT_BIG_M, Backend::Microlp, None).unwrap();
        assert_eq!(literal.model_size, ModelSize { binaries: 9, continuous: 7, rows: 18 });
        // Tight: binaries y_aH y_bH (2; y_cH is the constant 1) and one shared order binary per
        // pair no precedence orders and one actor can both do, (a,c) and (b,c) (2) = 4;
        // continuous S_a S_b S_c C = 4; rows: 3 makespan + 1 precedence + 2 per order binary
        // (one actor in common each: 4) = 8.
        let tight = solve_baseline(&job, Backend::Microlp, None).unwrap();
        assert_eq!(tight.model_size, ModelSize { binaries: 4, continuous: 4, rows: 8 });
        // Eq. 16: LP = 2 (a -> b), L = 3 levels; windows a 1..2, b 2..3, c 1..3; binaries
        // x_a: 2 actors x 2 levels, x_b: 2 x 2, x_c: 1 x 3 = 11; continuous c_1 c_2 c_3 = 3;
        // rows: 3 once + 6 loads (both actors have a task that can be on each level) + 1
        // precedence = 10.
        let levels = solve_levels(&job, Backend::Microlp, None).unwrap();
        assert_eq!(levels.model_size, ModelSize { binaries: 11, continuous: 3, rows: 10 });
        // And the same optimum: a by the robot (0.2), then b by the human (0.4), c by the
        // human in parallel with a: 0.7 + 8 / 6.
        for p in [&literal, &tight] {
            assert!((p.objective - (0.7 + 8.0 / 6.0)).abs() < 1e-9, "{p:?}");
            assert_no_overlap(p, "three");
        }
    }

    #[test]
    fn same_optimum_as_the_tight_model_and_the_enumeration_on_seeded_random_jobs() {
        for seed in 0..48u64 {
            let n = 4 + (seed % 3) as usize;
            let job = random_job(n, seed);
            let tight = solve_baseline(&job, Backend::Microlp, None).unwrap();
            let exact = baseline_optimum(&job);
            for big_m in [DEFAULT_BIG_M, job.horizon_s()] {
                let what = format!("seed {seed}, {n} tasks, big-M {big_m}");
                let literal = solve_literal(&job, big_m, Backend::Microlp, None).unwrap();
                assert!((literal.objective - tight.objective).abs() < 1e-6, "{what}: {literal:?} vs tight {tight:?}");
                assert!(
                    (literal.objective - exact).abs() < 1e-6,
                    "{what}: {} vs enumeration {exact}",
                    literal.objective
                );
                assert_no_overlap(&literal, &what);
                // Executed as planned, precedences met.
                let kind = SchedulerKind::BaselineLiteral { big_m };
                let ex =
                    execute(&job, &Events::default(), kind, Backend::Microlp, Plan::Sequence(literal.clone())).unwrap();
                assert!((ex.executed_makespan_s - literal.makespan_s).abs() < 1e-6, "{what}");
                let end = |id: &str| ex.gantt.iter().find(|g| g.task == id).unwrap().end_s;
                for g in &ex.gantt {
                    for p in &job.tasks[job.index_of(&g.task).unwrap()].after {
                        assert!(end(p) <= g.start_s + 1e-9, "{what}: {} starts before {p} ends", g.task);
                    }
                }
            }
        }
    }

    #[test]
    fn a_binary_off_by_its_tolerance_is_refused_not_used() {
        let job = Job::parse(THREE, "three.toml").unwrap();
        let dag = Dag::new(&job).unwrap();
        // All on the human: a [0, 4], c [3, 5], b [5, 8]. o_H(a,c) = 1 - 1e-6 says a first;
        // with M = 1e6 its row F_a <= S_c + M (1 - o) reads 4 <= 3 + 1: the solver's
        // tolerance lets c start 1 s before a ends.
        let y = vec![(0, Actor::Human), (0, Actor::Robot), (1, Actor::Human), (1, Actor::Robot), (2, Actor::Human)];
        let order = vec![(Actor::Human, 0, 1), (Actor::Human, 0, 2), (Actor::Human, 1, 2), (Actor::Robot, 0, 1)];
        let raw = |o_ac: f64, s: [f64; 3], c: f64| {
            let f = [s[0] + 4.0, s[1] + 3.0, s[2] + 2.0];
            let round = |r: &Raw| r.round(&job, &dag, 1e6, Backend::Microlp).map_err(|e| e.to_string());
            round(&Raw {
                y: y.clone(),
                y_val: &[1.0, 0.0, 1.0, 0.0, 1.0],
                order: order.clone(),
                o_val: &[1.0, o_ac, 0.0, 1.0],
                s: &s,
                f: &f,
                c,
            })
        };
        let e = raw(1.0 - 1e-6, [0.0, 5.0, 3.0], 8.0).unwrap_err();
        assert!(e.contains("literal model (microlp): tasks a and c overlap by 1 s on the human"), "{e}");
        assert!(e.contains("up to 1.0e-6 from 0/1") && e.contains("moves a row by up to 1.000 s"), "{e}");
        assert!(e.contains("the horizon, 13 s, is enough"), "{e}");
        // b before a ends.
        let e = raw(1.0, [0.0, 3.0, 6.0], 8.0).unwrap_err();
        assert!(e.contains("task b starts 1 s before a ends"), "{e}");
        // The order the binaries round to (a, c, b: o_H(b,c) = 0 puts c first), with times that
        // respect it, is accepted and rebuilt as early as it allows.
        let ok = raw(1.0, [0.0, 6.5, 4.0], 9.5).unwrap();
        let seq: Vec<(usize, f64)> = ok[0].iter().map(|t| (t.task, t.start_s)).collect();
        assert_eq!(seq, [(0, 0.0), (2, 4.0), (1, 6.0)]);
    }

    #[test]
    fn a_big_m_below_the_horizon_is_refused() {
        let job = Job::parse(THREE, "three.toml").unwrap();
        let e = solve_literal(&job, 12.0, Backend::Microlp, None).unwrap_err().to_string();
        assert!(e.contains("big-M 12 is below the horizon of job \"three\", 13 s"), "{e}");
        assert!(solve_literal(&job, 13.0, Backend::Microlp, None).is_ok());
        assert!(solve_literal(&job, f64::NAN, Backend::Microlp, None).is_err());
    }

    /// microlp finds no schedule of the literal mock-up in two minutes (it has 191 binaries
    /// with a big-M relaxation): this needs CBC or HiGHS.
    #[test]
    #[cfg_attr(
        not(any(feature = "cbc", feature = "highs")),
        ignore = "needs --features cbc or highs: microlp finds no schedule of the literal mock-up"
    )]
    fn mockup_reschedules_as_the_paper_with_the_literal_model() {
        let dataset = |name: &str| Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/jobs").join(name);
        let job = Job::load(&dataset("mockup.toml")).unwrap();
        let events = Events::load(&dataset("mockup-t3-fails.toml"), &job).unwrap();
        let kind = SchedulerKind::BaselineLiteral { big_m: DEFAULT_BIG_M };
        let backend = Backend::best();
        let nominal = Plan::solve(&job, kind, backend, None).unwrap();
        let Plan::Sequence(p) = &nominal else { panic!("a sequence plan") };
        assert_no_overlap(p, "mock-up");
        let ex = execute(&job, &events, kind, backend, nominal).unwrap();
        assert_eq!(ex.plans.len(), 2, "nominal and one reschedule");
        assert!((ex.plans[0].objective - 17.6).abs() < 1e-6, "{:?}", ex.plans[0]);
        assert!((ex.plans[0].makespan_s - 156.0).abs() < 1e-6, "{:?}", ex.plans[0]);
        let r = &ex.plans[1];
        assert!((r.objective - 11.2).abs() < 1e-6, "{r:?}");
        assert!((r.makespan_s - 108.0).abs() < 1e-6, "{r:?}");
        assert!((ex.executed_makespan_s - 176.0).abs() < 1e-6);
    }
}
