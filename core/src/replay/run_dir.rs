//! Writing a run directory (`docs/run-directory.md`): the files of one scheduler's run, in the
//! schema [`summary`](super::summary) defines. The caller owns the directory (written under a
//! temporary name and renamed, [`crate::output`]); `hrc report` reads it back.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use serde::Serialize;

use super::cell::{LatencySection, PlanSection, SafetySection};
use super::summary::{GanttLine, ReplayOutput, TimelineRow};

/// The files every run directory has, in the order a report lists their hashes.
pub const RUN_FILES: [&str; 5] = ["summary.json", "timings.json", "timeline.csv", "events.jsonl", "gantt.csv"];
/// Beside them: what the run was replayed with ([`Settings`]). Run directories written before
/// it existed lack it.
pub const SETTINGS_FILE: &str = "settings.json";
/// In the directory of a run of several schedulers, beside one run directory per scheduler.
pub const COMPARE_FILE: &str = "compare.json";

/// `settings.json`: what a run was replayed with beyond its session (the cell's sections
/// after `--set`, and the replay's flags), so that a report can draw the SSM curve (Fig. 4)
/// and show the settings in which runs differ.
#[derive(Debug, Clone, Serialize)]
pub struct Settings<'a> {
    /// The MILP backend's name.
    pub solver: &'a str,
    /// One timeline row every this many ticks.
    pub timeline_every: u64,
    /// What the world does once the log is over: `stop` or `empty`.
    pub after_log: &'a str,
    pub safety: &'a SafetySection,
    pub plan: &'a PlanSection,
    pub latency: &'a LatencySection,
}

/// `settings.json` in `dir`, keys sorted at every level (the same bytes for the same settings).
pub fn write_settings(dir: &Path, settings: &Settings<'_>) -> io::Result<()> {
    let sorted = serde_json::to_value(settings)?;
    std::fs::write(dir.join(SETTINGS_FILE), serde_json::to_string_pretty(&sorted)? + "\n")
}

/// The five [`RUN_FILES`] of `o`, in `dir`.
pub fn write(dir: &Path, o: &ReplayOutput) -> io::Result<()> {
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&o.summary)? + "\n")?;
    std::fs::write(dir.join("timings.json"), serde_json::to_string_pretty(&o.timings)? + "\n")?;
    write_lines(&dir.join("timeline.csv"), &TimelineRow::HEADER, &o.timeline, timeline_row)?;
    write_lines(&dir.join("gantt.csv"), &GanttLine::HEADER, &o.gantt, gantt_row)?;
    let mut e = BufWriter::new(File::create(dir.join("events.jsonl"))?);
    for ev in &o.events {
        serde_json::to_writer(&mut e, ev)?;
        writeln!(e)?;
    }
    e.flush()
}

/// [`COMPARE_FILE`] of a run of several schedulers: each one's summary under its name.
pub fn compare_json(outputs: &[ReplayOutput]) -> serde_json::Result<String> {
    let mut map = serde_json::Map::new();
    for o in outputs {
        map.insert(o.summary.scheduler.name().to_owned(), serde_json::to_value(&o.summary)?);
    }
    serde_json::to_string_pretty(&serde_json::Value::Object(map))
}

fn write_lines<R>(
    path: &Path,
    header: &[&str],
    rows: &[R],
    row: impl Fn(&mut BufWriter<File>, &R) -> io::Result<()>,
) -> io::Result<()> {
    let mut w = BufWriter::new(File::create(path)?);
    writeln!(w, "{}", header.join(","))?;
    for r in rows {
        row(&mut w, r)?;
    }
    w.flush()
}

fn timeline_row(w: &mut BufWriter<File>, r: &TimelineRow) -> io::Result<()> {
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    writeln!(
        w,
        "{},{},{},{},{},{},{},{},{}",
        r.t_s,
        csv_text(&r.task),
        r.s,
        r.alpha,
        opt(r.v_max_mps),
        r.v_rh_mps,
        opt(r.margin_mps),
        opt(r.distance_m),
        r.stop
    )
}

fn gantt_row(w: &mut BufWriter<File>, r: &GanttLine) -> io::Result<()> {
    let outcome = r.outcome.map(|o| format!("{o:?}").to_lowercase()).unwrap_or_default();
    let level = r.level.map(|l| l.to_string()).unwrap_or_default();
    writeln!(w, "{},{},{},{level},{},{},{outcome}", r.plan, csv_text(&r.task), r.actor.name(), r.start_s, r.end_s)
}

/// A CSV field, quoted when it must be (RFC 4180).
fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_owned() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_only_when_they_must_be() {
        assert_eq!(csv_text("r1"), "r1");
        assert_eq!(csv_text("a,b"), "\"a,b\"");
        assert_eq!(csv_text("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_text("two\nlines"), "\"two\nlines\"");
    }
}
