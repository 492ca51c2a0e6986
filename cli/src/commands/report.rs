//! `hrc report`: tables, figures and one HTML page of one or more run directories.

use std::path::{Path, PathBuf};

use hrc_core::output::{OutputDir, REPORT_DIR};
use hrc_reports::{Format, Report, ReportError, write_dir_atomically};

use super::print_json;
use crate::exit::Outcome;

/// Compare runs of `hrc replay`: tables (CSV, Parquet), the paper's figures for them (PNG,
/// SVG) and one self-contained HTML page.
///
/// Each RUN_DIR is a run directory (summary.json, timings.json, timeline.csv, events.jsonl,
/// gantt.csv, and settings.json from hrc replay) or a directory of hrc replay --scheduler both
/// (its levels/ and baseline/). Writes report.html, comparison.csv/.parquet (one row per run),
/// tasks.csv/.parquet (nominal against executed per task) and figures/*.png/.svg (Fig. 4, 13,
/// 16, distance and alpha, and with several runs makespan and solve time side by side), and
/// .hrc-output, which marks it as a directory hrc wrote. The files written are listed on
/// stdout. OUT_DIR is written whole under a temporary name and moved into place when complete.
///
/// Examples:
///
///   hrc replay datasets/sessions/demo -o runs/demo && hrc report runs/demo
///
///   hrc report runs/a runs/b -o report --formats html,csv
#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(value_name = "RUN_DIR", required = true)]
    runs: Vec<PathBuf>,
    /// Where to write; default RUN_DIR/report with one RUN_DIR, report/ with several. An
    /// existing OUT_DIR is replaced only when hrc wrote it (it holds .hrc-output) or it is
    /// empty; a file, or a directory with other files, is refused (see --force).
    #[arg(short = 'o', long = "out", value_name = "OUT_DIR")]
    out: Option<PathBuf>,
    /// Replace OUT_DIR even when it is a file or a directory hrc did not write: everything in
    /// it is deleted. An OUT_DIR that is or holds one of the RUN_DIRs is refused all the same.
    #[arg(long)]
    force: bool,
    /// What to write, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "html,csv,parquet,png,svg", value_parser = parse_format)]
    formats: Vec<Format>,
    /// Compare runs of different sessions (different cells, logs or log starts).
    #[arg(long)]
    allow_mixed: bool,
    /// Print the comparison table and the files written as JSON on stdout.
    #[arg(long)]
    json: bool,
}

fn parse_format(s: &str) -> Result<Format, String> {
    Format::parse(s).ok_or_else(|| {
        let names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
        format!("{s:?} is not one of {}", names.join(", "))
    })
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let out = args.out.clone().unwrap_or_else(|| match args.runs.as_slice() {
        [one] => one.join("report"),
        _ => PathBuf::from("report"),
    });
    let (report, files) = write(&args.runs, &out, &args.formats, args.allow_mixed, args.force)?;
    if args.json {
        print_json(&serde_json::json!({
            "out": out.display().to_string(),
            "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "comparison": hrc_reports::json_records(&report.comparison),
        }))?;
    } else {
        for f in &files {
            println!("{}", f.display());
        }
    }
    Ok(Outcome::Complete)
}

/// Reads the runs and writes the report into `out` (replaced whole: see [`OutputDir`]);
/// `hrc replay --report` calls it too.
pub fn write(
    runs: &[PathBuf],
    out: &Path,
    formats: &[Format],
    allow_mixed: bool,
    force: bool,
) -> anyhow::Result<(Report, Vec<PathBuf>)> {
    let inputs: Vec<&Path> = runs.iter().map(PathBuf::as_path).collect();
    let target = OutputDir::check(out, REPORT_DIR, &inputs, force)?;
    let report = Report::load(runs, allow_mixed)?;
    let files = write_dir_atomically(&target, |tmp| -> Result<Vec<PathBuf>, ReportError> {
        let files = report.write(tmp, formats, env!("CARGO_PKG_VERSION"))?;
        // Where each file will be once the directory is in place.
        Ok(files.iter().map(|f| out.join(f.strip_prefix(tmp).unwrap_or(f))).collect())
    })?;
    eprintln!("hrc: wrote the report of {} run(s) to {}", report.runs.len(), out.display());
    Ok((report, files))
}
