//! `hrc bench`: the speed targets, measured on seeded workloads, with JSON output.

mod planner;
mod replan;
mod replay;

use std::io::Write;

use hrc_core::bench::{self, LayerShares};
use hrc_core::replay::summary::Layers;
use serde_json::json;

use super::print_json;
use super::robot::load_model;
use crate::exit::Outcome;

/// Benchmarks of the real-time, scheduling, planning and log-reading parts.
///
/// Figures vary with the machine: compare them with the baseline each benchmark measures in
/// the same run, and build with --release.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: BenchCommand,
}

#[derive(Debug, clap::Subcommand)]
enum BenchCommand {
    Scaler(ScalerArgs),
    Schedule(ScheduleArgs),
    Read(ReadArgs),
    Planner(planner::Args),
    Replan(replan::Args),
    Replay(replay::Args),
}

/// The trajectory scaler's tick (Alg. 3): FK, the modified Jacobians of every speed point, the
/// v_max filter and the Eq. 17 fast path, in closed loop with the simulated arm on seeded
/// random moves and safety inputs. The clarabel reference runs on the same workload in the
/// same run (reference_tick_ns_*). Build with --release for meaningful figures:
///
///   cargo run --release -p hrc-cli -- bench scaler --json
#[derive(Debug, clap::Args)]
struct ScalerArgs {
    /// ur3e, ur5e, ur10e, ur16e, or a path to a .urdf file.
    #[arg(long, default_value = "ur10e")]
    robot: String,
    /// Ticks of the fast path.
    #[arg(long, default_value_t = 200_000, value_parser = clap::value_parser!(u64).range(1..))]
    ticks: u64,
    /// Ticks of the clarabel reference (slower; default: a tenth of --ticks).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    reference_ticks: Option<u64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    match &args.command {
        BenchCommand::Scaler(a) => scaler(a),
        BenchCommand::Schedule(a) => schedule(a),
        BenchCommand::Read(a) => read(a),
        BenchCommand::Planner(a) => planner::run(a),
        BenchCommand::Replan(a) => replan::run(a),
        BenchCommand::Replay(a) => replay::run(a),
    }
}

/// The wall seconds of each layer of a replay and their shares of the wall time.
fn layers_table(out: &mut impl Write, l: &Layers, s: &LayerShares, wall_s: f64) -> std::io::Result<()> {
    writeln!(out, "{:<10} {:>10} {:>7}", "layer", "wall_s", "share")?;
    let sum = l.world_s + l.safety_s + l.planner_s + l.scheduler_s + l.scaler_s + l.arm_s + l.recorder_s;
    let other_s = (wall_s - sum).max(0.0);
    for (name, secs, share) in [
        ("world", l.world_s, s.world),
        ("safety", l.safety_s, s.safety),
        ("planner", l.planner_s, s.planner),
        ("scheduler", l.scheduler_s, s.scheduler),
        ("scaler", l.scaler_s, s.scaler),
        ("arm", l.arm_s, s.arm),
        ("recorder", l.recorder_s, s.recorder),
        ("other", other_s, s.other),
    ] {
        writeln!(out, "{name:<10} {secs:>10.4} {:>6.1}%", share * 100.0)?;
    }
    Ok(())
}

fn scaler(args: &ScalerArgs) -> anyhow::Result<Outcome> {
    let model = load_model(&args.robot, None)?;
    let reference_ticks = args.reference_ticks.unwrap_or((args.ticks / 10).max(1));
    eprintln!(
        "hrc: bench scaler: {} ticks on {}, then {} with the clarabel reference",
        args.ticks, model.name, reference_ticks
    );
    let r = bench::scaler(&model, args.ticks, reference_ticks, args.seed);
    if args.json {
        print_json(&json!({
            "robot": r.robot,
            "ticks": r.ticks,
            "speed_points": r.speed_points,
            "infeasible_ticks": r.infeasible_ticks,
            "tick_ns_median": r.tick_ns.median,
            "tick_ns_p99": r.tick_ns.p99,
            "tick_ns_max": r.tick_ns.max,
            "reference_ticks": r.reference_ticks,
            "reference_tick_ns_median": r.reference_tick_ns.median,
            "reference_tick_ns_p99": r.reference_tick_ns.p99,
            "reference_tick_ns_max": r.reference_tick_ns.max,
            "reference_disagreements": r.reference_disagreements,
            "seed": args.seed,
        }))?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "scaler tick, {} ({} speed points), {} ticks, {} with acceleration limits given up",
            r.robot, r.speed_points, r.ticks, r.infeasible_ticks
        )?;
        writeln!(
            out,
            "  fast path: median {:.0} ns, p99 {:.0} ns, max {:.0} ns",
            r.tick_ns.median, r.tick_ns.p99, r.tick_ns.max
        )?;
        writeln!(
            out,
            "  clarabel:  median {:.0} ns, p99 {:.0} ns, max {:.0} ns over {} ticks ({:.1}x the fast median); {} disagreements on alpha",
            r.reference_tick_ns.median,
            r.reference_tick_ns.p99,
            r.reference_tick_ns.max,
            r.reference_ticks,
            r.reference_tick_ns.median / r.tick_ns.median.max(1.0),
            r.reference_disagreements
        )?;
    }
    Ok(Outcome::Complete)
}

/// Solve times of the scheduling models (Eq. 16, the tight disjunctive baseline and the
/// literal disjunctive model after Lippi & Marino) with every MILP backend built in: the
/// mock-up's nominal plan and its reschedule after the T3 failure, and seeded random jobs.
/// The paper reports 0.03 s for the Eq. 16 reschedule and 31.6 s for its baseline, with CBC;
/// the same pair is reported for every backend (paper_pair), CBC's being the paper's.
///
///   cargo run --release -p hrc-cli --features cbc -- bench schedule --json
#[derive(Debug, clap::Args)]
pub struct ScheduleArgs {
    /// Sizes of the random jobs, tasks.
    #[arg(long, value_delimiter = ',', default_value = "10,20,40,80")]
    sizes: Vec<usize>,
    /// Runs per case (the median is reported; a random job runs once when a solve takes over a
    /// second, the mock-up as long as it has taken under 30 s).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
    repeat: u64,
    /// Time limit of every solve, s: a case that reaches it reports status "time_limit".
    /// The mock-up's reschedule is solved without one, as the dispatcher does.
    #[arg(long, default_value_t = 10.0)]
    time_limit_s: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The baseline MILPs measured beside Eq. 16 (comma-separated): tight, literal. Both by
    /// default, the literal one being the paper's comparison.
    #[arg(long, value_enum, value_delimiter = ',', value_name = "MODEL", default_value = "tight,literal")]
    baseline_model: Vec<super::schedule::BaselineModelArg>,
    /// The literal model's big-M.
    #[arg(long, value_name = "M", default_value_t = hrc_core::schedule::DEFAULT_BIG_M, value_parser = super::positive)]
    big_m: f64,
    #[arg(long)]
    json: bool,
}

const MOCKUP: &str = include_str!("../../../datasets/jobs/mockup.toml");
const MOCKUP_T3: &str = include_str!("../../../datasets/jobs/mockup-t3-fails.toml");

pub fn schedule(args: &ScheduleArgs) -> anyhow::Result<Outcome> {
    use hrc_core::schedule::{BaselineModel, SchedulerKind};
    let mockup = hrc_core::schedule::Job::parse(MOCKUP, "datasets/jobs/mockup.toml")?;
    let events = hrc_core::schedule::Events::parse(MOCKUP_T3, "datasets/jobs/mockup-t3-fails.toml", &mockup)?;
    let mut models = vec![SchedulerKind::Levels];
    for &m in &args.baseline_model {
        let kind = SchedulerKind::baseline(BaselineModel::from(m), args.big_m);
        if !models.contains(&kind) {
            models.push(kind);
        }
    }
    let cases = bench::schedule(
        &mockup,
        &events,
        &models,
        &args.sizes,
        args.repeat as usize,
        args.time_limit_s,
        args.seed,
        |what| eprintln!("hrc: bench schedule: {what}"),
    );
    let pairs = bench::reschedule_pairs(&cases);
    let (paper_literal_s, paper_eq16_s) = bench::PAPER_RESCHEDULE_S;
    if args.json {
        let backends: Vec<&str> = hrc_core::schedule::Backend::available().iter().map(|b| b.name()).collect();
        let paper_pair = json!({
            "case": "mockup-reschedule",
            "paper": { "solver": "cbc", "literal_s": paper_literal_s, "eq16_s": paper_eq16_s, "ratio": paper_literal_s / paper_eq16_s },
            "measured": serde_json::to_value(&pairs)?,
        });
        print_json(&json!({
            "backends": backends,
            "time_limit_s": args.time_limit_s,
            "seed": args.seed,
            "big_m": args.big_m,
            "cases": serde_json::to_value(&cases)?,
            "paper_pair": paper_pair,
        }))?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{:<18} {:>5} {:<9} {:<8} {:>12} {:>5} {:>10} {:>18}  status",
            "case", "tasks", "model", "solver", "solve_ms", "runs", "objective", "bin/cont/rows"
        )?;
        for c in &cases {
            let obj = c.objective.map_or("-".to_owned(), |o| format!("{o:.4}"));
            let size = c.model_size.map_or("-".to_owned(), |m| format!("{}/{}/{}", m.binaries, m.continuous, m.rows));
            writeln!(
                out,
                "{:<18} {:>5} {:<9} {:<8} {:>12.3} {:>5} {:>10} {:>18}  {}",
                c.case,
                c.tasks,
                c.milp(),
                c.solver,
                c.solve_ms,
                c.runs,
                obj,
                size,
                c.status
            )?;
        }
        writeln!(
            out,
            "mock-up reschedule, literal / Eq. 16: paper (cbc) {paper_literal_s} s / {paper_eq16_s} s = {:.0}x",
            paper_literal_s / paper_eq16_s
        )?;
        for p in &pairs {
            let ratio = p.ratio.map_or_else(
                || format!("- (literal {}, eq16 {})", p.literal_status, p.eq16_status),
                |r| format!("{r:.0}x"),
            );
            writeln!(out, "  {:<8} {:.1} ms / {:.3} ms = {ratio}", p.solver, p.literal_ms, p.eq16_ms)?;
        }
        if !pairs.iter().any(|p| p.solver == "cbc") {
            writeln!(out, "  cbc      not built in (the paper's solver): rebuild with --features hrc-cli/cbc")?;
        }
    }
    Ok(Outcome::Complete)
}

/// Read a whole log and decode every message of a known type: messages per second and MB/s.
/// With --rosbags, the same log is read and deserialized by the Python rosbags library in the
/// same run (reports/scripts/rosbags_read.py) and the ratio is reported.
///
///   hrc synth js.mcap --duration-s 600 --map-rate-hz 1 --grid 20,20,10
///
///   cargo run --release -p hrc-cli -- bench read js.mcap --rosbags .venv/bin/python --json
#[derive(Debug, clap::Args)]
pub struct ReadArgs {
    bag: std::path::PathBuf,
    /// A Python with rosbags installed, to measure the baseline in the same run.
    #[arg(long, value_name = "PYTHON")]
    rosbags: Option<std::path::PathBuf>,
    /// Reads by hrc; the run with the median time is reported (the machines are shared).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
    repeat: u64,
    #[arg(long)]
    json: bool,
}

const ROSBAGS_SCRIPT: &str = include_str!("../../../reports/scripts/rosbags_read.py");

fn read(args: &ReadArgs) -> anyhow::Result<Outcome> {
    use anyhow::Context;
    let bag = hrc_core::bag::Bag::open(&args.bag)?;
    let mut runs: Vec<_> = (0..args.repeat).map(|_| bench::read(&bag)).collect();
    runs.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
    let seconds_all: Vec<f64> = runs.iter().map(|r| r.seconds).collect();
    let r = runs.swap_remove(runs.len() / 2);
    let baseline = match &args.rosbags {
        None => None,
        Some(py) => {
            eprintln!("hrc: bench read: the same log with rosbags ({})", py.display());
            let out = std::process::Command::new(py)
                .arg("-c")
                .arg(ROSBAGS_SCRIPT)
                .arg(&args.bag)
                .output()
                .with_context(|| format!("running {}", py.display()))?;
            // `python -c` takes the script's arguments after it; sys.argv[1] is the bag.
            if !out.status.success() {
                anyhow::bail!("the rosbags baseline failed: {}", String::from_utf8_lossy(&out.stderr));
            }
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).context("reading the baseline's output")?;
            Some(v)
        }
    };
    let speedup = baseline.as_ref().and_then(|b| b["seconds"].as_f64()).map(|s| s / r.seconds.max(1e-12));
    if args.json {
        print_json(&json!({
            "bag": args.bag.display().to_string(),
            "messages": r.messages,
            "decoded": r.decoded,
            "bytes": r.bytes,
            "seconds": r.seconds,
            "seconds_all": seconds_all,
            "messages_per_s": r.messages_per_s,
            "mb_per_s": r.mb_per_s,
            "problems": r.problems,
            "rosbags": baseline,
            "speedup_vs_rosbags": speedup,
        }))?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{}: {} messages ({} decoded), {:.1} MB in {:.3} s: {:.0} msg/s, {:.1} MB/s",
            args.bag.display(),
            r.messages,
            r.decoded,
            r.bytes as f64 / 1e6,
            r.seconds,
            r.messages_per_s,
            r.mb_per_s
        )?;
        if let (Some(b), Some(x)) = (&baseline, speedup) {
            writeln!(
                out,
                "rosbags: {} messages in {:.3} s; hrc is {x:.1} times faster",
                b["messages"],
                b["seconds"].as_f64().unwrap_or(0.0)
            )?;
        }
    }
    Ok(Outcome::Complete)
}
