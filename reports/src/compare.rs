//! The comparison table: one row per run, the figures of its `summary.json` and `timings.json`
//! beside the settings in which the runs differ.

use std::collections::{BTreeMap, BTreeSet};

use hrc_core::schedule::SchedulerKind;
use polars::prelude::*;

use crate::{ReportError, Run};

/// The scheduler as `hrc replay --scheduler` names it; the literal baseline with its model and
/// big-M in the words of `hrc schedule`, since only they tell it from the tight one.
fn scheduler_label(kind: SchedulerKind) -> String {
    match (kind.baseline_model(), kind.big_m()) {
        (Some(model), Some(big_m)) => format!("{} ({} model, big-M {big_m})", kind.name(), model.name()),
        _ => kind.name().to_owned(),
    }
}

/// One row per run, in the order given. Columns: `run`, `session`, `scheduler`, one
/// `set.<key path>` column (the JSON text of the value) per setting of `settings.json` that
/// differs between the runs, then the figures with their units in their names. Missing figures
/// (no human seen, tasks left) are null. Solve times are wall clock (`timings.json`), ms.
pub fn comparison(runs: &[Run]) -> Result<DataFrame, ReportError> {
    let text =
        |name: &str, f: &dyn Fn(&Run) -> String| Column::new(name.into(), runs.iter().map(f).collect::<Vec<_>>());
    let float =
        |name: &str, f: &dyn Fn(&Run) -> Option<f64>| Column::new(name.into(), runs.iter().map(f).collect::<Vec<_>>());
    let int = |name: &str, f: &dyn Fn(&Run) -> u64| Column::new(name.into(), runs.iter().map(f).collect::<Vec<_>>());
    let mut columns = vec![
        text("run", &|r| r.label.clone()),
        text("session", &|r| r.session_key()),
        text("scheduler", &|r| scheduler_label(r.summary.scheduler)),
    ];
    for (key, values) in differing_settings(runs) {
        columns.push(Column::new(format!("set.{key}").into(), values));
    }
    columns.extend([
        float("makespan_s", &|r| r.summary.makespan_s),
        float("nominal_makespan_s", &|r| Some(r.summary.nominal_makespan_s)),
        int("unfinished", &|r| r.summary.unfinished.len() as u64),
        int("reschedules", &|r| r.summary.reschedules.len() as u64),
        float("nominal_solve_ms", &|r| r.reschedules_ms.first().copied()),
        float("reschedule_solve_mean_ms", &|r| r.reschedule_solve_mean_ms()),
        float("reschedule_solve_max_ms", &|r| r.reschedule_solves_ms().iter().copied().reduce(f64::max)),
        int("replans", &|r| r.summary.replans.count),
        int("replans_solved", &|r| r.summary.replans.solved),
        int("tmp_fails", &|r| r.summary.replans.tmp_fails),
        int("fails", &|r| r.summary.replans.fails),
        int("late_brakes", &|r| r.summary.replans.late_brakes),
        float("min_distance_m", &|r| r.summary.safety.min_distance_m),
        float("min_margin_mps", &|r| r.summary.safety.min_margin_mps),
        int("violations", &|r| r.summary.safety.violations.count),
        float("violation_s", &|r| Some(r.summary.safety.violations.duration_s)),
        float("worst_margin_mps", &|r| Some(r.summary.safety.violations.worst_mps)),
        float("stop_s", &|r| Some(r.summary.safety.stop_s)),
        float("slowed_s", &|r| Some(r.summary.safety.slowed_s)),
        float("robot_busy_s", &|r| Some(r.summary.robot.busy_s)),
        float("robot_idle_s", &|r| Some(r.summary.robot.idle_s)),
        float("human_busy_s", &|r| Some(r.summary.human.busy_s)),
        float("human_idle_s", &|r| Some(r.summary.human.idle_s)),
    ]);
    Ok(DataFrame::new_infer_height(columns)?)
}

/// The settings (key paths into `settings.json`) whose values are not the same in every run,
/// each with its value per run (null where a run has no such setting or no settings file).
fn differing_settings(runs: &[Run]) -> BTreeMap<String, Vec<Option<String>>> {
    let flat: Vec<BTreeMap<String, String>> = runs
        .iter()
        .map(|r| {
            let mut out = BTreeMap::new();
            if let Some(s) = &r.settings {
                flatten("", s, &mut out);
            }
            out
        })
        .collect();
    let keys: BTreeSet<&String> = flat.iter().flat_map(|f| f.keys()).collect();
    keys.into_iter()
        .map(|k| (k.clone(), flat.iter().map(|f| f.get(k).cloned()).collect::<Vec<_>>()))
        .filter(|(_, values)| values.iter().any(|v| v != &values[0]))
        .collect()
}

/// Objects become dotted key paths (`safety.a_max_mps2`); anything else is one value, as JSON.
fn flatten(prefix: &str, value: &serde_json::Value, out: &mut BTreeMap<String, String>) {
    match value {
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        other => {
            out.insert(prefix.to_owned(), other.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flattens_to_key_paths() {
        let mut out = BTreeMap::new();
        flatten("", &serde_json::json!({"safety": {"a_max_mps2": 5.0, "zones": []}, "solver": "microlp"}), &mut out);
        let keys: Vec<&str> = out.keys().map(String::as_str).collect();
        assert_eq!(keys, ["safety.a_max_mps2", "safety.zones", "solver"]);
        assert_eq!(out["safety.a_max_mps2"], "5.0");
    }
}
