//! `hrc bench replay`: the closed loop's speed on a logged session.

use std::io::Write;
use std::path::PathBuf;

use hrc_core::bench;
use hrc_core::replay::{LoadedSession, ReplayError, SessionFiles};
use hrc_core::schedule::SchedulerKind;

use super::layers_table;
use crate::commands::print_json;
use crate::exit::{Outcome, UsageError};

/// The session bundled with the repository, from its root.
const DEFAULT_SESSION: &str = "datasets/sessions/demo";

/// How fast `hrc replay` runs a session, and where the time goes.
///
/// Replays SESSION (a session directory as `hrc replay` takes it: session.mcap, cell.toml,
/// job.toml, optionally events.toml) through the whole stack --repeat times with nothing
/// recorded, then once more writing the output log (replay.mcap) to a temporary file, which is
/// removed. By default the session bundled with the repository, datasets/sessions/demo, found
/// from the current directory (run from the repository's root).
///
/// realtime_factor is simulated seconds per wall second (the median over the runs; the target
/// is 100x, the goal 500x, on one core); layers are the wall seconds of each layer of the loop
/// (world: reading and decoding the maps and the safety layer's closest pair on each; safety:
/// the watchdog's state; planner: Alg. 2; scheduler; scaler: Alg. 3; arm; recorder: the
/// recorder and the figures of each tick) and layer_shares their part of wall_s (other: loading,
/// the nominal schedule, the clock reads). recording is what writing the log adds.
///
/// session_wall_s and session_realtime_factor time the same run from outside the loop, with
/// the reading of the log's task events that precedes it.
///
/// JSON keys: session, bag, scheduler, repeat, realtime_factor, realtime_factors, wall_s,
/// replayed_s, ticks, maps, tick_us, layers {world_s, safety_s, planner_s, scheduler_s,
/// scaler_s, arm_s, recorder_s}, layer_shares {world, safety, planner, scheduler, scaler, arm,
/// recorder, other}, session_wall_s, session_realtime_factor, deterministic (every run gave the
/// same summary), recording {wall_s, realtime_factor, recorder_s, extra_s, extra_share, bytes}.
///
/// Build with --release for meaningful figures:
///
///   cargo run --release -p hrc-cli -- bench replay --json
///
///   hrc bench replay datasets/sessions/demo --scheduler baseline --repeat 5
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A session directory; a relative path is taken from the current directory.
    #[arg(default_value = DEFAULT_SESSION)]
    session: PathBuf,
    /// levels (Eq. 16 dispatched by Alg. 1) or baseline (the disjunctive model's sequences).
    #[arg(long, value_enum, default_value_t = Scheduler::Levels)]
    scheduler: Scheduler,
    /// Runs without a recorder (the median is reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    repeat: u64,
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Scheduler {
    Levels,
    Baseline,
}

fn usage_or_error(e: ReplayError) -> anyhow::Error {
    match e {
        ReplayError::Input { .. } | ReplayError::Schedule(_) | ReplayError::Session(_) => {
            UsageError(e.to_string()).into()
        }
        other => anyhow::Error::new(other),
    }
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    if !args.session.exists() {
        let path = std::path::absolute(&args.session).unwrap_or_else(|_| args.session.clone());
        let hint = if args.session.as_os_str() == DEFAULT_SESSION {
            " (the default, the session bundled with the repository: run from its root, or give SESSION)"
        } else {
            ""
        };
        return Err(UsageError(format!("SESSION: no session directory {}{hint}", path.display())).into());
    }
    let files = SessionFiles::resolve(&args.session, None, None, None).map_err(usage_or_error)?;
    let session = LoadedSession::load(files, &[]).map_err(usage_or_error)?;
    let scheduler = match args.scheduler {
        Scheduler::Levels => SchedulerKind::Levels,
        Scheduler::Baseline => SchedulerKind::Baseline,
    };
    eprintln!(
        "hrc: bench replay: {} with the {} scheduler, {} runs and one recorded",
        session.files.bag.display(),
        scheduler.name(),
        args.repeat
    );
    let record_to = std::env::temp_dir().join(format!("hrc-bench-replay-{}.mcap", std::process::id()));
    let result = bench::replay(&session, scheduler, args.repeat as usize, &record_to);
    let _ = std::fs::remove_file(&record_to);
    let r = result.map_err(usage_or_error)?;
    if args.json {
        print_json(&serde_json::to_value(&r)?)?;
        return Ok(Outcome::Complete);
    }
    let mut out = std::io::stdout().lock();
    let factors: Vec<String> = r.realtime_factors.iter().map(|f| format!("{f:.0}x")).collect();
    writeln!(
        out,
        "{} ({}): {:.3} s simulated, {} ticks, {} maps",
        r.session,
        r.scheduler.name(),
        r.replayed_s,
        r.ticks,
        r.maps
    )?;
    writeln!(
        out,
        "realtime factor {:.0}x (median of {}: {}), {:.3} s wall, {:.2} us per tick",
        r.realtime_factor,
        r.repeat,
        factors.join(" "),
        r.wall_s,
        r.tick_us
    )?;
    layers_table(&mut out, &r.layers, &r.layer_shares, r.wall_s)?;
    writeln!(
        out,
        "with the log's task events read first: {:.3} s wall, realtime factor {:.0}x",
        r.session_wall_s, r.session_realtime_factor
    )?;
    let c = &r.recording;
    writeln!(
        out,
        "recording the log: {:.3} s wall ({:+.3} s, {:+.0} %), realtime factor {:.0}x, recorder {:.3} s, {:.1} MB",
        c.wall_s,
        c.extra_s,
        c.extra_share * 100.0,
        c.realtime_factor,
        c.recorder_s,
        c.bytes as f64 / 1e6
    )?;
    if !r.deterministic {
        writeln!(out, "warning: the runs' summaries differ (the replay should be deterministic)")?;
    }
    Ok(Outcome::Complete)
}
