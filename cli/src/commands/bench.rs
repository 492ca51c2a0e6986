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
