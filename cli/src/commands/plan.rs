//! `hrc plan`: one collision-free joint-space motion in a static scene.

use std::path::{Path, PathBuf};

use hrc_core::plan::timing::{self, KNOT_RATE_HZ, limits};
use hrc_core::plan::{AllowedPairs, CollisionChecker, PlanError, Planner, PlannerConfig, RrtConfig, Scene, Timing};
use hrc_core::scale::JointTrajectory;
use serde_json::json;

use super::print_json;
use super::robot::{load_model, parse_q};
use crate::exit::{Outcome, UsageError};

/// Plan a collision-free motion with RRT-Connect, shortcut it and time it.
///
/// The scene is a MoveIt planning-scene YAML file (boxes, cylinders and spheres, in the
/// robot's base frame). The path is RRT-Connect in joint space; every edge is checked with
/// certainty, not by samples: the clearance of each probed configuration bounds how far every
/// robot sphere may move before it could touch anything, and the checker probes until those
/// bounds cover the whole edge. The path is then shortcut and timed at the joint speed and
/// acceleration limits: by default blended (through the waypoints without stopping, on the
/// segments with a certified arc at each corner, time-optimal along that path by TOPP-RA), or
/// rest-to-rest (a minimum-jerk move per segment, stopping at each waypoint). The same seed
/// gives the same path and trajectory.
///
///   hrc plan --robot ur10e --scene datasets/scenes/ur10e-cell.yaml --start=-2.478,-0.144,-0.344,1.441,0.982,1.399 --goal=-0.607,2.579,2.056,2.347,-0.626,2.112
///
/// Exit codes: 0 a path was found; 1 no path within the time limit; 2 a file that cannot be
/// read or is wrong, or a start or goal outside the limits or in collision, which it names.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// ur3e, ur5e, ur10e, ur16e, or a path to a .urdf file.
    #[arg(long)]
    robot: String,
    /// The tip link of a URDF model (default: the child of the last movable joint).
    #[arg(long)]
    tip: Option<String>,
    /// The SRDF whose disable_collisions pairs are left out of self-collision checking.
    /// Without it, self-collision is not checked.
    #[arg(long)]
    srdf: Option<PathBuf>,
    /// MoveIt planning-scene YAML file with the static obstacles.
    #[arg(long)]
    scene: PathBuf,
    /// Start joint values, comma-separated, in the model's joint order (rad).
    #[arg(long, allow_hyphen_values = true)]
    start: String,
    /// Goal joint values, comma-separated (rad).
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Give up after this long, s.
    #[arg(long, default_value_t = RrtConfig::default().time_limit_s, value_parser = super::positive)]
    time_limit_s: f64,
    /// Longest edge RRT-Connect grows by, rad (joint-space norm).
    #[arg(long, default_value_t = RrtConfig::default().range_rad, value_parser = super::positive)]
    range: f64,
    /// Check edges by plain sampling at this sphere travel (m) while the trees grow and while
    /// shortcutting, and certify only the edges of the shortcut path, falling back to
    /// certified checks when one fails; 0 certifies every edge as it is tried. The path
    /// returned is certified either way. Sampling pays in cluttered scenes (MotionBenchMaker
    /// UR5: 0.5-0.63 of the certified median); in open ones, where the certified check steps
    /// by the clearance, it can cost more.
    #[arg(long, default_value_t = hrc_core::plan::SAMPLED_M, value_parser = super::non_negative)]
    sampled_m: f64,
    /// How the path is timed.
    #[arg(long, value_enum, default_value_t = TimingArg::Blended)]
    timing: TimingArg,
    /// Write the timed trajectory to FILE as CSV at 500 Hz (and its last instant): `t_s`, then
    /// `q_1..q_n` (rad), `qd_1..qd_n` (rad/s), `qdd_1..qdd_n` (rad/s^2).
    #[arg(long, value_name = "FILE")]
    trajectory_csv: Option<PathBuf>,
    /// Print one JSON object: solved, planning_us, simplify_us, waypoints, duration_s, timing,
    /// limits {velocity, acceleration} per joint, raw_waypoints, samples, robot, seed,
    /// sampled_m, and for blended timing `blend` {dilation: the uniform slow-down the limit
    /// check of the knots needed (1 = none), sharp_corners: corners passed at rest,
    /// time_optimal_s: the time-optimal duration along the same path at the same limits}.
    #[arg(long)]
    json: bool,
}

/// `--timing`, for the commands that time paths.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TimingArg {
    RestToRest,
    Blended,
}

impl From<TimingArg> for Timing {
    fn from(t: TimingArg) -> Self {
        match t {
            TimingArg::RestToRest => Timing::RestToRest,
            TimingArg::Blended => Timing::Blended,
        }
    }
}

/// `trajectory` sampled at [`KNOT_RATE_HZ`] from its start, and at its end, as CSV.
fn write_csv(path: &Path, trajectory: &JointTrajectory) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let n = trajectory.dof();
    let names = |p: &str| (1..=n).map(|j| format!("{p}_{j}")).collect::<Vec<_>>().join(",");
    let mut out = format!("t_s,{},{},{}\n", names("q"), names("qd"), names("qdd"));
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let steps = (trajectory.duration_s() * KNOT_RATE_HZ).floor() as usize;
    let mut times: Vec<f64> = (0..=steps).map(|k| k as f64 / KNOT_RATE_HZ).collect();
    if times.last().is_some_and(|&t| t < trajectory.duration_s()) {
        times.push(trajectory.duration_s());
    }
    for t in times {
        trajectory.eval(trajectory.start_s() + t, &mut q, &mut v, &mut a);
        let row = [t].iter().chain(&q).chain(&v).chain(&a).map(|x| format!("{x}")).collect::<Vec<_>>().join(",");
        let _ = writeln!(out, "{row}");
    }
    std::fs::write(path, out).map_err(|e| anyhow::anyhow!("--trajectory-csv {}: {e}", path.display()))
}

/// The checker for a model and scene, with the SRDF's pairs if given.
pub fn load_checker(
    robot: &str,
    tip: Option<&str>,
    srdf: Option<&Path>,
    scene: Scene,
) -> anyhow::Result<CollisionChecker> {
    let model = load_model(robot, tip)?;
    let allowed = srdf.map(AllowedPairs::load).transpose()?;
    if allowed.is_none() {
        eprintln!("hrc: note: no --srdf: self-collision is not checked");
    }
    Ok(CollisionChecker::new(model, scene, allowed.as_ref()))
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let scene = Scene::load(&args.scene)?;
    let checker = load_checker(&args.robot, args.tip.as_deref(), args.srdf.as_deref(), scene)?;
    let start = parse_q(checker.model(), "--start", &args.start)?;
    let goal = parse_q(checker.model(), "--goal", &args.goal)?;
    let config = PlannerConfig {
        rrt: RrtConfig {
            range_rad: args.range,
            time_limit_s: args.time_limit_s,
            seed: args.seed,
            sampled_m: RrtConfig::sampled_m_or_certified(args.sampled_m),
            ..RrtConfig::default()
        },
        ..PlannerConfig::default()
    };
    let mut planner = Planner::new(checker, config);
    let planned = planner.plan(&start, &goal, false).map_err(|e| match e {
        PlanError::InCollision { .. } | PlanError::BadConfiguration { .. } => {
            anyhow::Error::new(UsageError(hrc_core::error_chain(&e)))
        }
        other => other.into(),
    })?;
    // Blended: also how far the knots' limit check slowed it, and the time-optimal duration
    // along the same path (TOPP-RA on a finer grid), so a user sees what the timing gives up.
    let (trajectory, blend) = match (planned.path.as_deref(), Timing::from(args.timing)) {
        (Some(p), Timing::Blended) => match planner.time_blended(p, false) {
            Some(b) => {
                let optimal_s = timing::time_optimal_s(planner.checker.model(), &b.path);
                let report =
                    json!({ "dilation": b.dilation, "sharp_corners": b.sharp_corners, "time_optimal_s": optimal_s });
                (Some(b.trajectory), report)
            }
            None => (None, serde_json::Value::Null),
        },
        (Some(p), how) => (planner.time(p, how, false), serde_json::Value::Null),
        (None, _) => (None, serde_json::Value::Null),
    };
    let duration_s = trajectory.as_ref().map_or(0.0, JointTrajectory::duration_s);
    if let (Some(file), Some(t)) = (&args.trajectory_csv, &trajectory) {
        write_csv(file, t)?;
    }
    let model = planner.checker.model();
    let (velocity, acceleration) = limits(model);
    let waypoints = planned.path.clone().unwrap_or_default();
    if args.json {
        print_json(&json!({
            "solved": planned.path.is_some(),
            "planning_us": planned.planning_us,
            "simplify_us": planned.simplify_us,
            "waypoints": waypoints,
            "duration_s": duration_s,
            "timing": Timing::from(args.timing),
            "blend": blend,
            "limits": { "velocity": velocity, "acceleration": acceleration },
            "raw_waypoints": planned.raw_waypoints,
            "samples": planned.samples,
            "robot": model.name,
            "seed": args.seed,
            "sampled_m": args.sampled_m,
        }))?;
    } else if planned.path.is_some() {
        println!(
            "solved in {:.0} us (+ {:.0} us shortcutting): {} waypoints (from {}), {:.3} s at the joint limits ({})",
            planned.planning_us,
            planned.simplify_us,
            waypoints.len(),
            planned.raw_waypoints,
            duration_s,
            if matches!(args.timing, TimingArg::Blended) { "blended" } else { "rest to rest" }
        );
        for q in &waypoints {
            println!("  {}", q.iter().map(|v| format!("{v:.6}")).collect::<Vec<_>>().join(","));
        }
    }
    if planned.path.is_none() {
        anyhow::bail!("no path found within {} s ({} samples)", args.time_limit_s, planned.samples);
    }
    Ok(Outcome::Complete)
}
