//! The per-task table: each task of each run, nominal (the first plan) against executed, per
//! actor (Fig. 16 as numbers).

use polars::prelude::*;

use crate::{ReportError, Run};

/// Columns `run, actor, task, nominal_start_s, nominal_end_s, nominal_s, executed_start_s,
/// executed_end_s, executed_s, late_s, outcome`: times in s from the session start, `late_s`
/// the executed end after the nominal end. A task planned for one actor and executed by the
/// other (a reschedule moved it) has two rows, one with no executed times and one with no
/// nominal times. Sorted by run (in the order given), actor, then start.
pub fn per_task(runs: &[Run]) -> Result<DataFrame, ReportError> {
    let frames: Vec<LazyFrame> = runs.iter().enumerate().map(|(i, r)| run_tasks(r, i as u32)).collect();
    let all = concat(frames, UnionArgs::default())?;
    let sorted = all
        .sort(
            ["run_index", "actor", "executed_start_s", "nominal_start_s"],
            SortMultipleOptions::default().with_nulls_last(true).with_maintain_order(true),
        )
        .drop(by_name(["run_index"], true, false));
    Ok(sorted.collect()?)
}

fn run_tasks(run: &Run, index: u32) -> LazyFrame {
    let gantt = run.gantt.clone().lazy();
    let plan = |name: &str| gantt.clone().filter(col("plan").eq(lit(name)));
    let nominal = plan("nominal").select([
        col("task"),
        col("actor"),
        col("start_s").alias("nominal_start_s"),
        col("end_s").alias("nominal_end_s"),
    ]);
    let executed = plan("executed").select([
        col("task"),
        col("actor"),
        col("start_s").alias("executed_start_s"),
        col("end_s").alias("executed_end_s"),
        col("outcome"),
    ]);
    let keys = [col("task"), col("actor")];
    nominal
        .join(executed, keys.clone(), keys, JoinArgs::new(JoinType::Full).with_coalesce(JoinCoalesce::CoalesceColumns))
        .select([
            lit(index).alias("run_index"),
            lit(run.label.clone()).alias("run"),
            col("actor"),
            col("task"),
            col("nominal_start_s"),
            col("nominal_end_s"),
            (col("nominal_end_s") - col("nominal_start_s")).alias("nominal_s"),
            col("executed_start_s"),
            col("executed_end_s"),
            (col("executed_end_s") - col("executed_start_s")).alias("executed_s"),
            (col("executed_end_s") - col("nominal_end_s")).alias("late_s"),
            col("outcome"),
        ])
}
