//! `hrc check`: replays every dataset's session and compares its summary with the dataset's
//! `expect.toml`; `--merge` joins the verdicts of shards run apart.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use hrc_core::check::{self, ExpectFile, Row, Tally, Verdict, dataset_order, value_text};
use hrc_reports::write_atomically;
use rayon::prelude::*;

use crate::exit::{Outcome, UsageError};

/// Check the datasets: replay each one and compare its figures with its expect.toml.
///
/// Every expect.toml below DIR (default datasets/; hidden directories and cache directories
/// with a CACHEDIR.TAG, such as cargo's target/, are skipped) is a dataset: its [replay] table
/// names a session (paths relative to the file) and a scheduler, its [[expect]] entries the
/// figures of the replay's summary.json that must hold. The datasets run in sorted path order,
/// replayed side by side (--jobs; each replay is single-threaded and deterministic, nothing is
/// written but the reports asked for), and the verdicts are printed as a table.
///
/// An expect.toml:
///
///   [replay]                               # paths relative to this file
///   bag = "session.mcap"
///   cell = "cell.toml"
///   job = "job.toml"
///   events = "events.toml"                 # optional: no events when absent
///   scheduler = "levels"                   # or "baseline"
///   set = ["safety.a_max_mps2=5"]          # optional: cell overrides, as hrc replay --set
///
///   [[expect]]
///   metric = "makespan_s"                  # a path into summary.json
///   eq = 35.0
///   abs_tol = 0.05                         # or rel_tol (both: the larger); default exact
///   [[expect]]
///   metric = "reschedules.0.at_s"          # array entries by index, from 0
///   eq = 2.0
///   [[expect]]
///   metric = "unfinished.len"              # .len: the length of an array (object, string)
///   eq = 0
///   [[expect]]
///   metric = "safety.min_margin_mps"
///   ge = 0.0                               # ge and le bound; they combine with eq
///   optional = true                        # a failure is only a warning
///
/// eq takes a number, a string or a boolean. A metric that is missing or null has no data and
/// fails (no_data): a check never passes on nothing. A replay whose summary lists problems
/// (damage in the log) adds a row "problems" with the verdict warn.
///
/// Exit codes: 0 all pass (warnings allowed), 1 a failure or a metric without data, 2 an
/// invalid expect.toml or dataset (the file and the key are named) or a usage error, 3 all pass
/// but a replay had data gaps.
///
/// --bless rewrites the eq values of the expect.toml files from this run (tolerances, ge/le,
/// comments and layout kept; metrics without data left as they are), prints the diff, and
/// then judges the run against the blessed files. Review the diff before committing it.
///
/// --shard I/N runs the I-th (from 1) of N disjoint slices of the sorted dataset list, taken
/// round robin (datasets 1, N+1, 2N+1, ... go to shard 1), after --filter. A Slurm job array
/// or a Kubernetes indexed Job runs one shard per task with --json, and --merge joins their
/// outputs into one verdict, table, JUnit report and exit code.
///
/// Examples:
///
///   hrc check                                       # every dataset under datasets/
///
///   hrc check datasets --filter '*demo*' --jobs 2
///
///   hrc check --bless && git diff datasets/         # accept the figures of this build
///
///   hrc check --junit report.xml                    # for the CI's test report
///
///   # Slurm: sbatch --array=1-8 with, in the job script,
///   hrc check datasets --shard "$SLURM_ARRAY_TASK_ID/8" --json > shard-$SLURM_ARRAY_TASK_ID.jsonl
///   # Kubernetes indexed Job (JOB_COMPLETION_INDEX counts from 0):
///   hrc check datasets --shard "$((JOB_COMPLETION_INDEX + 1))/8" --json > shard.jsonl
///   # then, with every shard's file in one place:
///   hrc check --merge shard-*.jsonl --junit report.xml
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// The directory searched for expect.toml files, or one expect.toml [default: datasets/]
    #[arg(value_name = "DIR")]
    dir: Option<PathBuf>,
    /// Keep the datasets whose directory matches GLOB, as a path relative to DIR or as shown
    /// (DIR joined); * matches across / too: --filter '*demo*', --filter 'sessions/**'.
    #[arg(long, value_name = "GLOB")]
    filter: Option<String>,
    /// Replays run side by side [default: the number of cores].
    #[arg(short = 'j', long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    jobs: Option<u64>,
    /// Rewrite the expected eq values from this run (keeping tolerances) and print the diff.
    #[arg(long)]
    bless: bool,
    /// Also write a JUnit XML report (one testsuite, one testcase per dataset and metric).
    #[arg(long, value_name = "FILE")]
    junit: Option<PathBuf>,
    /// Run the I-th (1-based) of N round-robin slices of the sorted dataset list.
    #[arg(long, value_name = "I/N", value_parser = Shard::parse)]
    shard: Option<Shard>,
    /// One JSON object per line and verdict: dataset, metric, expected, actual, verdict
    /// (pass, fail, warn, no_data); the table is not printed.
    #[arg(long)]
    json: bool,
    /// Join the --json outputs of shards (no replay runs) into one verdict and table.
    #[arg(long, value_name = "FILE", num_args = 1.., conflicts_with_all = ["dir", "filter", "jobs", "bless", "shard"])]
    merge: Vec<PathBuf>,
}

/// `--shard I/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("{text:?}: expected I/N with 1 <= I <= N, e.g. 2/8");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) =
            (i.trim().parse::<usize>().map_err(|_| bad())?, n.trim().parse::<usize>().map_err(|_| bad())?);
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Round robin: the datasets at positions index-1, index-1+count, ...
    fn keeps(&self, position: usize) -> bool {
        position % self.count == self.index - 1
    }
}

/// One dataset found.
#[derive(Debug)]
struct Dataset {
    /// Its directory, as shown (DIR joined).
    name: String,
    /// Its directory relative to DIR, for --filter.
    relative: String,
    expect: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    if !args.merge.is_empty() {
        let rows = merge(&args.merge)?;
        return report(&rows, args.json, args.junit.as_deref());
    }
    let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from("datasets"));
    let mut datasets = find(&dir)?;
    let found = datasets.len();
    if let Some(pattern) = &args.filter {
        let glob = globset::Glob::new(pattern)
            .map_err(|e| UsageError(format!("--filter {pattern:?}: {e}")))?
            .compile_matcher();
        datasets.retain(|d| glob.is_match(&d.relative) || glob.is_match(&d.name));
        if datasets.is_empty() {
            return Err(UsageError(format!(
                "--filter {pattern:?} matches none of the {found} datasets below {}",
                dir.display()
            ))
            .into());
        }
    }
    if let Some(shard) = args.shard {
        let mut position = 0;
        datasets.retain(|_| {
            position += 1;
            shard.keeps(position - 1)
        });
        eprintln!("hrc: shard {}/{}: {} of the datasets", shard.index, shard.count, datasets.len());
    }

    // Every file is checked before anything runs.
    let mut errors = Vec::new();
    let mut files = Vec::new();
    for d in &datasets {
        match ExpectFile::load(&d.expect) {
            Ok(f) => files.push(f),
            Err(e) => errors.push(e.to_string()),
        }
    }
    if !errors.is_empty() {
        return Err(UsageError(errors.join("\nhrc: usage: ")).into());
    }

    let jobs = args.jobs.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |j| j as usize);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().context("starting the replay threads")?;
    if !datasets.is_empty() {
        eprintln!("hrc: checking {} dataset{} with {jobs} job{}", datasets.len(), plural(datasets.len()), plural(jobs));
    }
    let began = Instant::now();
    let ran: Vec<Ran> = pool.install(|| datasets.par_iter().zip(&files).map(|(d, f)| replay_one(d, f)).collect());

    let invalid: Vec<&str> =
        ran.iter().filter_map(|r| if let Ran::Invalid(m) = r { Some(m.as_str()) } else { None }).collect();
    if !invalid.is_empty() {
        return Err(UsageError(invalid.join("\nhrc: usage: ")).into());
    }
    if !datasets.is_empty() {
        eprintln!("hrc: replayed in {:.1} s", began.elapsed().as_secs_f64());
    }

    let mut rows = Vec::new();
    let mut blessed = 0;
    for ((d, file), ran) in datasets.iter().zip(files).zip(&ran) {
        let summary = match ran {
            Ran::Summary(s) => Some(s),
            Ran::Error(e) => {
                eprintln!("hrc: error: {}: the replay failed: {e}", d.name);
                None
            }
            Ran::Invalid(_) => unreachable!("invalid datasets returned above"),
        };
        let mut file = file;
        if args.bless
            && let Some(summary) = summary
        {
            let (n, reblessed) = bless_one(d, &file, summary, args.json)?;
            blessed += n;
            file = reblessed;
        }
        for (row, why) in check::run::compare(&d.name, &file, summary) {
            if let Some(why) = why.filter(|_| row.verdict != Verdict::Pass) {
                eprintln!("hrc: {}: {}: {why}", d.name, row.metric);
            }
            rows.push(row);
        }
    }
    if args.bless {
        eprintln!("hrc: blessed {blessed} value{}", plural(blessed));
    }
    report(&rows, args.json, args.junit.as_deref())
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// What replaying one dataset gave.
#[derive(Debug)]
enum Ran {
    /// summary.json as a value.
    Summary(serde_json::Value),
    /// The dataset's files cannot be used (exit code 2).
    Invalid(String),
    /// The replay stopped: its rows have no data.
    Error(String),
}

fn replay_one(d: &Dataset, file: &ExpectFile) -> Ran {
    let began = Instant::now();
    let session = match check::run::load(file) {
        Ok(s) => s,
        // What `hrc replay` refuses as a usage error (a cell, job or events file that cannot be
        // used) makes the dataset invalid; the rest stops its replay.
        Err(e) => {
            let e = anyhow::Error::new(e);
            return if crate::exit::kind(&e) == Some(hrc_core::ErrorKind::Input) {
                Ran::Invalid(format!("{} (from {}): {e}", d.name, file.path.display()))
            } else {
                Ran::Error(format!("{e:#}"))
            };
        }
    };
    let ran = match check::run::replay(file, &session) {
        Ok(summary) => Ran::Summary(summary),
        Err(e) => Ran::Error(e.to_string()),
    };
    eprintln!("hrc: {}: {:.1} s", d.name, began.elapsed().as_secs_f64());
    ran
}

/// Blesses one dataset's file from `summary`: writes it (atomically) when a value changed,
/// prints the diff (on stderr with --json), and returns the count and the file as now written.
fn bless_one(
    d: &Dataset,
    file: &ExpectFile,
    summary: &serde_json::Value,
    json: bool,
) -> anyhow::Result<(usize, ExpectFile)> {
    let path = &file.path;
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let actuals: Vec<Option<serde_json::Value>> = file
        .expects
        .iter()
        .map(|e| match e.metric.lookup(summary) {
            check::Lookup::Found(v) => Some(v),
            check::Lookup::NoData(_) => None,
        })
        .collect();
    let name = path.display().to_string();
    let blessing = check::bless(&text, &name, &actuals).map_err(|e| UsageError(e.to_string()))?;
    if blessing.changes.is_empty() {
        return Ok((0, ExpectFile::load(path).map_err(|e| UsageError(e.to_string()))?));
    }
    let diff = check::unified_diff(&text, &blessing.text, &name);
    if json {
        eprint!("{diff}");
    } else {
        print!("{diff}");
    }
    // The blessed text must still be a valid file before it replaces the old one.
    let reblessed = ExpectFile::parse(&blessing.text, path).map_err(|e| UsageError(e.to_string()))?;
    write_atomically(path, |w| w.write_all(blessing.text.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!("hrc: {}: blessed {} value{}", d.name, blessing.changes.len(), plural(blessing.changes.len()));
    Ok((blessing.changes.len(), reblessed))
}

/// The datasets below `dir`, in sorted path order of their directories.
fn find(dir: &Path) -> anyhow::Result<Vec<Dataset>> {
    let shown = |p: &Path| -> String {
        let s: PathBuf = p.components().filter(|c| !matches!(c, std::path::Component::CurDir)).collect();
        let s = s.to_string_lossy().into_owned();
        if s.is_empty() { ".".into() } else { s }
    };
    if dir.is_file() {
        let parent = dir.parent().unwrap_or(Path::new("."));
        return Ok(vec![Dataset { name: shown(parent), relative: String::new(), expect: dir.to_path_buf() }]);
    }
    if !dir.is_dir() {
        return Err(
            UsageError(format!("{}: no such directory (the datasets with an expect.toml)", dir.display())).into()
        );
    }
    let mut found = Vec::new();
    walk(dir, &mut found).with_context(|| format!("searching {}", dir.display()))?;
    if found.is_empty() {
        return Err(UsageError(format!("no expect.toml below {}", dir.display())).into());
    }
    found.sort();
    Ok(found
        .into_iter()
        .map(|d| {
            let relative = d.strip_prefix(dir).map(shown).unwrap_or_default();
            Dataset { name: shown(&d), relative, expect: d.join("expect.toml") }
        })
        .collect())
}

/// Collects the directories holding an expect.toml (symbolic links are not followed).
fn walk(dir: &Path, found: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if dir.join("CACHEDIR.TAG").exists() {
        return Ok(());
    }
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let kind = entry.file_type()?;
        let name = entry.file_name();
        if kind.is_dir() && !name.to_string_lossy().starts_with('.') {
            walk(&entry.path(), found)?;
        } else if kind.is_file() && name == "expect.toml" {
            found.push(dir.to_path_buf());
        }
    }
    Ok(())
}

/// Reads the --json outputs of shards: every line a row with exactly the five keys; a dataset
/// in two files means the shards overlap.
fn merge(files: &[PathBuf]) -> anyhow::Result<Vec<Row>> {
    let mut rows: Vec<Row> = Vec::new();
    let mut owner: BTreeMap<String, usize> = BTreeMap::new();
    for (k, path) in files.iter().enumerate() {
        let text =
            std::fs::read_to_string(path).map_err(|e| UsageError(format!("{}: cannot read: {e}", path.display())))?;
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let row: Row = serde_json::from_str(line).map_err(|e| {
                UsageError(format!(
                    "{}:{}: not a line of hrc check --json (dataset, metric, expected, actual, verdict): {e}",
                    path.display(),
                    n + 1
                ))
            })?;
            let first = *owner.entry(row.dataset.clone()).or_insert(k);
            if first != k {
                return Err(UsageError(format!(
                    "{}: dataset {} is also in {}: the shards overlap",
                    path.display(),
                    row.dataset,
                    files[first].display()
                ))
                .into());
            }
            rows.push(row);
        }
    }
    if rows.is_empty() {
        return Err(UsageError("--merge: the files hold no verdicts".into()).into());
    }
    // The order of one run: datasets in path order, each one's rows as its file lists them.
    rows.sort_by(|a, b| dataset_order(&a.dataset, &b.dataset));
    Ok(rows)
}

/// Prints the rows (table or JSON lines), writes the JUnit report, and the exit code.
fn report(rows: &[Row], json: bool, junit: Option<&Path>) -> anyhow::Result<Outcome> {
    let mut out = std::io::stdout().lock();
    let tally = Tally::of(rows);
    if json {
        for r in rows {
            serde_json::to_writer(&mut out, r)?;
            writeln!(out)?;
        }
    } else {
        print_table(&mut out, rows)?;
    }
    out.flush()?;
    let mut closing = format!("check: {} passed, {} failed", tally.pass + tally.warn, tally.failed());
    let mut notes = Vec::new();
    if tally.no_data > 0 {
        notes.push(format!("{} of the failures without data", tally.no_data));
    }
    if tally.warn > 0 {
        notes.push(format!("{} of the passes optional entries that failed", tally.warn));
    }
    if tally.gaps > 0 {
        notes.push(format!("{} replay{} with data gaps", tally.gaps, plural(tally.gaps)));
    }
    if !notes.is_empty() {
        closing += &format!("\n({})", notes.join("; "));
    }
    if json {
        eprintln!("{closing}");
    } else {
        writeln!(out, "{closing}")?;
    }
    if let Some(path) = junit {
        let xml = check::junit_xml(rows);
        write_atomically(path, |w| w.write_all(xml.as_bytes()))
            .with_context(|| format!("writing the JUnit report {}", path.display()))?;
        eprintln!("hrc: wrote {}", path.display());
    }
    Ok(if tally.failed() > 0 {
        Outcome::Failed
    } else if tally.gaps > 0 {
        Outcome::Gaps
    } else {
        Outcome::Complete
    })
}

fn print_table(out: &mut impl Write, rows: &[Row]) -> std::io::Result<()> {
    let header = ["dataset", "metric", "expected", "actual", "verdict"];
    let cells: Vec<[String; 5]> = rows
        .iter()
        .map(|r| {
            let actual = if r.is_gaps() {
                format!("{} problem(s)", r.actual.as_array().map_or(0, Vec::len))
            } else {
                value_text(&r.actual)
            };
            [r.dataset.clone(), r.metric.clone(), r.expected.clone(), actual, r.verdict.name().to_owned()]
        })
        .collect();
    let mut width = header.map(str::len);
    for c in &cells {
        for (w, s) in width.iter_mut().zip(c) {
            *w = (*w).max(s.chars().count());
        }
    }
    let line = |out: &mut dyn Write, c: [&str; 5]| -> std::io::Result<()> {
        let [w0, w1, w2, w3, _] = width;
        writeln!(out, "{:<w0$}  {:<w1$}  {:<w2$}  {:<w3$}  {}", c[0], c[1], c[2], c[3], c[4])
    };
    line(out, header)?;
    for c in &cells {
        line(out, [&c[0], &c[1], &c[2], &c[3], &c[4]])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_disjoint_and_cover() {
        assert!(Shard::parse("0/2").is_err() && Shard::parse("3/2").is_err() && Shard::parse("1").is_err());
        let shards: Vec<Shard> = (1..=3).map(|i| Shard::parse(&format!("{i}/3")).unwrap()).collect();
        for position in 0..10 {
            assert_eq!(shards.iter().filter(|s| s.keeps(position)).count(), 1);
        }
        assert!(shards[0].keeps(0) && shards[0].keeps(3) && shards[1].keeps(1));
    }
}
