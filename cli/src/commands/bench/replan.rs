//! `hrc bench replan`: Alg. 2 around a walking human.

use std::io::Write;

use hrc_core::bench::{self, ReplanSetup};
use serde_json::json;

use crate::commands::print_json;
use crate::exit::Outcome;

/// Alg. 2 in a UR10e cell (a table, a machine, the floor) with a seeded human, 1.8 m tall,
/// walking across the robot's path at up to --human-speed-mps: maps at 15 Hz, 20 steps of 50 ms checked
/// ahead (the paper's setting), d_adm 0.1 m. The robot goes back and forth between a pick over
/// the table and a place at the machine, each motion planned on the static cell and replanned
/// around the human, executed at its nominal timing; the paper reports 20 ms per
/// replan on average.
///
///   cargo run --release -p hrc-cli -- bench replan --json
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated time, s.
    #[arg(long, default_value_t = 600.0, value_parser = crate::commands::positive)]
    sim_s: f64,
    /// Fastest walking speed of the human, m/s.
    #[arg(long, default_value_t = 2.0, value_parser = crate::commands::positive)]
    human_speed_mps: f64,
    /// Steps checked ahead (h_P).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    horizon_steps: u64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let setup = ReplanSetup {
        sim_s: args.sim_s,
        human_max_speed_mps: args.human_speed_mps,
        horizon_steps: args.horizon_steps as usize,
        seed: args.seed,
        ..ReplanSetup::default()
    };
    eprintln!(
        "hrc: bench replan: {} s of a UR10e cell with a human walking at up to {} m/s",
        setup.sim_s, setup.human_max_speed_mps
    );
    let r = bench::replan(&setup);
    if args.json {
        let mut v = serde_json::to_value(&r)?;
        if let Some(o) = v.as_object_mut() {
            o.insert(
                "replan_us".into(),
                json!({ "median_us": r.replan_us.median, "p95_us": r.replan_us.p95, "max_us": r.replan_us.max }),
            );
            o.insert("median_us".into(), json!(r.replan_us.median));
            o.insert("p95_us".into(), json!(r.replan_us.p95));
            o.insert("max_us".into(), json!(r.replan_us.max));
        }
        print_json(&v)?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{} maps, {} motions started, {} completed, {} failed",
            r.maps, r.motions_started, r.motions_completed, r.motions_failed
        )?;
        writeln!(
            out,
            "replans: {} (median {:.0} us, p95 {:.0} us, max {:.0} us), {} found a way (median {:.0} us, p95 {:.0} us, max {:.0} us)",
            r.replans,
            r.replan_us.median,
            r.replan_us.p95,
            r.replan_us.max,
            r.replans_solved,
            r.replan_solved_us.median,
            r.replan_solved_us.p95,
            r.replan_solved_us.max
        )?;
        writeln!(
            out,
            "tmpFail {} (goal within d_adm of the human {}, q_free within it {}, no path in time {}), retries {} ({} solved); {} brakes beyond the acceleration limits",
            r.tmp_fails, r.blocked_goal, r.blocked_start, r.no_path, r.retries, r.retries_solved, r.hard_brakes
        )?;
        writeln!(
            out,
            "merges continuous: {} (largest junction jump {:.1e} rad, {:.1e} rad/s, {:.1e} rad/s^2; largest tick step {:.4} rad, limit {:.4})",
            r.continuous,
            r.junction_jump[0],
            r.junction_jump[1],
            r.junction_jump[2],
            r.max_tick_position_step_rad,
            r.tick_position_step_limit_rad
        )?;
    }
    Ok(Outcome::Complete)
}
