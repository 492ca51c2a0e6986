//! `hrc bench`: the speed targets, measured on seeded workloads, with JSON output.

use std::io::Write;

use hrc_core::bench;
use serde_json::json;

use super::print_json;
use super::robot::load_model;
use crate::exit::Outcome;

/// Benchmarks of the real-time and planning parts. Figures vary with the machine: compare
/// them with a baseline measured in the same run (each benchmark reports its own).
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: BenchCommand,
}

#[derive(Debug, clap::Subcommand)]
enum BenchCommand {
    Scaler(ScalerArgs),
    Schedule(ScheduleArgs),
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
    }
}

fn scaler(args: &ScalerArgs) -> anyhow::Result<Outcome> {
    let model = load_model(&args.robot, None)?;
    let reference_ticks = args.reference_ticks.unwrap_or((args.ticks / 10).max(1));
    eprintln!("hrc: bench scaler: {} ticks on {}, then {} with the clarabel reference", args.ticks, model.name, reference_ticks);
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
        writeln!(out, "scaler tick, {} ({} speed points), {} ticks, {} with acceleration limits given up", r.robot, r.speed_points, r.ticks, r.infeasible_ticks)?;
        writeln!(out, "  fast path: median {:.0} ns, p99 {:.0} ns, max {:.0} ns", r.tick_ns.median, r.tick_ns.p99, r.tick_ns.max)?;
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

/// Solve times of the two scheduling models (Eq. 16 and the disjunctive baseline) with every
/// MILP backend built in: the mock-up's nominal plan and its reschedule after the T3 failure,
/// and seeded random jobs. The paper reports 0.03 s for the Eq. 16 reschedule and 31.6 s for
/// its baseline, with CBC.
///
///   cargo run --release -p hrc-cli --features highs -- bench schedule --json
#[derive(Debug, clap::Args)]
pub struct ScheduleArgs {
    /// Sizes of the random jobs, tasks.
    #[arg(long, value_delimiter = ',', default_value = "10,20,40,80")]
    sizes: Vec<usize>,
    /// Runs per case (the median is reported; one run when a solve takes over a second).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
    repeat: u64,
    /// Time limit of every solve, s: a case that reaches it reports status "time_limit".
    #[arg(long, default_value_t = 10.0)]
    time_limit_s: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

const MOCKUP: &str = include_str!("../../../datasets/jobs/mockup.toml");
const MOCKUP_T3: &str = include_str!("../../../datasets/jobs/mockup-t3-fails.toml");

pub fn schedule(args: &ScheduleArgs) -> anyhow::Result<Outcome> {
    let mockup = hrc_core::schedule::Job::parse(MOCKUP, "datasets/jobs/mockup.toml")?;
    let events = hrc_core::schedule::Events::parse(MOCKUP_T3, "datasets/jobs/mockup-t3-fails.toml", &mockup)?;
    let cases = bench::schedule(&mockup, &events, &args.sizes, args.repeat as usize, args.time_limit_s, args.seed, |what| eprintln!("hrc: bench schedule: {what}"));
    if args.json {
        let backends: Vec<&str> = hrc_core::schedule::Backend::available().iter().map(|b| b.name()).collect();
        print_json(&json!({ "backends": backends, "time_limit_s": args.time_limit_s, "seed": args.seed, "cases": serde_json::to_value(&cases)? }))?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(out, "{:<18} {:>5} {:<9} {:<8} {:>12} {:>5} {:>10}  status", "case", "tasks", "model", "solver", "solve_ms", "runs", "objective")?;
        for c in &cases {
            let obj = c.objective.map_or("-".to_owned(), |o| format!("{o:.4}"));
            writeln!(out, "{:<18} {:>5} {:<9} {:<8} {:>12.3} {:>5} {:>10}  {}", c.case, c.tasks, c.model, c.solver, c.solve_ms, c.runs, obj, c.status)?;
        }
    }
    Ok(Outcome::Complete)
}
