//! `hrc bench replan`: Alg. 2 around a walking human, in the closed loop.

use std::io::Write;

use hrc_core::bench::{self, ReplanSetup};
use serde_json::json;

use super::layers_table;
use crate::commands::plan::TimingArg;
use crate::commands::print_json;
use crate::exit::Outcome;

/// Alg. 2 in a UR10e cell (a table, a machine, the floor: datasets/scenes/ur10e-cell.yaml),
/// run through the replay engine: the safety layer (Fig. 4's SSM parameters), the scheduler,
/// Alg. 2, the scaler (Alg. 3) and the simulated arm on one 500 Hz clock.
///
/// A seeded human, 1.75 m tall, walks at up to --human-speed-mps into the gap between table
/// and machine, which the robot's path crosses, and away again; their voxel map (cell frame,
/// 5 cm) arrives at 15 Hz. The robot goes back and forth between a pick over the table and a
/// place at the machine (both drawn by seeded sampling): a job of robot tasks in a chain,
/// each five pick-and-place cycles, long enough to fill --sim-s. Each motion is planned on the
/// static cell; at each map Alg. 2 checks --horizon-steps steps of 50 ms ahead (the paper's
/// 20) and replans around the human with d_adm 0.1 m; a failed replan (tmpFail) is retried
/// after 1 s. Plans, replans and retries draw at most --budget samples, so the same seed gives
/// the same counts on any machine; their wall times are measured (the paper: 20 ms per
/// replan on average). A robot task that fails (a motion refused or unreachable on the static
/// cell) abandons the rest of the chain and the run ends early: robot_failures says why.
///
/// JSON keys: setup, tasks, tasks_finished, schedule_ms, replayed_s, ticks, maps, motions,
/// motions_failed, plan_us, replans {count, solved, tmp_fails, retries, retries_solved, fails,
/// late_brakes},
/// replan_us and replan_solved_us {median, p95, p99, max}, median_us, p95_us, max_us (of
/// replan_us), tmp_fail_why {goal, start, no_path, refused}, safety {violations {count,
/// duration_s, worst_mps, outside_give_ups}, stop_s, slowed_s, accel_relaxed_ticks,
/// min_distance_m, min_margin_mps, stale_maps, path_gap_rad}, wall_s, realtime_factor, layers, layer_shares.
///
/// Build with --release for meaningful times:
///
///   cargo run --release -p hrc-cli -- bench replan --json
///
///   hrc bench replan --sim-s 60 --seed 2
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated time, s.
    #[arg(long, default_value_t = ReplanSetup::default().sim_s, value_parser = crate::commands::positive)]
    sim_s: f64,
    /// Fastest walking speed of the human, m/s.
    #[arg(long, default_value_t = ReplanSetup::default().human_max_speed_mps, value_parser = crate::commands::positive)]
    human_speed_mps: f64,
    /// Steps of 50 ms checked ahead at each map (h_P).
    #[arg(long, default_value_t = ReplanSetup::default().horizon_steps as u64, value_parser = clap::value_parser!(u64).range(1..))]
    horizon_steps: u64,
    /// Samples a plan, replan or retry may draw (the cell's plan.budget).
    #[arg(long, default_value_t = ReplanSetup::default().budget as u64, value_parser = clap::value_parser!(u64).range(1..))]
    budget: u64,
    /// Seeds the poses, the human's walk and the planner.
    #[arg(long, default_value_t = ReplanSetup::default().seed)]
    seed: u64,
    /// How Alg. 2 times its plans, replans and retries (the time of a replan includes it).
    #[arg(long, value_enum, default_value_t = TimingArg::RestToRest)]
    timing: TimingArg,
    /// Sampled checks while the trees grow and while shortcutting, m of sphere travel (the
    /// planner's default); 0 certifies every edge as it is tried. The paths kept are certified
    /// either way, so the counts barely move.
    #[arg(long, default_value_t = ReplanSetup::default().sampled_m, value_parser = crate::commands::non_negative)]
    sampled_m: f64,
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let setup = ReplanSetup {
        sim_s: args.sim_s,
        human_max_speed_mps: args.human_speed_mps,
        horizon_steps: args.horizon_steps as usize,
        budget: args.budget as usize,
        seed: args.seed,
        timing: args.timing.into(),
        sampled_m: args.sampled_m,
        ..ReplanSetup::default()
    };
    eprintln!(
        "hrc: bench replan: {} s of a UR10e cell with a human walking at up to {} m/s",
        setup.sim_s, setup.human_max_speed_mps
    );
    let r = bench::replan(&setup)?;
    if args.json {
        let mut v = serde_json::to_value(&r)?;
        if let Some(o) = v.as_object_mut() {
            o.insert("median_us".into(), json!(r.replan_us.median));
            o.insert("p95_us".into(), json!(r.replan_us.p95));
            o.insert("max_us".into(), json!(r.replan_us.max));
        }
        print_json(&v)?;
        return Ok(Outcome::Complete);
    }
    let mut out = std::io::stdout().lock();
    let p = &r.replans;
    let w = &r.tmp_fail_why;
    let s = &r.safety;
    writeln!(
        out,
        "{:.1} s simulated ({} maps), {} of {} tasks finished, {} motions ({} failed), static plans median {:.0} us",
        r.replayed_s, r.maps, r.tasks_finished, r.tasks, r.motions, r.motions_failed, r.plan_us.median
    )?;
    writeln!(
        out,
        "replans: {} ({} solved, {} tmpFail, {} braked past q_free), median {:.0} us, p95 {:.0} us, max {:.0} us; solved ones median {:.0} us",
        p.count,
        p.solved,
        p.tmp_fails,
        p.late_brakes,
        r.replan_us.median,
        r.replan_us.p95,
        r.replan_us.max,
        r.replan_solved_us.median
    )?;
    writeln!(
        out,
        "tmpFail: goal within d_adm of the human {}, q_free within it {}, no path in the budget {}, refused {}; retries {} ({} solved)",
        w.goal, w.start, w.no_path, w.refused, p.retries, p.retries_solved
    )?;
    writeln!(
        out,
        "safety: {} violations ({} outside give-ups), held {:.1} s, slowed {:.1} s, acceleration limits given up {} ticks, arm at most {:.2} mrad off its path",
        s.violations.count,
        s.violations.outside_give_ups,
        s.stop_s,
        s.slowed_s,
        s.accel_relaxed_ticks,
        s.path_gap_rad * 1e3
    )?;
    writeln!(out, "realtime factor {:.0}x ({:.2} s wall)", r.realtime_factor, r.wall_s)?;
    layers_table(&mut out, &r.layers, &r.layer_shares, r.wall_s)?;
    Ok(Outcome::Complete)
}
