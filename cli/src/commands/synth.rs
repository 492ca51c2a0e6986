//! `hrc synth`: write a synthetic session with known geometry.

use std::path::PathBuf;

use hrc_core::output::check_log;
use hrc_core::replay::synth::{SynthConfig, write_session};

use super::robot::load_model;
use super::{positive, print_json};
use crate::exit::Outcome;
use serde_json::json;

/// Write a synthetic session with known geometry.
///
/// An arm waves between two poses while a human walks towards it and back, recorded as
/// /rs4/voxels maps and /joint_states (the bag format of hrc): for trying the tools without a
/// cell, for tests and for benchmarks. Deterministic: the same flags give the same bytes.
///
///   hrc synth session.mcap --duration-s 60
///
///   hrc synth datasets/sessions/demo/session.mcap --duration-s 60 --joint-rate-hz 50 --human-near-m 0.7
///
///   hrc synth joints.mcap --duration-s 600 --map-rate-hz 1 --grid 10,10,10
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The log to write, under a temporary name moved into place when complete. An existing
    /// file that is not an MCAP log is refused (see --force).
    out: PathBuf,
    /// Replace OUT even when it is not an MCAP log (a directory is refused all the same).
    #[arg(long)]
    force: bool,
    #[arg(long, default_value = "ur10e")]
    robot: String,
    #[arg(long, default_value_t = 20.0, value_parser = positive)]
    duration_s: f64,
    #[arg(long, default_value_t = 500.0, value_parser = positive)]
    joint_rate_hz: f64,
    #[arg(long, default_value_t = 15.0, value_parser = positive)]
    map_rate_hz: f64,
    /// The human walks along x between these distances from the base, m: the far end...
    #[arg(long, default_value_t = 3.5, value_parser = positive)]
    human_far_m: f64,
    /// ...and the near end (closest approach of the body's centre).
    #[arg(long, default_value_t = 1.2, value_parser = positive)]
    human_near_m: f64,
    /// Cells along x,y,z of the 5 cm map centred on the robot.
    #[arg(long, default_value = "80,80,40", value_parser = parse_grid)]
    grid: [u32; 3],
    #[arg(long)]
    json: bool,
}

fn parse_grid(s: &str) -> Result<[u32; 3], String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|x| x.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected X,Y,Z cell counts, got {s:?}"))?;
    match v[..] {
        [x, y, z] if x > 0 && y > 0 && z > 0 => Ok([x, y, z]),
        _ => Err(format!("expected three positive cell counts X,Y,Z, got {s:?}")),
    }
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    check_log(&args.out, &[], args.force)?;
    let model = load_model(&args.robot, None)?;
    let res = 0.05;
    let config = SynthConfig {
        duration_s: args.duration_s,
        joint_rate_hz: args.joint_rate_hz,
        map_rate_hz: args.map_rate_hz,
        origin_m: [-(f64::from(args.grid[0]) * res) / 2.0, -(f64::from(args.grid[1]) * res) / 2.0, 0.0],
        size: args.grid,
        resolution_m: res,
        human_far_m: args.human_far_m,
        human_near_m: args.human_near_m,
        ..SynthConfig::default()
    };
    let r = write_session(&args.out, &model, &config)?;
    if args.json {
        print_json(&json!({ "path": args.out.display().to_string(), "maps": r.maps, "joint_states": r.joint_states }))?;
    } else {
        eprintln!("hrc: wrote {} ({} maps, {} joint states)", args.out.display(), r.maps, r.joint_states);
    }
    Ok(Outcome::Complete)
}
