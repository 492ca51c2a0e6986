//! The job-quality bounds on the human's tasks, as rows of a MILP: every model of the
//! scheduling layer (the levels of Eq. 16, the baseline after Lippi & Marino and its literal
//! form) writes them the same way.

use good_lp::{Constraint, Expression, constraint};

use super::Job;

/// For each bounded metric `m` of `job`, `K_m = sum_i k_mi h_i <= K_m,max` (`total`) and the
/// average over the human's tasks made linear, `sum_i (k_mi - avg) h_i <= 0` (`average`),
/// where `h_i` is the model's expression for "task `i` is the human's" (`human(i)`), appended
/// to `constraints` in the order of the metrics.
pub(super) fn push_quality_rows(job: &Job, human: impl Fn(usize) -> Expression, constraints: &mut Vec<Constraint>) {
    let n = job.tasks.len();
    for (m, b) in &job.quality_bounds {
        let k = |i: usize| job.tasks[i].quality.get(m).copied().unwrap_or(0.0);
        if let Some(total) = b.total {
            let e: Expression = (0..n).map(|i| k(i) * human(i)).sum();
            constraints.push(constraint!(e <= total));
        }
        if let Some(avg) = b.average {
            let e: Expression = (0..n).map(|i| (k(i) - avg) * human(i)).sum();
            constraints.push(constraint!(e <= 0.0));
        }
    }
}
