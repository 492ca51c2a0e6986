//! `hrc audit`: was the recorded robot within the ISO/TS 15066 speed bound?

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use hrc_core::bag::Bag;
use hrc_core::replay::{AuditConfig, AuditRow, RobotGeometry, audit};
use hrc_core::safety::SafetyConfig;
use hrc_reports::{Table, write_atomically};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde_json::json;

use super::robot::load_model;
use super::ssm::{SsmArgs, params_json};
use super::{non_negative, print_json, report_problems};
use crate::exit::{Outcome, UsageError};

/// Open-loop audit of a recorded session against the speed bound.
///
/// For each voxel map (/rs4/voxels, the fusion of /rs4/sensor_<k>/voxels, or the cell centres
/// of /rs4/points), the safety layer
/// computes the closest human/robot pair and v_max (Eq. 15), held until the next map; for
/// each recorded joint state (/joint_states), the robot's speed towards the human v_RH from the
/// model's speed points. The margin is v_max - v_RH; a negative margin is a violation. Maps
/// older than the watchdog age count as a stop demand. When the log holds /rs4/safety, the
/// recorded v_max is compared with the recomputed one.
///
/// Exit code 3 when parts of the log could not be used (each is named on stderr).
///
///   hrc audit datasets/bags/demo.mcap --json
///
///   hrc audit session/ --robot ur5e --robot-geometry model --csv timeline.csv
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A .mcap file or a rosbag2 directory.
    bag: PathBuf,
    /// ur3e, ur5e, ur10e, ur16e, or a path to a .urdf file.
    #[arg(long, default_value = "ur10e")]
    robot: String,
    /// Robot side of the distance: the map's robot cells (as the RS4 computes it) or the
    /// model's spheres at the recorded configuration.
    #[arg(long, value_enum, default_value_t = Geometry::Cells)]
    robot_geometry: Geometry,
    /// The robot base in the map's frame: x,y,z (m) and optionally roll,pitch,yaw (rad).
    #[arg(long, value_name = "X,Y,Z[,R,P,Y]", allow_hyphen_values = true)]
    base: Option<String>,
    /// The watchdog: a map older than this is a stop demand, s.
    #[arg(long, default_value_t = hrc_core::replay::cell::SafetySection::default().max_map_age_s, value_parser = non_negative)]
    max_map_age_s: f64,
    /// Leave occluded cells out of the human side (default: they count, as the paper does).
    #[arg(long)]
    ignore_occluded: bool,
    #[command(flatten)]
    ssm: SsmArgs,
    /// Write the timeline as CSV: t_s,distance_m,v_max_mps,v_rh_mps,margin_mps,stop.
    #[arg(long, value_name = "OUT.csv")]
    csv: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Geometry {
    Cells,
    Model,
}

fn parse_base(text: &str) -> anyhow::Result<Isometry3<f64>> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| UsageError(format!("--base: expected numbers X,Y,Z[,R,P,Y], got {text:?}")))?;
    let (t, r) = match v[..] {
        [x, y, z] => ([x, y, z], [0.0; 3]),
        [x, y, z, r, p, yw] => ([x, y, z], [r, p, yw]),
        _ => return Err(UsageError(format!("--base: expected 3 or 6 values, got {}", v.len())).into()),
    };
    Ok(Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_euler_angles(r[0], r[1], r[2])))
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let ssm = args.ssm.params()?;
    // Checked in seconds, before the conversion to ns could turn NaN into a valid age.
    hrc_core::limits::MAP_AGE_S.check(args.max_map_age_s).map_err(|e| UsageError(format!("--max-map-age-s: {e}")))?;
    let robot = load_model(&args.robot, None)?;
    let config = AuditConfig {
        safety: SafetyConfig {
            ssm,
            human_side: hrc_core::safety::HumanSide { include_occluded: !args.ignore_occluded, ..Default::default() },
            zones: Vec::new(),
            max_map_age_ns: ((args.max_map_age_s * 1e9).round() as i64).max(1),
        },
        robot,
        geometry: match args.robot_geometry {
            Geometry::Cells => RobotGeometry::Cells,
            Geometry::Model => RobotGeometry::Model,
        },
        base_in_cell: args.base.as_deref().map(parse_base).transpose()?.unwrap_or_else(Isometry3::identity),
        fusion_tolerance_ns: 5_000_000,
    };
    let bag = Bag::open(&args.bag)?;
    let mut table =
        args.csv.as_ref().map(|_| Table::new(["t_s", "distance_m", "v_max_mps", "v_rh_mps", "margin_mps", "stop"]));
    let summary = audit(&bag, &config, |r: &AuditRow| {
        if let Some(t) = table.as_mut() {
            t.push(vec![
                r.t_s.into(),
                r.distance_m.into(),
                r.v_max_mps.into(),
                r.v_rh_mps.into(),
                r.margin_mps.into(),
                r.stop.into(),
            ]);
        }
    })
    .with_context(|| args.bag.display().to_string())?;
    if let (Some(path), Some(t)) = (&args.csv, &table) {
        write_atomically(path, |w| t.write_csv(w)).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("hrc: wrote {} ({} rows)", path.display(), t.rows().len());
    }
    let finite = |v: f64| if v.is_finite() { json!(v) } else { json!(null) };
    if args.json {
        let recorded = summary.recorded_safety.map(|r| json!({ "messages": r.messages, "max_abs_diff_mps": r.max_abs_diff_mps, "stop_disagreements": r.stop_disagreements }));
        print_json(&json!({
            "map_source": summary.map_source,
            "frames": summary.frames,
            "joint_states": summary.joint_states,
            "min_distance_m": finite(summary.min_distance_m),
            "min_margin_mps": finite(summary.min_margin_mps),
            "violations": { "count": summary.violations.count, "duration_s": summary.violations.duration_s, "worst_mps": summary.violations.worst_mps },
            "stop_duration_s": summary.stop_duration_s,
            "stale_maps": summary.stale_maps,
            "recorded_safety": recorded,
            "problems": summary.problems,
            "lost_messages": super::lost_messages(&summary.problems),
            "params": params_json(&ssm),
        }))?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{}: {} maps from {}, {} joint states",
            args.bag.display(),
            summary.frames,
            summary.map_source,
            summary.joint_states
        )?;
        writeln!(
            out,
            "  closest approach {:.3} m, smallest margin {:.3} m/s",
            summary.min_distance_m, summary.min_margin_mps
        )?;
        let v = summary.violations;
        writeln!(
            out,
            "  violations: {} samples, {:.3} s, worst {:.3} m/s below the bound",
            v.count, v.duration_s, -v.worst_mps
        )?;
        writeln!(
            out,
            "  stopped {:.3} s; {} gaps in the maps beyond {} s",
            summary.stop_duration_s, summary.stale_maps, args.max_map_age_s
        )?;
        if let Some(r) = summary.recorded_safety {
            writeln!(
                out,
                "  recorded /rs4/safety: {} messages, v_max differs by up to {:.4} m/s, stop differs {} times",
                r.messages, r.max_abs_diff_mps, r.stop_disagreements
            )?;
        }
    }
    Ok(report_problems(&summary.problems))
}
