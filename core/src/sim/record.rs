//! `hrc record`: the closed loop in the simulated cell of a scenario, written as a session log
//! that `hrc replay` reads like a real one.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::scenario::Scenario;
use super::world::SimulatedWorld;
use crate::replay::Recorder;
use crate::replay::files::load_inputs;
use crate::replay::record::{BagRecorder, Tee};
use crate::replay::{ReplayConfig, ReplayError, ReplayInputs, ReplayOutput, TICK_NS, run};
use crate::schedule::Backend;

/// What a recording did.
#[derive(Debug, serde::Serialize)]
pub struct RecordReport {
    pub bag: PathBuf,
    pub bytes: u64,
    pub simulated_s: f64,
    /// Fused maps.
    pub maps: u64,
    pub cameras: usize,
    pub rays: u64,
    /// Wall clock, never fed back: the recording's speed.
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub rays_per_s: f64,
}

/// Records `scenario` into `bag` (written to a temporary file beside it, then renamed), with
/// `backend` for the MILP; `tap` sees everything the log gets (a progress display).
pub fn record(
    scenario: &Scenario,
    bag: &Path,
    backend: Backend,
    tap: &mut dyn Recorder,
) -> Result<(RecordReport, ReplayOutput), ReplayError> {
    let began = Instant::now();
    let (cell, job, events) = load_inputs(&scenario.cell, &scenario.job, scenario.events.as_deref(), &[])?;
    scenario.check_job(&job)?;
    let mut world = SimulatedWorld::new(scenario, &cell);
    let name = bag.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "session.mcap".into());
    let every = (1e9 / scenario.record_rate_hz / TICK_NS as f64).round().max(1.0) as u64;
    let names = cell.model.joint_names().map(str::to_owned).collect();
    // The recorder writes its temporary beside `bag` and moves it into place when the run
    // finishes it, as the run's last step: an error before leaves neither.
    let mut recorder = BagRecorder::session(bag, names, every)?;
    let config = ReplayConfig {
        scheduler: scenario.scheduler,
        backend,
        timeline_every: 1,
        max_duration_s: scenario.duration_s,
        profile_layers: false,
    };
    let inputs = ReplayInputs { cell: &cell, job: &job, events: &events, logged: &[], bag_name: &name };
    let out = run(&mut world, inputs, &config, &mut Tee(&mut recorder, tap))?;
    let wall_s = began.elapsed().as_secs_f64();
    let simulated_s = out.summary.session.replayed_s;
    let report = RecordReport {
        bag: bag.to_path_buf(),
        bytes: std::fs::metadata(bag).map_or(0, |m| m.len()),
        simulated_s,
        maps: out.summary.session.maps,
        cameras: scenario.cameras.len(),
        rays: world.rays_cast(),
        wall_s,
        realtime_factor: if wall_s > 0.0 { simulated_s / wall_s } else { 0.0 },
        rays_per_s: if wall_s > 0.0 { world.rays_cast() as f64 / wall_s } else { 0.0 },
    };
    Ok((report, out))
}
