//! `hrc bench planner`: the MotionBenchMaker UR5 problems.

use std::io::Write;
use std::path::PathBuf;

use hrc_core::bench::{self, FamilyBench};
use hrc_core::plan::{AllowedPairs, CollisionChecker, DynamicDomain, PlannerConfig, RrtConfig, Scene, mbm};
use hrc_core::robot::load_urdf;
use serde_json::json;

use crate::commands::print_json;
use crate::exit::{Outcome, UsageError};

/// The set bundled with the repository, from its root.
const DEFAULT_MBM: &str = "datasets/benchmarks/mbm-ur5";

/// RRT-Connect on the MotionBenchMaker UR5 problems (7 families x 100), with the spherized UR5
/// and the SRDF of the benchmark directory; by default the set bundled with the repository,
/// datasets/benchmarks/mbm-ur5, found from the current directory (run from the repository's
/// root). A problem is valid when its start and goal are within the limits and collision-free
/// (valid); valid_vamp_rules counts them by the rules of VAMP's published 608 instead
/// (hrc_core::plan::mbm::VampRules, the benchmark's README says why they differ).
/// The paths returned are certified (every edge free along its whole length);
/// every solved path is re-checked independently by plain sampling at --recheck-m of sphere
/// travel, a quarter of the 2 cm a sampling checker would use (invalid_paths). VAMP reports all
/// 608 valid problems solved, median 39 us, on a much faster CPU; OMPL/MoveIt RRT-Connect is
/// reported at 80-130 ms.
///
///   cargo run --release -p hrc-cli -- bench planner --json
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The benchmark directory (ur5_spherized.urdf, ur5.srdf, problems/); a relative path is
    /// taken from the current directory.
    #[arg(long, value_name = "DIR", default_value = DEFAULT_MBM)]
    mbm: PathBuf,
    /// Only this family (e.g. bookshelf_small).
    #[arg(long)]
    family: Option<String>,
    /// Only the first N problems of each family (a quick look).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    first: Option<u64>,
    /// Time limit per problem, s.
    #[arg(long, default_value_t = 1.0, value_parser = crate::commands::positive)]
    time_limit_s: f64,
    /// Re-check every solved path by sampling configurations at most this far apart (travel of
    /// any robot sphere), m.
    #[arg(long, default_value_t = 0.005, value_parser = crate::commands::positive)]
    recheck_m: f64,
    /// Longest edge RRT-Connect grows by, rad.
    #[arg(long, default_value_t = RrtConfig::default().range_rad, value_parser = crate::commands::positive)]
    range: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Check edges by plain sampling at this sphere travel (m) while the trees grow and while
    /// shortcutting, and certify only the edges of the shortcut path (when one fails, shortcut
    /// again by certified checks: reshortcut; when what that keeps of the trees fails too,
    /// plan again by certified checks: replanned). planning_us then ends with a path not yet
    /// certified, and simplify_us includes its certification (total_us is the sum). 0
    /// certifies every edge as it is tried. Measured on this set: 0.1 m (the planner's default,
    /// as in hrc plan and replays) takes 0.5-0.63 of the median of certifying every edge;
    /// 0.02 m is slower than certifying, 0.15 and 0.2 m fail certification more often and cost
    /// more.
    #[arg(long, default_value_t = hrc_core::plan::SAMPLED_M, value_parser = crate::commands::non_negative)]
    sampled_m: f64,
    /// Grow the smaller of the two trees (true), or let them take turns (false).
    #[arg(long, default_value_t = RrtConfig::default().balance, action = clap::ArgAction::Set, value_name = "BOOL")]
    balance: bool,
    /// Dynamic-domain sampling: RADIUS,ALPHA,MIN_RADIUS (rad, relative, rad), or off.
    #[arg(long, default_value_t = DomainArg(RrtConfig::default().dynamic_domain), value_name = "R,ALPHA,MIN|off", value_parser = dynamic_domain)]
    dynamic_domain: DomainArg,
    /// Plan each problem N times and report its fastest wall times: the seeded plan is the
    /// same every time (repeat_mismatches counts any that is not, which only the time limit
    /// can cause), so the other figures do not change. On a machine shared with other work,
    /// 3 or more make the times that of the planner rather than of the other work.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    #[arg(long)]
    json: bool,
}

/// `--dynamic-domain`: `None` for off.
#[derive(Debug, Clone, Copy)]
struct DomainArg(Option<DynamicDomain>);

/// As [`dynamic_domain`] reads it.
impl std::fmt::Display for DomainArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            None => f.write_str("off"),
            Some(d) => write!(f, "{},{},{}", d.radius_rad, d.alpha, d.min_radius_rad),
        }
    }
}

fn dynamic_domain(s: &str) -> Result<DomainArg, String> {
    if s == "off" {
        return Ok(DomainArg(None));
    }
    let parts: Vec<&str> = s.split(',').collect();
    let [radius, alpha, min] = parts[..] else {
        return Err(format!("expected RADIUS,ALPHA,MIN_RADIUS or off, got {s:?}"));
    };
    let (radius_rad, alpha, min_radius_rad) =
        (crate::commands::positive(radius)?, crate::commands::non_negative(alpha)?, crate::commands::positive(min)?);
    if alpha >= 1.0 || min_radius_rad > radius_rad {
        return Err(format!("expected ALPHA below 1 and MIN_RADIUS at most RADIUS, got {s:?}"));
    }
    Ok(DomainArg(Some(DynamicDomain { radius_rad, alpha, min_radius_rad })))
}

fn family_json(f: &FamilyBench) -> serde_json::Value {
    let p = |x: &bench::Percentiles| json!({ "median": x.median, "p95": x.p95, "max": x.max });
    json!({
        "family": f.family,
        "problems": f.problems,
        "valid": f.valid,
        "valid_vamp_rules": f.valid_vamp_rules,
        "solved": f.solved,
        "invalid_paths": f.invalid_paths,
        "planning_us": p(&f.planning_us),
        "simplify_us": p(&f.simplify_us),
        "total_us": p(&f.total_us),
        "waypoints_median": f.waypoints_median,
        "reshortcut": f.reshortcut,
        "replanned": f.replanned,
        "unsolved": f.unsolved,
        "duration_s_total": f.duration_s_total,
        "invalid_trajectories": f.invalid_trajectories,
        "sharp_corners": f.sharp_corners,
        "untimed": f.untimed,
        "repeat_mismatches": f.repeat_mismatches,
    })
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    if !args.mbm.is_dir() {
        let path = std::path::absolute(&args.mbm).unwrap_or_else(|_| args.mbm.clone());
        let hint = if args.mbm.as_os_str() == DEFAULT_MBM {
            " (the default, the set bundled with the repository: run from its root, or give --mbm DIR)"
        } else {
            ""
        };
        return Err(UsageError(format!("--mbm: no benchmark directory {}{hint}", path.display())).into());
    }
    let urdf = args.mbm.join("ur5_spherized.urdf");
    let model = load_urdf(&urdf, &Default::default())?;
    let allowed = AllowedPairs::load(&args.mbm.join("ur5.srdf"))?;
    let vamp = mbm::VampRules::new(&model, &allowed, &urdf)?;
    eprintln!("hrc: bench planner: loading problems from {}", args.mbm.display());
    let mut problems = mbm::load_problems(&args.mbm, &model, args.family.as_deref())?;
    if let Some(n) = args.first {
        let mut seen: std::collections::BTreeMap<String, u64> = Default::default();
        problems.retain(|p| {
            let k = seen.entry(p.family.clone()).or_default();
            *k += 1;
            *k <= n
        });
    }
    let checker = CollisionChecker::new(model, Scene::default(), Some(&allowed));
    let config = PlannerConfig {
        rrt: RrtConfig {
            range_rad: args.range,
            time_limit_s: args.time_limit_s,
            seed: args.seed,
            sampled_m: RrtConfig::sampled_m_or_certified(args.sampled_m),
            balance: args.balance,
            dynamic_domain: args.dynamic_domain.0,
            ..RrtConfig::default()
        },
        ..PlannerConfig::default()
    };
    eprintln!("hrc: bench planner: {} problems", problems.len());
    let r = bench::planner_mbm(problems, checker, vamp, config, args.recheck_m, args.repeat as usize, |f| {
        eprintln!(
            "hrc: bench planner: {}: {}/{} valid solved ({} valid by VAMP's rules), median {:.0} us",
            f.family, f.solved, f.valid, f.valid_vamp_rules, f.planning_us.median
        );
    });
    if args.json {
        let mut v = family_json(&r.all);
        if let Some(o) = v.as_object_mut() {
            o.remove("family");
            o.insert("families".into(), r.families.iter().map(family_json).collect());
            o.insert("time_limit_s".into(), json!(args.time_limit_s));
            o.insert("recheck_m".into(), json!(args.recheck_m));
            o.insert("seed".into(), json!(args.seed));
            o.insert("repeat".into(), json!(args.repeat));
            o.insert("sampled_m".into(), json!(args.sampled_m));
            o.insert("balance".into(), json!(args.balance));
            o.insert("dynamic_domain".into(), json!(args.dynamic_domain.0));
        }
        print_json(&v)?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{:<18} {:>8} {:>6} {:>10} {:>7} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "family",
            "problems",
            "valid",
            "valid_vamp",
            "solved",
            "invalid",
            "plan_med",
            "plan_p95",
            "plan_max",
            "simp_med",
            "total_med"
        )?;
        for f in r.families.iter().chain([&r.all]) {
            writeln!(
                out,
                "{:<18} {:>8} {:>6} {:>10} {:>7} {:>8} {:>8.0}us {:>8.0}us {:>8.0}us {:>8.0}us {:>8.0}us",
                f.family,
                f.problems,
                f.valid,
                f.valid_vamp_rules,
                f.solved,
                f.invalid_paths,
                f.planning_us.median,
                f.planning_us.p95,
                f.planning_us.max,
                f.simplify_us.median,
                f.total_us.median
            )?;
        }
        if args.repeat > 1 {
            writeln!(out, "times: the fastest of {} runs of each problem", args.repeat)?;
        }
        if r.all.repeat_mismatches > 0 {
            writeln!(
                out,
                "{} problems gave another path in a repeated run (the time limit bound); their times are those of the runs that agreed",
                r.all.repeat_mismatches
            )?;
        }
    }
    Ok(Outcome::Complete)
}
