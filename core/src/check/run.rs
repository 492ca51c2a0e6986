//! Running the replay an `expect.toml` names and comparing its summary.

use serde_json::Value;

use super::format::ExpectFile;
use super::verdict::{Row, evaluate};
use crate::replay::{AfterLog, LoadedSession, NullRecorder, ReplayConfig, ReplayError, SessionFiles};

/// Loads the session of `file` (its cell with the `set` overrides, job, events and log).
pub fn load(file: &ExpectFile) -> Result<LoadedSession, ReplayError> {
    let r = &file.replay;
    let name = file.path.parent().and_then(|d| d.file_name()).map(|n| n.to_string_lossy().into_owned());
    let files = SessionFiles {
        bag: r.bag.clone(),
        cell: r.cell.clone(),
        job: r.job.clone(),
        events: r.events.clone(),
        name: name.unwrap_or_else(|| "session".into()),
    };
    LoadedSession::load(files, &r.set)
}

/// Replays `session` with the scheduler of `file`, recording nothing: `summary.json` as a
/// JSON value. Single-threaded and deterministic.
pub fn replay(file: &ExpectFile, session: &LoadedSession) -> Result<Value, ReplayError> {
    let config = ReplayConfig {
        scheduler: file.replay.scheduler,
        // No timeline is kept (one row at the start) and no layer is timed.
        timeline_every: 1 << 40,
        profile_layers: false,
        ..ReplayConfig::default()
    };
    let out = session.replay(&config, AfterLog::Stop, &mut NullRecorder)?;
    Ok(serde_json::to_value(&out.summary).expect("a summary serializes"))
}

/// The rows of `dataset` from its `summary` (`None`: the replay did not run, every row has no
/// data), and for each entry why it did not pass. A summary with `problems` adds the data-gaps
/// row at the end.
pub fn compare(dataset: &str, file: &ExpectFile, summary: Option<&Value>) -> Vec<(Row, Option<String>)> {
    let mut rows: Vec<(Row, Option<String>)> = file
        .expects
        .iter()
        .map(|e| {
            let lookup = match summary {
                Some(s) => e.metric.lookup(s),
                None => super::metric::Lookup::NoData("the replay did not run".into()),
            };
            let (verdict, actual, why) = evaluate(e, &lookup);
            let row = Row {
                dataset: dataset.to_owned(),
                metric: e.metric.to_string(),
                expected: e.describe(),
                actual,
                verdict,
            };
            (row, why)
        })
        .collect();
    if let Some(problems) =
        summary.and_then(|s| s.get("problems")).filter(|p| p.as_array().is_some_and(|a| !a.is_empty()))
    {
        rows.push((Row::gaps(dataset, problems.clone()), Some("the log has damage: the figures have gaps".into())));
    }
    rows
}
