//! `hrc record`: a session recorded in the simulated cell of a scenario.

use std::path::{Path, PathBuf};

use hrc_core::output::check_log;
use hrc_core::replay::NullRecorder;
use hrc_core::sim::{Scenario, record};

use super::print_json;
use super::progress::Progress;
use super::schedule::backend;
use crate::exit::Outcome;

/// Record a session in the simulated cell of a scenario.
///
/// Runs the whole stack in closed loop (safety layer, scheduler, Alg. 2 planner, Alg. 3
/// scaler, simulated arm) in a simulated cell: an operator who walks to the place of each task
/// the scheduler gives them, works there and gets in the robot's way when the scenario says so,
/// and depth cameras ray-cast through the cell (human, robot, static scene) into per-sensor maps
/// with occlusion, fused by the safety layer. Writes the session log that hrc replay reads like
/// a real one: /rs4/voxels, /rs4/sensor_<k>/voxels, /joint_states, /rs4/safety, /job/events.
/// The same scenario (and seed) gives the same bytes.
///
///   hrc record datasets/sessions/crossing/scenario.toml
///
///   hrc record my-cell/scenario.toml -o /tmp/try.mcap --json
///
/// The scenario format is documented in the scenario module of hrc-core (sim::scenario) and in
/// datasets/README.md; the bundled scenarios are datasets/sessions/*/scenario.toml.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scenario file (scenario.toml).
    scenario: PathBuf,
    /// The log to write; default session.mcap beside the scenario. Written under a temporary
    /// name (.BAG.mcap.PID.tmp) and moved into place when complete: an error, Ctrl-C or SIGTERM
    /// leaves the old BAG as it was and no temporary. An existing BAG that is not an MCAP log is
    /// refused (see --force).
    #[arg(short = 'o', long = "out", value_name = "BAG.mcap")]
    out: Option<PathBuf>,
    /// Replace BAG even when it is not an MCAP log. A BAG that is one of the inputs (the
    /// scenario, its cell, job or events file) or a directory is refused all the same.
    #[arg(long)]
    force: bool,
    /// MILP backend: microlp (always built in), highs, cbc (cargo features).
    #[arg(long, default_value = "microlp", value_parser = ["microlp", "highs", "cbc"])]
    solver: String,
    /// One JSON object on stdout: the recording's figures (bag, bytes, maps, rays, wall_s,
    /// realtime_factor, rays_per_s) and the run's summary (the keys of summary.json).
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let scenario = Scenario::load(&args.scenario)?;
    let bag = args.out.clone().unwrap_or_else(|| args.scenario.with_file_name("session.mcap"));
    let mut inputs: Vec<&Path> = vec![&args.scenario, &scenario.cell, &scenario.job];
    inputs.extend(scenario.events.as_deref());
    check_log(&bag, &inputs, args.force)?;
    let backend = backend(&args.solver)?;
    eprintln!("hrc: recording {} into {}", args.scenario.display(), bag.display());
    let mut null = NullRecorder;
    let mut progress = Progress::new(&mut null, "recording");
    let (report, out) = record(&scenario, &bag, backend, &mut progress)?;
    drop(progress);
    let s = &out.summary;
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        v["summary"] = serde_json::to_value(s)?;
        print_json(&v)?;
    } else {
        let opt = |v: Option<f64>, unit: &str| v.map_or_else(|| "-".to_owned(), |x| format!("{x:.3} {unit}"));
        println!("bag                {} ({:.1} MB)", report.bag.display(), report.bytes as f64 / 1e6);
        println!(
            "simulated          {:.1} s, {} maps from {} cameras",
            report.simulated_s, report.maps, report.cameras
        );
        println!("makespan           {}", opt(s.makespan_s, "s"));
        println!("reschedules        {}", s.reschedules.len());
        println!("replans            {} ({} tmpFails)", s.replans.count, s.replans.tmp_fails);
        println!("min distance       {}", opt(s.safety.min_distance_m, "m"));
        println!("stopped / slowed   {:.1} s / {:.1} s", s.safety.stop_s, s.safety.slowed_s);
        println!(
            "violations         {} ({} outside give-ups)",
            s.safety.violations.count, s.safety.violations.outside_give_ups
        );
        println!(
            "unfinished         {}",
            if s.unfinished.is_empty() { "-".to_owned() } else { s.unfinished.join(", ") }
        );
        println!(
            "speed              {:.1}x real time, {:.2} M rays/s ({} rays)",
            report.realtime_factor,
            report.rays_per_s / 1e6,
            report.rays
        );
    }
    if !s.unfinished.is_empty() {
        eprintln!("hrc: warning: the job did not finish within the scenario's duration_s: {}", s.unfinished.join(", "));
    }
    Ok(Outcome::Complete)
}
