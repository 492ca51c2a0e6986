//! `hrc bench replay`: how fast the closed loop replays a logged session, where the time goes,
//! and what recording the output log costs.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use super::{LayerShares, Percentiles, ticks_in};
use crate::replay::summary::Layers;
use crate::replay::{AfterLog, BagRecorder, LoadedSession, NullRecorder, ReplayConfig, ReplayError, ReplayOutput};
use crate::schedule::SchedulerKind;

/// What `hrc bench replay` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayBench {
    /// The session's name and its log.
    pub session: String,
    pub bag: String,
    pub scheduler: SchedulerKind,
    /// Runs without a recorder; the figures below are the median run's.
    pub repeat: usize,
    /// Simulated seconds per wall second of the loop (`Timings.realtime_factor`), median over
    /// the runs.
    pub realtime_factor: f64,
    /// Every run's, in run order.
    pub realtime_factors: Vec<f64>,
    pub wall_s: f64,
    /// Simulated time, s, and the engine's 2 ms ticks in it.
    pub replayed_s: f64,
    pub ticks: u64,
    pub maps: u64,
    /// Wall time per tick, us.
    pub tick_us: f64,
    /// Wall seconds per layer, and each layer's share of `wall_s`.
    pub layers: Layers,
    pub layer_shares: LayerShares,
    /// The median run's wall time from the outside (`LoadedSession::replay`), which also
    /// reads the log's task events before the loop starts, and its realtime factor.
    pub session_wall_s: f64,
    pub session_realtime_factor: f64,
    /// Every run, the recorded one included, gave the same summary.
    pub deterministic: bool,
    pub recording: RecordingCost,
}

/// The same replay once more with the output log written (what `hrc replay` does).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RecordingCost {
    pub wall_s: f64,
    pub realtime_factor: f64,
    /// The recorder layer's wall time with the log written, s.
    pub recorder_s: f64,
    /// Wall time over the median run without a recorder, s, and as a share of it.
    pub extra_s: f64,
    pub extra_share: f64,
    /// Size of the log written.
    pub bytes: u64,
}

/// Replays `session` `repeat` times with the [`NullRecorder`] and once with a [`BagRecorder`]
/// writing to `record_to` (left there for the caller), all with the `scheduler` and the
/// settings of `hrc replay` (a timeline row every tick, the log's end stops the robot).
pub fn replay(
    session: &LoadedSession,
    scheduler: SchedulerKind,
    repeat: usize,
    record_to: &Path,
) -> Result<ReplayBench, ReplayError> {
    let config = ReplayConfig { scheduler, ..ReplayConfig::default() };
    let mut runs: Vec<ReplayOutput> = Vec::with_capacity(repeat.max(1));
    let mut session_wall_s = Vec::with_capacity(repeat.max(1));
    for _ in 0..repeat.max(1) {
        let began = Instant::now();
        runs.push(session.replay(&config, AfterLog::Stop, &mut NullRecorder)?);
        session_wall_s.push(began.elapsed().as_secs_f64());
    }
    let names = session.cell.model.joint_names().map(str::to_owned).collect();
    let mut recorder = BagRecorder::create(record_to, names)?;
    let recorded = session.replay(&config, AfterLog::Stop, &mut recorder)?;
    let bytes = std::fs::metadata(record_to).map_or(0, |m| m.len());

    let realtime_factors: Vec<f64> = runs.iter().map(|r| r.timings.realtime_factor).collect();
    let median = Percentiles::of(&mut realtime_factors.clone()).median;
    let deterministic = runs.iter().chain([&recorded]).all(|r| r.summary == runs[0].summary);
    // The run whose factor is the median (nearest rank, like `Percentiles`).
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by(|&a, &b| realtime_factors[a].total_cmp(&realtime_factors[b]));
    let median_run = order[(runs.len() - 1) / 2];
    let m = &runs[median_run];
    let t = &m.timings;
    let s = &m.summary.session;
    let ticks = ticks_in(s.replayed_s);
    let extra_s = recorded.timings.wall_s - t.wall_s;
    Ok(ReplayBench {
        session: session.files.name.clone(),
        bag: s.bag.clone(),
        scheduler,
        repeat: runs.len(),
        realtime_factor: median,
        realtime_factors,
        wall_s: t.wall_s,
        replayed_s: s.replayed_s,
        ticks,
        maps: s.maps,
        tick_us: if ticks > 0 { t.wall_s / ticks as f64 * 1e6 } else { 0.0 },
        layers: t.layers,
        layer_shares: LayerShares::of(&t.layers, t.wall_s),
        session_wall_s: session_wall_s[median_run],
        session_realtime_factor: s.replayed_s / session_wall_s[median_run].max(1e-12),
        deterministic,
        recording: RecordingCost {
            wall_s: recorded.timings.wall_s,
            realtime_factor: recorded.timings.realtime_factor,
            recorder_s: recorded.timings.layers.recorder_s,
            extra_s,
            extra_share: if t.wall_s > 0.0 { extra_s / t.wall_s } else { 0.0 },
            bytes,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::SessionFiles;

    #[test]
    fn the_demo_replays_the_same_way_every_time() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions/demo");
        let files = SessionFiles::resolve(&root, None, None, None).unwrap();
        let session = LoadedSession::load(files, &[]).unwrap();
        let out = std::env::temp_dir().join(format!("hrc-bench-replay-test-{}.mcap", std::process::id()));
        let r = replay(&session, SchedulerKind::Levels, 2, &out).unwrap();
        let _ = std::fs::remove_file(&out);
        assert!(r.deterministic);
        assert_eq!((r.session.as_str(), r.bag.as_str(), r.repeat), ("demo", "session.mcap", 2));
        // The demo job ends at 35 s (the human's last inspection); the clock has ticked once more.
        assert_eq!((r.ticks, r.maps), (17_501, 584));
        assert!((r.replayed_s - 35.002).abs() < 1e-9);
        assert!(r.realtime_factor > 0.0 && r.realtime_factors.len() == 2);
        let shares = r.layer_shares;
        let sum = shares.world
            + shares.safety
            + shares.planner
            + shares.scheduler
            + shares.scaler
            + shares.arm
            + shares.recorder
            + shares.other;
        assert!((sum - 1.0).abs() < 1e-6, "{shares:?}");
        assert!(r.recording.bytes > 0 && r.recording.recorder_s > 0.0);
    }
}
