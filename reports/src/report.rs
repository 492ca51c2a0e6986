//! A report of one or more run directories: read them, make the tables and figures, write
//! what was asked for.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use hrc_core::safety::SsmParams;
use polars::prelude::DataFrame;

use crate::frame_io::{csv_bytes, parquet_bytes};
use crate::html::Page;
use crate::plot::{self, Figure};
use crate::run::SETTINGS_FILE;
use crate::{ReportError, Run, write_atomically};

/// What a report writes; `hrc report --formats html,csv,parquet,png,svg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Html,
    Csv,
    Parquet,
    Png,
    Svg,
}

impl Format {
    pub const ALL: [Format; 5] = [Format::Html, Format::Csv, Format::Parquet, Format::Png, Format::Svg];

    pub fn name(self) -> &'static str {
        match self {
            Format::Html => "html",
            Format::Csv => "csv",
            Format::Parquet => "parquet",
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }

    pub fn parse(s: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == s)
    }
}

/// The runs of a report and the tables made of them.
#[derive(Debug)]
pub struct Report {
    pub runs: Vec<Run>,
    pub comparison: DataFrame,
    pub tasks: DataFrame,
    /// Each distinct SSM setting and the runs that used it, for Fig. 4.
    ssm: Vec<(String, SsmParams)>,
}

impl Report {
    /// Reads the run directories. A directory of `hrc replay --scheduler both` (a
    /// `compare.json` and one run directory per scheduler) counts as its runs. Runs of different
    /// sessions are refused unless `allow_mixed`.
    pub fn load(dirs: &[PathBuf], allow_mixed: bool) -> Result<Report, ReportError> {
        let mut runs: Vec<Run> = Vec::new();
        for dir in dirs {
            for (run_dir, label) in expand(dir)? {
                runs.push(Run::load(&run_dir, unique(label, &runs))?);
            }
        }
        let first = runs.first().ok_or(ReportError::NoRuns)?;
        if !allow_mixed {
            let key = first.session_key();
            if let Some(other) = runs.iter().find(|r| r.session_key() != key) {
                return Err(ReportError::Mixed {
                    dir: other.dir.clone(),
                    session: other.session_key(),
                    first: first.dir.clone(),
                    first_session: key,
                });
            }
        }
        let mut ssm: Vec<(String, SsmParams)> = Vec::new();
        for run in &runs {
            let Some(p) = run.ssm()? else { continue };
            match ssm.iter_mut().find(|(_, q)| *q == p) {
                Some((names, _)) => *names = format!("{names}, {}", run.label),
                None => ssm.push((run.label.clone(), p)),
            }
        }
        Ok(Report { comparison: crate::comparison(&runs)?, tasks: crate::per_task(&runs)?, runs, ssm })
    }

    /// The figures in the order of the page.
    pub fn figures(&self) -> Vec<Figure<'_>> {
        let mut out = Vec::new();
        if !self.ssm.is_empty() {
            out.push(Figure::VmaxCurve(&self.ssm));
        }
        if self.runs.len() > 1 {
            out.push(Figure::Runs(&self.runs));
        }
        for run in &self.runs {
            out.extend([Figure::Speed(run), Figure::DistanceAlpha(run), Figure::Gantt(run)]);
        }
        out
    }

    /// The sessions the report covers, for its title.
    pub fn title(&self) -> String {
        let sessions: BTreeSet<String> = self.runs.iter().map(|r| r.session_key()).collect();
        format!("hrc report: {}", sessions.into_iter().collect::<Vec<_>>().join("; "))
    }

    /// Writes `report.html`, `comparison.{csv,parquet}`, `tasks.{csv,parquet}` and
    /// `figures/<name>.{png,svg}` into `out`, each file atomically, as `formats` asks. Returns
    /// the files written, in that order. Every file is made before the first is written, so
    /// that a table or a figure that cannot be made leaves `out` as it was.
    pub fn write(&self, out: &Path, formats: &[Format], version: &str) -> Result<Vec<PathBuf>, ReportError> {
        let files = self.render(formats, version)?;
        let mut written = Vec::new();
        for (name, bytes) in files {
            let path = out.join(name);
            let dir = path.parent().unwrap_or(out);
            std::fs::create_dir_all(dir).map_err(|source| ReportError::Write { path: dir.to_path_buf(), source })?;
            write_atomically(&path, |w| w.write_all(&bytes))
                .map_err(|source| ReportError::Write { path: path.clone(), source })?;
            written.push(path);
        }
        Ok(written)
    }

    /// The files of [`Report::write`], each its path under the output directory and its bytes.
    fn render(&self, formats: &[Format], version: &str) -> Result<Vec<(PathBuf, Vec<u8>)>, ReportError> {
        let wants = |f: Format| formats.contains(&f);
        let mut files = Vec::new();
        for (name, df) in [("comparison", &self.comparison), ("tasks", &self.tasks)] {
            if wants(Format::Csv) {
                files.push((PathBuf::from(format!("{name}.csv")), csv_bytes(df)?));
            }
            if wants(Format::Parquet) {
                files.push((PathBuf::from(format!("{name}.parquet")), parquet_bytes(df)?));
            }
        }
        let figures = self.figures();
        let mut svgs = Vec::new();
        for figure in &figures {
            let path = |ext: &str| Path::new("figures").join(format!("{}.{ext}", figure.name()));
            if wants(Format::Png) {
                files.push((path("png"), plot::png(figure)?));
            }
            if wants(Format::Svg) || wants(Format::Html) {
                let svg = plot::svg(figure)?;
                if wants(Format::Svg) {
                    files.push((path("svg"), svg.clone().into_bytes()));
                }
                svgs.push((figure.caption(), svg));
            }
        }
        if wants(Format::Html) {
            let notes = if self.ssm.is_empty() {
                vec![format!("No run has a {SETTINGS_FILE} (written by hrc replay): no v_max curve (Fig. 4).")]
            } else {
                Vec::new()
            };
            let page = Page {
                title: self.title(),
                version,
                comparison: &self.comparison,
                tasks: &self.tasks,
                figures: svgs,
                runs: &self.runs,
                notes,
            };
            files.push((PathBuf::from("report.html"), page.render().into_bytes()));
        }
        Ok(files)
    }
}

/// The run directories a directory given on the command line stands for, with their labels.
fn expand(dir: &Path) -> Result<Vec<(PathBuf, String)>, ReportError> {
    let name = dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
    if dir.join("summary.json").is_file() || !dir.join(hrc_core::replay::run_dir::COMPARE_FILE).is_file() {
        // A run directory, or not one at all: `Run::load` names the missing file.
        return Ok(vec![(dir.to_path_buf(), name)]);
    }
    let mut subs: Vec<(PathBuf, String)> = std::fs::read_dir(dir)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("summary.json").is_file())
        .map(|p| {
            let sub = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            (p, format!("{name}/{sub}"))
        })
        .collect();
    subs.sort();
    if subs.is_empty() {
        return Err(ReportError::NotARun { dir: dir.to_path_buf(), missing: dir.join("summary.json") });
    }
    Ok(subs)
}

/// `label`, or `label (2)`, `label (3)`, ... if a run already has it: labels name figure files.
fn unique(label: String, runs: &[Run]) -> String {
    let taken = |l: &str| runs.iter().any(|r| r.label == l);
    if !taken(&label) {
        return label;
    }
    (2..).map(|i| format!("{label} ({i})")).find(|l| !taken(l)).expect("some suffix is free")
}
