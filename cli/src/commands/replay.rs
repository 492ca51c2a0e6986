//! `hrc replay`: a logged session through the whole stack, with the proposed scheduler, the
//! baseline, or both side by side.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use hrc_core::output::OutputDir;
use hrc_core::replay::summary::RUN_DIR;
use hrc_core::replay::{
    AfterLog, BagRecorder, LoadedSession, Override, ReplayConfig, ReplayOutput, SessionFiles, Summary, run_dir,
};
use hrc_core::schedule::SchedulerKind;
use hrc_reports::{Format, write_dir_atomically};

use super::print_json;
use super::progress::Progress;
use super::schedule::backend;
use crate::exit::Outcome;

/// Replay a logged session through the safety, scheduling and execution layers.
///
/// The log's maps drive the safety layer at their stamps, which bounds a simulated robot
/// (the cell's model at its base); the scheduler assigns the job's tasks; each robot task runs
/// as Alg. 2 motions through the cell's poses, scaled every 2 ms by Alg. 3. One deterministic
/// clock: the same inputs give byte-identical summaries on any machine.
///
/// SESSION is a session directory (session.mcap, cell.toml, job.toml and optionally
/// events.toml, which the flags override) or a log (an .mcap file or a rosbag2 directory, then
/// with --cell and --job). The run directory (-o, default runs/<session name>/) holds
/// summary.json, timings.json, timeline.csv, events.jsonl, gantt.csv, settings.json (the
/// cell's settings after --set, for hrc report) and replay.mcap; with --scheduler both,
/// levels/ and baseline/ and compare.json; and .hrc-output, which marks it as a directory hrc
/// wrote. It is written under a temporary name (.DIR.PID.tmp) and moved into place when
/// complete: an error, Ctrl-C or SIGTERM leaves the old DIR as it was and no temporary. --report
/// adds the hrc report of the run(s) in DIR/report/.
///
/// Examples:
///
///   hrc replay datasets/sessions/demo
///
///   hrc replay datasets/sessions/demo --scheduler levels --set safety.a_max_mps2=5 --json
///
///   hrc replay my-cell.mcap --cell cell.toml --job job.toml -o runs/monday
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A session directory, an .mcap file, or a rosbag2 directory.
    session: PathBuf,
    /// The cell (robot, base pose, poses, robot tasks, settings); default SESSION/cell.toml.
    #[arg(long, value_name = "CELL.toml")]
    cell: Option<PathBuf>,
    /// The job; default SESSION/job.toml.
    #[arg(long, value_name = "JOB.toml")]
    job: Option<PathBuf>,
    /// Injected failures, actual human durations, job changes (the format of hrc schedule
    /// --events); default SESSION/events.toml when it exists.
    #[arg(long, value_name = "EVENTS.toml")]
    events: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Which::Both)]
    scheduler: Which,
    #[command(flatten)]
    baseline: super::schedule::BaselineArgs,
    /// MILP backend: microlp (always built in), highs, cbc (cargo features).
    #[arg(long, default_value = "microlp", value_parser = ["microlp", "highs", "cbc"])]
    solver: String,
    /// The run directory; default runs/<session name>/ under the current directory. An
    /// existing DIR is replaced only when hrc wrote it (it holds .hrc-output) or it is empty;
    /// a file, or a directory with other files, is refused (see --force).
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace DIR even when it is a file or a directory hrc did not write (one of an older
    /// hrc, or anyone's): everything in it is deleted. A DIR that is or holds one of the inputs
    /// (the session directory, log, cell, job or events file) is refused all the same.
    #[arg(long)]
    force: bool,
    /// Override a cell-file value by its key path, e.g. --set safety.a_max_mps2=5
    /// --set plan.horizon_steps=10 --set plan.timing=blended (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = Override::parse)]
    set: Vec<Override>,
    /// One timeline.csv row every N ticks of 2 ms (1: all).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    timeline_every: u64,
    /// When the log ends before the job: stop (the watchdog holds the robot; what is left is
    /// unfinished) or empty (go on in an empty cell).
    #[arg(long, value_enum, default_value_t = After::Stop)]
    after_log: After,
    /// Print summary.json (with both: compare.json) on stdout.
    #[arg(long)]
    json: bool,
    /// Write the hrc report of the run(s) (all formats) into DIR/report/.
    #[arg(long)]
    report: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Which {
    Levels,
    Baseline,
    Both,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum After {
    Stop,
    Empty,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let files =
        SessionFiles::resolve(&args.session, args.cell.as_deref(), args.job.as_deref(), args.events.as_deref())?;
    let out_dir = args.out.clone().unwrap_or_else(|| Path::new("runs").join(&files.name));
    let mut inputs: Vec<&Path> = vec![&args.session, &files.bag, &files.cell, &files.job];
    inputs.extend(files.events.as_deref());
    let mut out = OutputDir::check(&out_dir, RUN_DIR, &inputs, args.force)?;
    let session = LoadedSession::load(files, &args.set)?;
    out.protect(&session.cell.sources)?;
    let kinds: Vec<SchedulerKind> = match args.scheduler {
        Which::Levels => vec![SchedulerKind::Levels],
        Which::Baseline => vec![SchedulerKind::Baseline],
        Which::Both => vec![SchedulerKind::Levels, SchedulerKind::Baseline],
    };
    let after_log = if args.after_log == After::Empty { AfterLog::Empty } else { AfterLog::Stop };
    let backend = backend(&args.solver)?;
    let outputs = write_dir_atomically(&out, |dir| -> anyhow::Result<Vec<ReplayOutput>> {
        let mut outputs = Vec::new();
        for &kind in &kinds {
            let run_dir = if kinds.len() > 1 { dir.join(kind.name()) } else { dir.to_path_buf() };
            std::fs::create_dir_all(&run_dir)?;
            let config = ReplayConfig {
                scheduler: args.baseline.apply(kind)?,
                backend,
                timeline_every: args.timeline_every as usize,
                ..ReplayConfig::default()
            };
            let names = session.cell.model.joint_names().map(str::to_owned).collect();
            let mut recorder = BagRecorder::create(&run_dir.join("replay.mcap"), names)?;
            eprintln!("hrc: replaying {} with the {} scheduler", session.files.bag.display(), kind.name());
            let mut progress = Progress::new(&mut recorder, kind.name());
            let output = session.replay(&config, after_log, &mut progress)?;
            drop(progress);
            run_dir::write(&run_dir, &output)?;
            let after_log = format!("{:?}", args.after_log).to_lowercase();
            let cell = &session.cell;
            let settings = run_dir::Settings {
                solver: &args.solver,
                timeline_every: args.timeline_every,
                after_log: &after_log,
                safety: &cell.safety,
                plan: &cell.plan,
                latency: &cell.latency,
            };
            run_dir::write_settings(&run_dir, &settings)?;
            outputs.push(output);
        }
        if outputs.len() > 1 {
            std::fs::write(dir.join(run_dir::COMPARE_FILE), run_dir::compare_json(&outputs)? + "\n")?;
        }
        Ok(outputs)
    })
    .with_context(|| format!("writing the run directory {}", out_dir.display()))?;
    eprintln!("hrc: wrote {}", out_dir.display());
    if args.report {
        super::report::write(std::slice::from_ref(&out_dir), &out_dir.join("report"), &Format::ALL, false, false)?;
    }
    if args.json {
        if outputs.len() > 1 {
            print_json(&serde_json::from_str(&run_dir::compare_json(&outputs)?)?)?;
        } else {
            print_json(&serde_json::to_value(&outputs[0].summary)?)?;
        }
    } else {
        print_table(&outputs)?;
    }
    let gaps = outputs.iter().any(|o| !o.summary.problems.is_empty() || o.summary.safety.stale_maps > 0);
    // Each scheduler's run may read a different part of the log: every problem once.
    let mut seen = std::collections::BTreeSet::new();
    for p in outputs.iter().flat_map(|o| &o.summary.problems) {
        if seen.insert((p.file.as_str(), p.detail.as_str())) {
            eprintln!("hrc: warning: {}: {}", p.file, p.detail);
        }
    }
    for a in outputs.first().map(|o| o.summary.robot_cover.as_slice()).unwrap_or_default() {
        eprintln!("hrc: warning: robot cover: {a}");
    }
    Ok(if gaps { Outcome::Gaps } else { Outcome::Complete })
}

/// One figure of a summary, as text.
type Figure = Box<dyn Fn(&Summary) -> String>;

/// The side-by-side table of the headline figures.
fn print_table(outputs: &[ReplayOutput]) -> anyhow::Result<()> {
    let fmt = |v: Option<f64>, unit: &str| v.map_or_else(|| "-".to_owned(), |x| format!("{x:.3}{unit}"));
    let rows: Vec<(&str, Figure)> = vec![
        ("makespan", Box::new(move |s: &Summary| fmt(s.makespan_s, " s"))),
        ("nominal makespan", Box::new(move |s: &Summary| fmt(Some(s.nominal_makespan_s), " s"))),
        ("nominal objective", Box::new(move |s: &Summary| fmt(Some(s.nominal_objective), ""))),
        ("unfinished tasks", Box::new(|s: &Summary| s.unfinished.len().to_string())),
        ("reschedules", Box::new(|s: &Summary| s.reschedules.len().to_string())),
        ("replans (solved)", Box::new(|s: &Summary| format!("{} ({})", s.replans.count, s.replans.solved))),
        ("tmpFails / Fails", Box::new(|s: &Summary| format!("{} / {}", s.replans.tmp_fails, s.replans.fails))),
        ("late brakes", Box::new(|s: &Summary| s.replans.late_brakes.to_string())),
        ("min distance", Box::new(move |s: &Summary| fmt(s.safety.min_distance_m, " m"))),
        ("min margin", Box::new(move |s: &Summary| fmt(s.safety.min_margin_mps, " m/s"))),
        ("violations", Box::new(|s: &Summary| s.safety.violations.count.to_string())),
        ("stop time", Box::new(move |s: &Summary| fmt(Some(s.safety.stop_s), " s"))),
        ("slowed time", Box::new(move |s: &Summary| fmt(Some(s.safety.slowed_s), " s"))),
        ("stale maps", Box::new(|s: &Summary| s.safety.stale_maps.to_string())),
        ("path gap", Box::new(move |s: &Summary| fmt(Some(s.safety.path_gap_rad * 1e3), " mrad"))),
    ];
    let mut out = std::io::stdout().lock();
    write!(out, "{:<20}", "")?;
    for o in outputs {
        write!(out, "{:>18}", o.summary.scheduler.name())?;
    }
    writeln!(out)?;
    for (name, f) in &rows {
        write!(out, "{name:<20}")?;
        for o in outputs {
            write!(out, "{:>18}", f(&o.summary))?;
        }
        writeln!(out)?;
    }
    let solve = |o: &ReplayOutput| {
        let r = &o.timings.reschedules_ms;
        if r.len() > 1 { format!("{:.2} ms", r[1..].iter().sum::<f64>() / (r.len() - 1) as f64) } else { "-".into() }
    };
    write!(out, "{:<20}", "reschedule solve")?;
    for o in outputs {
        write!(out, "{:>18}", solve(o))?;
    }
    writeln!(out, "   (wall clock, mean)")?;
    Ok(())
}
