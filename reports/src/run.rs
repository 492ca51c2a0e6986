//! One run directory of `hrc replay` (`docs/run-directory.md`), read into frames, every value it uses
//! checked ([`checks`]): a damaged or edited file is an input error naming the file and where
//! in it, never a figure of NaN.

mod checks;
mod csv_file;

use std::fs;
use std::path::{Path, PathBuf};

use hrc_core::replay::cell::SafetySection;
use hrc_core::replay::summary::Summary;
use hrc_core::safety::SsmParams;
use polars::prelude::*;
use serde::Deserialize;

use crate::ReportError;

pub use hrc_core::replay::run_dir::{RUN_FILES, SETTINGS_FILE};

/// One replay: its figures, its frames, and what it was read from.
#[derive(Debug, Clone)]
pub struct Run {
    /// Names the run in tables and legends: the directory's name (`levels`, `baseline` of a
    /// `--scheduler both` directory are prefixed with their parent's).
    pub label: String,
    pub dir: PathBuf,
    /// `summary.json`, read into the type `hrc replay` writes it from.
    pub summary: Summary,
    /// Wall-clock solve time of each reschedule, ms, the nominal plan first (`timings.json`).
    pub reschedules_ms: Vec<f64>,
    /// `timeline.csv`: one row per recorded tick, times in s from the session start.
    pub timeline: DataFrame,
    /// `events.jsonl` as columns `t_s`, `kind`, `task` (null for events of no task).
    pub events: DataFrame,
    /// `gantt.csv`: `plan,task,actor,level,start_s,end_s,outcome`.
    pub gantt: DataFrame,
    /// `settings.json`, when the run directory has it.
    pub settings: Option<serde_json::Value>,
    /// Each input file's name, size in bytes and SHA-256 (hex).
    pub inputs: Vec<InputFile>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputFile {
    pub name: String,
    pub bytes: u64,
    pub sha256: String,
}

#[derive(Debug, Deserialize)]
struct TimingsFile {
    reschedules_ms: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct EventLine {
    t_s: f64,
    kind: String,
    task: Option<String>,
}

impl Run {
    /// What makes two runs replays of the same session: the cell, the log and its start.
    pub fn session_key(&self) -> String {
        let s = &self.summary;
        format!("{} ({}, start {} ns)", s.cell, s.session.bag, s.session.start_ns)
    }

    /// Reads a run directory; every file of [`RUN_FILES`] must be there.
    pub fn load(dir: &Path, label: String) -> Result<Run, ReportError> {
        for name in RUN_FILES {
            let file = dir.join(name);
            if !file.is_file() {
                return Err(ReportError::NotARun { dir: dir.to_path_buf(), missing: file });
            }
        }
        let summary = read_json(&dir.join("summary.json"), checks::summary)?;
        let timings =
            read_json(&dir.join("timings.json"), |t: &TimingsFile| checks::reschedules_ms(&t.reschedules_ms))?;
        let settings_path = dir.join(SETTINGS_FILE);
        let settings = if settings_path.is_file() {
            // Its SSM parameters are checked where they are read, `Run::ssm`.
            Some(read_json(&settings_path, |_: &serde_json::Value| Ok(()))?)
        } else {
            None
        };
        let mut inputs = Vec::new();
        for name in RUN_FILES.iter().chain(settings.as_ref().map(|_| &SETTINGS_FILE)) {
            inputs.push(InputFile::read(&dir.join(name))?);
        }
        Ok(Run {
            label,
            dir: dir.to_path_buf(),
            summary,
            reschedules_ms: timings.reschedules_ms,
            timeline: read_csv(&dir.join("timeline.csv"), &checks::TIMELINE)?,
            events: read_events(&dir.join("events.jsonl"))?,
            gantt: read_csv(&dir.join("gantt.csv"), &checks::GANTT)?,
            settings,
            inputs,
        })
    }

    /// Wall-clock solve time of each reschedule after the nominal plan, ms.
    pub fn reschedule_solves_ms(&self) -> &[f64] {
        self.reschedules_ms.get(1..).unwrap_or_default()
    }

    /// Their mean, ms; `None` with no reschedule.
    pub fn reschedule_solve_mean_ms(&self) -> Option<f64> {
        let s = self.reschedule_solves_ms();
        (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64)
    }

    /// The SSM parameters the run's safety layer used (Sec. V-A2), from `settings.json`, each
    /// in the range `cell.toml` allows.
    pub fn ssm(&self) -> Result<Option<SsmParams>, ReportError> {
        let Some(safety) = self.settings.as_ref().and_then(|s| s.get("safety")) else { return Ok(None) };
        let file = self.dir.join(SETTINGS_FILE);
        let ssm = SafetySection::deserialize(safety).map_err(|e| invalid(&file, format!("safety: {e}")))?.ssm;
        checks::ssm(&ssm).map_err(|e| invalid(&file, e))?;
        Ok(Some(ssm))
    }
}

impl InputFile {
    fn read(path: &Path) -> Result<InputFile, ReportError> {
        use sha2::Digest;
        let bytes = fs::read(path)?;
        let digest = sha2::Sha256::digest(&bytes);
        Ok(InputFile {
            name: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            bytes: bytes.len() as u64,
            sha256: digest.iter().map(|b| format!("{b:02x}")).collect(),
        })
    }
}

/// A run file's text; a file that cannot be read, or whose bytes are not UTF-8, is named.
fn read_text(path: &Path) -> Result<String, ReportError> {
    let bytes = fs::read(path).map_err(|e| invalid(path, e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| invalid(path, format!("not UTF-8 text: {e}")))
}

fn invalid(path: &Path, message: String) -> ReportError {
    ReportError::Invalid { file: path.to_path_buf(), message }
}

/// A JSON file of the run directory, parsed, then checked by `check`.
fn read_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    check: impl FnOnce(&T) -> Result<(), String>,
) -> Result<T, ReportError> {
    let value = serde_json::from_str(&read_text(path)?).map_err(|e| invalid(path, e.to_string()))?;
    check(&value).map_err(|e| invalid(path, e))?;
    Ok(value)
}

/// A CSV file of the run directory with its fixed columns ([`csv_file`]): inferring them from
/// the first rows would type a column that starts empty (no human yet) as text.
fn read_csv(path: &Path, columns: &[csv_file::Column]) -> Result<DataFrame, ReportError> {
    csv_file::parse(&read_text(path)?, columns).map_err(|e| invalid(path, e))
}

fn read_events(path: &Path) -> Result<DataFrame, ReportError> {
    let text = read_text(path)?;
    let (mut t_s, mut kind, mut task) = (Vec::new(), Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let at = |e: String| invalid(path, format!("line {}: {e}", i + 1));
        let e: EventLine = serde_json::from_str(line).map_err(|e| at(e.to_string()))?;
        checks::event_time(e.t_s).map_err(at)?;
        t_s.push(e.t_s);
        kind.push(e.kind);
        task.push(e.task);
    }
    Ok(DataFrame::new_infer_height(vec![
        Column::new("t_s".into(), t_s),
        Column::new("kind".into(), kind),
        Column::new("task".into(), task),
    ])?)
}
