//! The check every sequence plan passes before it is accepted, whichever disjunctive model
//! made it: a solver's answer is data, and a big-M model can hand back a schedule that only
//! holds within the solver's tolerances (see [`solve_literal`](super::solve_literal)).

use super::{Actor, Dag, Job, ScheduleError, SequencePlan};

/// Slack allowed on every time comparison, s. The jobs' times are seconds with a few
/// decimals; a schedule off by more than this is wrong, not rounded.
pub(super) const TOLERANCE_S: f64 = 1e-6;

/// Checks that `plan` is a schedule of `job`: every task exactly once, on an actor able to do
/// it, for that actor's time; no two tasks of an actor overlapping; every precedence met; the
/// makespan the last end. Returns the first violation as [`ScheduleError::Rejected`], naming
/// `model` and the tasks.
pub(super) fn verify_sequences(job: &Job, dag: &Dag, plan: &SequencePlan, model: &str) -> Result<(), ScheduleError> {
    let reject = |m: String| Err(ScheduleError::Rejected(format!("{model} model ({}): {m}", plan.backend.name())));
    let id = |i: usize| job.tasks.get(i).map_or("?", |t| t.id.as_str());
    let n = job.tasks.len();
    let mut slot: Vec<Option<(f64, f64)>> = vec![None; n];
    for a in Actor::BOTH {
        let seq = plan.sequence(a);
        for (k, s) in seq.iter().enumerate() {
            let Some(t) = job.tasks.get(s.task) else {
                return reject(format!("task index {} outside the job", s.task));
            };
            if slot[s.task].replace((s.start_s, s.end_s)).is_some() {
                return reject(format!("task {} is scheduled twice", t.id));
            }
            let Some(c) = t.capability(a) else { return reject(format!("task {} given to the {}", t.id, a.name())) };
            if !(s.start_s >= -TOLERANCE_S && (s.end_s - s.start_s - c.time_s).abs() <= TOLERANCE_S) {
                return reject(format!(
                    "task {} runs {} s to {} s, not {} s from a time >= 0",
                    t.id, s.start_s, s.end_s, c.time_s
                ));
            }
            if let Some(prev) = k.checked_sub(1).map(|p| seq[p])
                && s.start_s < prev.end_s - TOLERANCE_S
            {
                return reject(format!(
                    "tasks {} and {} overlap by {} s on the {}",
                    id(prev.task),
                    t.id,
                    prev.end_s - s.start_s,
                    a.name()
                ));
            }
        }
    }
    if let Some(i) = slot.iter().position(Option::is_none) {
        return reject(format!("task {} is not scheduled", id(i)));
    }
    let slot: Vec<(f64, f64)> = slot.into_iter().flatten().collect();
    for (j, preds) in dag.preds.iter().enumerate() {
        for &i in preds {
            if slot[j].0 < slot[i].1 - TOLERANCE_S {
                return reject(format!("task {} starts {} s before {} ends", id(j), slot[i].1 - slot[j].0, id(i)));
            }
        }
    }
    let last = slot.iter().map(|s| s.1).fold(0.0, f64::max);
    if (last - plan.makespan_s).abs() > TOLERANCE_S {
        return reject(format!("makespan {} s, but the last task ends at {last} s", plan.makespan_s));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::{Backend, ModelSize, SequencedTask};

    const JOB: &str = r#"
        name = "c"
        [[task]]
        id = "a"
        human = { time_s = 4.0, cost = 0.1 }
        robot = { time_s = 5.0, cost = 0.2 }
        [[task]]
        id = "b"
        human = { time_s = 3.0, cost = 0.1 }
        [[task]]
        id = "c"
        robot = { time_s = 2.0, cost = 0.1 }
        after = ["a"]
    "#;

    fn plan(human: Vec<SequencedTask>, robot: Vec<SequencedTask>, makespan_s: f64) -> SequencePlan {
        SequencePlan {
            human,
            robot,
            objective: 0.0,
            makespan_s,
            solve_ms: 0.0,
            backend: Backend::Microlp,
            model_size: ModelSize::default(),
        }
    }

    fn st(task: usize, start_s: f64, end_s: f64) -> SequencedTask {
        SequencedTask { task, start_s, end_s }
    }

    #[test]
    fn overlaps_and_broken_precedences_are_refused() {
        let job = Job::parse(JOB, "c.toml").unwrap();
        let dag = Dag::new(&job).unwrap();
        let check = |p: &SequencePlan| verify_sequences(&job, &dag, p, "test").map_err(|e| e.to_string());
        let good = plan(vec![st(0, 0.0, 4.0), st(1, 4.0, 7.0)], vec![st(2, 4.0, 6.0)], 7.0);
        assert_eq!(check(&good), Ok(()));
        // One second of overlap, what a binary at 1e-6 with big-M 1e6 allows.
        let overlap = plan(vec![st(0, 0.0, 4.0), st(1, 3.0, 6.0)], vec![st(2, 4.0, 6.0)], 6.0);
        let e = check(&overlap).unwrap_err();
        assert!(e.contains("tasks a and b overlap by 1 s on the human"), "{e}");
        let early = plan(vec![st(0, 0.0, 4.0), st(1, 4.0, 7.0)], vec![st(2, 3.0, 5.0)], 7.0);
        let e = check(&early).unwrap_err();
        assert!(e.contains("task c starts 1 s before a ends"), "{e}");
        let missing = plan(vec![st(0, 0.0, 4.0)], vec![st(2, 4.0, 6.0)], 6.0);
        assert!(check(&missing).unwrap_err().contains("task b is not scheduled"));
        let wrong_actor = plan(vec![st(0, 0.0, 4.0), st(1, 4.0, 7.0), st(2, 7.0, 9.0)], vec![], 9.0);
        assert!(check(&wrong_actor).unwrap_err().contains("task c given to the human"));
        let short = plan(vec![st(0, 0.0, 3.0), st(1, 4.0, 7.0)], vec![st(2, 4.0, 6.0)], 7.0);
        assert!(check(&short).unwrap_err().contains("not 4 s"));
    }
}
