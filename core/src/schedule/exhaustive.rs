//! Exact enumeration of both models on small jobs, independent of any MILP solver: the
//! oracle the solvers are checked against. Depth-first with bounds that never cut an optimum.

use super::{Actor, Dag, Job};

/// The optimum objective of Eq. 16 by enumeration of every (actor, level) assignment in
/// topological order, levels 1..=L with predecessors strictly below.
pub fn levels_optimum(job: &Job) -> f64 {
    let dag = Dag::new(job).unwrap();
    let n = job.tasks.len();
    let l_max = dag.levels();
    let t_max = job.t_max();
    let min_cost: Vec<f64> = job
        .tasks
        .iter()
        .map(|t| Actor::BOTH.iter().filter_map(|&a| t.capability(a)).map(|c| c.cost).fold(f64::INFINITY, f64::min))
        .collect();
    let mut rest_min = vec![0.0; n + 1];
    for k in (0..n).rev() {
        rest_min[k] = rest_min[k + 1] + min_cost[dag.order[k]];
    }
    struct S<'a> {
        job: &'a Job,
        dag: &'a Dag,
        l_max: usize,
        t_max: f64,
        rest_min: &'a [f64],
        level: Vec<usize>,
        load: Vec<[f64; 2]>,
        best: f64,
    }
    fn span(load: &[[f64; 2]]) -> f64 {
        load.iter().map(|l| l[0].max(l[1])).sum()
    }
    fn dfs(s: &mut S, k: usize, cost: f64) {
        if cost + s.rest_min[k] + span(&s.load) / s.t_max >= s.best - 1e-12 {
            return;
        }
        if k == s.dag.order.len() {
            s.best = cost + span(&s.load) / s.t_max;
            return;
        }
        let i = s.dag.order[k];
        let lo = s.dag.preds[i].iter().map(|&p| s.level[p]).max().unwrap_or(0) + 1;
        for a in Actor::BOTH {
            let Some(c) = s.job.tasks[i].capability(a).copied() else { continue };
            for l in lo..=s.l_max {
                s.level[i] = l;
                s.load[l][a as usize] += c.time_s;
                dfs(s, k + 1, cost + c.cost);
                s.load[l][a as usize] -= c.time_s;
            }
        }
    }
    let mut s = S {
        job,
        dag: &dag,
        l_max,
        t_max,
        rest_min: &rest_min,
        level: vec![0; n],
        load: vec![[0.0; 2]; l_max + 1],
        best: f64::INFINITY,
    };
    dfs(&mut s, 0, 0.0);
    s.best
}

/// The optimum objective of the disjunctive baseline: every assignment of the tasks both
/// actors can do, and for each the shortest schedule over all per-actor orders.
pub fn baseline_optimum(job: &Job) -> f64 {
    let dag = Dag::new(job).unwrap();
    let n = job.tasks.len();
    let t_max = job.t_max();
    let free: Vec<usize> = (0..n).filter(|&i| job.tasks[i].human.is_some() && job.tasks[i].robot.is_some()).collect();
    let mut best = f64::INFINITY;
    for mask in 0u32..(1 << free.len()) {
        let mut actor: Vec<Actor> =
            job.tasks.iter().map(|t| if t.human.is_some() { Actor::Human } else { Actor::Robot }).collect();
        for (b, &i) in free.iter().enumerate() {
            actor[i] = if mask >> b & 1 == 1 { Actor::Human } else { Actor::Robot };
        }
        let dur: Vec<f64> = (0..n).map(|i| job.tasks[i].capability(actor[i]).map_or(0.0, |c| c.time_s)).collect();
        let cost: f64 = (0..n).map(|i| job.tasks[i].capability(actor[i]).map_or(0.0, |c| c.cost)).sum();
        // Lower bounds: each actor's load, and the longest chain.
        let mut load = [0.0; 2];
        for i in 0..n {
            load[actor[i] as usize] += dur[i];
        }
        let mut chain = vec![0.0f64; n];
        for &i in &dag.order {
            chain[i] = dag.preds[i].iter().map(|&p| chain[p]).fold(0.0, f64::max) + dur[i];
        }
        let lb = load[0].max(load[1]).max(chain.iter().copied().fold(0.0, f64::max));
        if cost + lb / t_max >= best - 1e-12 {
            continue;
        }
        let makespan = shortest_schedule(&dag, &actor, &dur, (best - cost) * t_max);
        best = best.min(cost + makespan / t_max);
    }
    best
}

/// The shortest semi-active schedule for fixed actors, below `cap` (else `cap`): tasks are
/// appended in non-decreasing (start, index) order, which generates every semi-active
/// schedule exactly once.
fn shortest_schedule(dag: &Dag, actor: &[Actor], dur: &[f64], cap: f64) -> f64 {
    struct S<'a> {
        dag: &'a Dag,
        actor: &'a [Actor],
        dur: &'a [f64],
        end: Vec<f64>,
        placed: Vec<bool>,
        best: f64,
    }
    fn dfs(s: &mut S, count: usize, free: [f64; 2], rest: [f64; 2], last: (f64, usize), makespan: f64) {
        let lb = makespan.max(free[0] + rest[0]).max(free[1] + rest[1]);
        if lb >= s.best - 1e-12 {
            return;
        }
        let n = s.dur.len();
        if count == n {
            s.best = makespan;
            return;
        }
        for i in 0..n {
            if s.placed[i] || !s.dag.preds[i].iter().all(|&p| s.placed[p]) {
                continue;
            }
            let a = s.actor[i] as usize;
            let start = s.dag.preds[i].iter().map(|&p| s.end[p]).fold(free[a], f64::max);
            if (start, i) < last {
                continue;
            }
            s.placed[i] = true;
            s.end[i] = start + s.dur[i];
            let mut f = free;
            f[a] = s.end[i];
            let mut r = rest;
            r[a] -= s.dur[i];
            dfs(s, count + 1, f, r, (start, i), makespan.max(s.end[i]));
            s.placed[i] = false;
        }
    }
    let mut rest = [0.0; 2];
    for (i, &d) in dur.iter().enumerate() {
        rest[actor[i] as usize] += d;
    }
    let mut s = S { dag, actor, dur, end: vec![0.0; dur.len()], placed: vec![false; dur.len()], best: cap };
    dfs(&mut s, 0, [0.0; 2], rest, (f64::NEG_INFINITY, 0), 0.0);
    s.best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::random::random_job;
    use crate::schedule::{Backend, Events, Plan, SchedulerKind, execute, solve_baseline, solve_levels};

    #[test]
    fn solvers_match_the_enumeration_on_seeded_random_dags() {
        for seed in 0..42u64 {
            let n = 6 + (seed % 7) as usize;
            let job = random_job(n, seed);
            let levels = solve_levels(&job, Backend::Microlp, None).unwrap();
            let baseline = solve_baseline(&job, Backend::Microlp, None).unwrap();
            let (e16, eb) = (levels_optimum(&job), baseline_optimum(&job));
            assert!(
                (levels.objective - e16).abs() < 1e-6,
                "seed {seed}, {n} tasks: Eq. 16 {} vs enumeration {e16}",
                levels.objective
            );
            assert!(
                (baseline.objective - eb).abs() < 1e-6,
                "seed {seed}, {n} tasks: baseline {} vs enumeration {eb}",
                baseline.objective
            );
            assert!(
                baseline.objective <= levels.objective + 1e-9,
                "seed {seed}: a level schedule is a baseline schedule"
            );
            // Both plans, executed, respect precedences and capabilities.
            for kind in [SchedulerKind::Levels, SchedulerKind::Baseline] {
                let nominal = match kind {
                    SchedulerKind::Levels => Plan::Levels(levels.clone()),
                    _ => Plan::Sequence(baseline.clone()),
                };
                let ex = execute(&job, &Events::default(), kind, Backend::Microlp, nominal).unwrap();
                assert!(ex.unfinished.is_empty());
                let end = |id: &str| ex.gantt.iter().find(|g| g.task == id).unwrap().end_s;
                for g in &ex.gantt {
                    let t = &job.tasks[job.index_of(&g.task).unwrap()];
                    assert!(t.capability(g.actor).is_some(), "seed {seed}: {} given to the {}", g.task, g.actor.name());
                    for p in &t.after {
                        assert!(end(p) <= g.start_s + 1e-9, "seed {seed}: {} starts before {p} ends", g.task);
                    }
                }
                let planned = if kind == SchedulerKind::Levels { levels.makespan_s } else { baseline.makespan_s };
                assert!(
                    (ex.executed_makespan_s - planned).abs() < 1e-6,
                    "seed {seed} {}: executed {} vs planned {planned}",
                    kind.name(),
                    ex.executed_makespan_s
                );
            }
        }
    }
}
