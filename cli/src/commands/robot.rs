//! `hrc robot`: the robot models — forward kinematics of a configuration.

use std::io::Write;

use anyhow::Context;
use hrc_core::robot::{self, Kinematics, RobotError, RobotModel, UrdfOptions};
use nalgebra::Isometry3;
use serde_json::json;

use super::print_json;
use crate::exit::{Outcome, UsageError};

/// Robot models: the UR e-series built in (ur3e, ur5e, ur10e, ur16e) and any URDF.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: RobotCommand,
}

#[derive(Debug, clap::Subcommand)]
enum RobotCommand {
    Fk(FkArgs),
}

/// Forward kinematics: the pose of every link and of the tool at a joint configuration.
///
/// Poses are in the model's base frame: for a built-in UR the base frame of its DH table, for a
/// URDF its root link. Positions in metres, rotations as 3x3 matrices (row-major).
///
/// Examples:
///
///   hrc robot fk --robot ur10e --q 0,-1.57,1.57,0,0,0
///
///   hrc robot fk --robot datasets/benchmarks/mbm-ur5/ur5.urdf --q 0,0,0,0,0,0 --tip tool0 --json
#[derive(Debug, clap::Args)]
struct FkArgs {
    /// ur3e, ur5e, ur10e, ur16e, or a path to a .urdf file.
    #[arg(long, value_name = "MODEL|PATH.urdf")]
    robot: String,
    /// Joint values in the model's joint order, comma-separated (rad, or m for prismatic joints).
    #[arg(long, value_name = "Q1,...,QN", allow_hyphen_values = true)]
    q: String,
    /// The tool link (URDF only); default: the child link of the last movable joint.
    #[arg(long, value_name = "LINK")]
    tip: Option<String>,
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    match &args.command {
        RobotCommand::Fk(a) => fk(a),
    }
}

/// Loads a model named on the command line with [`hrc_core::robot::load`], the one rule for
/// naming a robot: an unknown name, or a tip on a built-in model, is a usage error; a URDF
/// that does not load an error naming the file.
pub fn load_model(spec: &str, tip: Option<&str>) -> anyhow::Result<RobotModel> {
    let options = UrdfOptions { tip: tip.map(str::to_owned), ..UrdfOptions::default() };
    robot::load(spec, None, &options).map_err(|e| match e {
        RobotError::TipOnBuiltIn { robot } => {
            UsageError(format!("--tip applies to URDF models; {robot} ends at its DH flange")).into()
        }
        RobotError::UnknownRobot(_) => UsageError(e.to_string()).into(),
        other => other.into(),
    })
}

/// Parses `q1,...,qn` for a model: wrong count, a non-number or a value outside the joint
/// range is a usage error that says what was expected.
pub fn parse_q(model: &RobotModel, flag: &str, text: &str) -> anyhow::Result<Vec<f64>> {
    let q: Vec<f64> = text
        .split(',')
        .enumerate()
        .map(|(i, s)| {
            s.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                UsageError(format!(
                    "{flag}: value {} ({:?}) is not a finite number; expected {} comma-separated joint values",
                    i + 1,
                    s,
                    model.dof()
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    model.check_q(&q).map_err(|e| UsageError(format!("{flag}: {e}")))?;
    Ok(q)
}

fn pose_json(p: &Isometry3<f64>) -> serde_json::Value {
    let t = p.translation.vector;
    let r = p.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rows: Vec<f64> = (0..3).flat_map(|i| (0..3).map(move |j| m[(i, j)])).collect();
    json!({ "position_m": [t.x, t.y, t.z], "rotation": rows })
}

fn fk(args: &FkArgs) -> anyhow::Result<Outcome> {
    let model = load_model(&args.robot, args.tip.as_deref())?;
    let q = parse_q(&model, "--q", &args.q)?;
    let mut kin = Kinematics::new(&model);
    kin.update(&model, &q);
    if !model.approximations.is_empty() {
        eprintln!(
            "hrc: note: collision geometry approximated on {} links: {}",
            model.approximations.len(),
            model.approximations.join("; ")
        );
    }
    if args.json {
        let links: Vec<_> = model
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let mut v = pose_json(kin.pose(i));
                v["name"] = json!(l.name);
                v
            })
            .collect();
        print_json(&json!({
            "robot": model.name,
            "joints": model.joint_names().collect::<Vec<_>>(),
            "links": links,
            "tool": pose_json(kin.pose(model.tip)),
        }))?;
        return Ok(Outcome::Complete);
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "{} at q = [{}]", model.name, q.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", "))?;
    writeln!(out, "{:<32} {:>10} {:>10} {:>10}", "link", "x_m", "y_m", "z_m")?;
    for (i, l) in model.links.iter().enumerate() {
        let t = kin.pose(i).translation.vector;
        writeln!(out, "{:<32} {:>10.5} {:>10.5} {:>10.5}", l.name, t.x, t.y, t.z)?;
    }
    let tool = kin.pose(model.tip);
    let t = tool.translation.vector;
    let (roll, pitch, yaw) = tool.rotation.euler_angles();
    writeln!(
        out,
        "tool ({}): position [{:.5}, {:.5}, {:.5}] m, rpy [{:.5}, {:.5}, {:.5}] rad",
        model.links[model.tip].name, t.x, t.y, t.z, roll, pitch, yaw
    )
    .context("writing the result")?;
    Ok(Outcome::Complete)
}
