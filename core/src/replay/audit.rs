//! `hrc audit`: the recorded robot against the speed bound recomputed from the recorded maps.

use nalgebra::Isometry3;

use super::ReplayError;
use super::frames::CellFrame;
use super::session::{SessionError, SessionItem, SessionReader};
use crate::bag::{Bag, Problem};
use crate::robot::{DirectedRows, Kinematics, RobotModel};
use crate::safety::{Capsule, RobotSide, SafetyConfig, SafetyMonitor, StopCause};

/// Where the robot side of the distance comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotGeometry {
    /// The map's robot-labelled cells, as the RS4 computes it.
    Cells,
    /// The robot model's spheres at the recorded configuration.
    Model,
}

#[derive(Debug, Clone)]
pub struct AuditConfig {
    pub safety: SafetyConfig,
    pub robot: RobotModel,
    pub geometry: RobotGeometry,
    /// Pose of the robot's base frame in the cell frame (the maps' frame).
    pub base_in_cell: Isometry3<f64>,
    /// Maps from several sensors are fused when their stamps are this close, ns.
    pub fusion_tolerance_ns: i64,
}

/// One row of the timeline, per recorded joint state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuditRow {
    pub t_s: f64,
    pub distance_m: f64,
    pub v_max_mps: f64,
    pub v_rh_mps: f64,
    /// `v_max - v_RH`; infinite with no human in the map.
    pub margin_mps: f64,
    pub stop: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Violations {
    pub count: u64,
    pub duration_s: f64,
    /// The most negative margin, m/s (0 with no violation).
    pub worst_mps: f64,
}

/// The recorded `/rs4/safety` against the recomputed state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RecordedSafety {
    pub messages: u64,
    /// Largest |recorded v_max - recomputed v_max| where both are finite, m/s.
    pub max_abs_diff_mps: f64,
    /// Messages whose stop flag differs from the recomputed one.
    pub stop_disagreements: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AuditSummary {
    /// The topic the maps came from (or the sensor topics fused).
    pub map_source: String,
    pub frames: u64,
    pub joint_states: u64,
    pub min_distance_m: f64,
    pub min_margin_mps: f64,
    pub violations: Violations,
    pub stop_duration_s: f64,
    /// Times the watchdog found the newest map older than its limit (gaps in the maps).
    pub stale_maps: u64,
    pub recorded_safety: Option<RecordedSafety>,
    /// Damage and data that could not be used; non-empty means the figures have gaps.
    pub problems: Vec<Problem>,
}

/// Runs the audit over the whole log, calling `row` for every joint state in time order.
///
/// Errors only when the log has no map topic or no joint states: every other problem is
/// recorded in the summary and the audit goes on.
pub fn audit(bag: &Bag, config: &AuditConfig, mut row: impl FnMut(&AuditRow)) -> Result<AuditSummary, ReplayError> {
    let mut monitor = SafetyMonitor::new(config.safety.clone())?;
    let model = &config.robot;
    let mut reader = SessionReader::new(bag, Some(model), config.fusion_tolerance_ns)?;
    let map_source = reader.map_source().describe();
    let frame = CellFrame::new(config.base_in_cell);
    let mut kin = Kinematics::new(model);
    let mut rows = DirectedRows::new(model);
    let mut last_q: Option<Vec<f64>> = None;
    let mut capsules: Vec<Capsule> = Vec::new();
    let (mut frames, mut bad_maps, mut joint_states) = (0u64, 0u64, 0u64);
    let mut summary = Summary::default();
    let mut recorded: Option<RecordedSafety> = None;
    let mut prev_row: Option<AuditRow> = None;
    let mut last_dt = 0.0;
    let mut was_stale = false;
    for item in reader.by_ref() {
        match item {
            SessionItem::Joints { stamp_ns, q, q_dot } => {
                joint_states += 1;
                let state = monitor.state_at(stamp_ns);
                let stale = matches!(state.cause, Some(StopCause::StaleMap { .. }));
                if stale && !was_stale {
                    summary.stale += 1;
                }
                was_stale = stale;
                kin.update(model, &q);
                rows.update(model, &kin, &frame.direction_in_base(&state.n_rh));
                let v_rh = rows.speed_mps(&q_dot);
                let r = AuditRow {
                    t_s: stamp_ns as f64 * 1e-9,
                    distance_m: state.distance_m,
                    v_max_mps: state.v_max_mps,
                    v_rh_mps: v_rh,
                    margin_mps: state.v_max_mps - v_rh,
                    stop: state.stop,
                };
                if let Some(p) = prev_row.take() {
                    last_dt = (r.t_s - p.t_s).max(0.0);
                    summary.account(&p, last_dt);
                }
                row(&r);
                prev_row = Some(r);
                last_q = Some(q);
            }
            SessionItem::RecordedSafety { stamp_ns, v_max_mps, stop } => {
                let ours = monitor.state_at(stamp_ns);
                let r = recorded.get_or_insert_with(RecordedSafety::default);
                r.messages += 1;
                if v_max_mps.is_finite() && ours.v_max_mps.is_finite() {
                    r.max_abs_diff_mps = r.max_abs_diff_mps.max((v_max_mps - ours.v_max_mps).abs());
                }
                r.stop_disagreements += u64::from(stop != ours.stop);
            }
            SessionItem::BadMap { stamp_ns, reason } => {
                bad_maps += 1;
                monitor.observe_malformed(stamp_ns, reason)
            }
            SessionItem::Map(grid) => {
                frames += 1;
                let state = match config.geometry {
                    RobotGeometry::Cells => monitor.observe(&grid, RobotSide::Cells),
                    RobotGeometry::Model => {
                        capsules.clear();
                        if let Some(q) = &last_q {
                            kin.update(model, q);
                            frame.robot_spheres(model, &kin, &mut capsules);
                        }
                        // No joint state yet: no robot to measure from, which the monitor
                        // turns into a stop.
                        monitor.observe(&grid, RobotSide::Geometry(&capsules))
                    }
                };
                if state.distance_m.is_finite() {
                    summary.min_distance = summary.min_distance.min(state.distance_m);
                }
            }
            SessionItem::Task { .. } => {}
        }
    }
    if let Some(p) = prev_row {
        summary.account(&p, last_dt);
    }
    // As a replay refuses it: a log of which no map could be read, naming what was met.
    if frames + bad_maps == 0 {
        return Err(SessionError::NoMaps.explained_by(reader.problems().to_vec()).into());
    }
    Ok(AuditSummary {
        map_source,
        frames,
        joint_states,
        min_distance_m: summary.min_distance,
        min_margin_mps: summary.min_margin,
        violations: summary.violations,
        stop_duration_s: summary.stop_s,
        stale_maps: summary.stale,
        recorded_safety: recorded,
        problems: reader.problems().to_vec(),
    })
}

/// Running figures of the timeline.
#[derive(Debug)]
struct Summary {
    min_distance: f64,
    min_margin: f64,
    violations: Violations,
    stop_s: f64,
    stale: u64,
}

impl Default for Summary {
    fn default() -> Self {
        Self {
            min_distance: f64::INFINITY,
            min_margin: f64::INFINITY,
            violations: Violations::default(),
            stop_s: 0.0,
            stale: 0,
        }
    }
}

impl Summary {
    /// A row holds until the next one: `dt_s` is its share of the time line.
    fn account(&mut self, r: &AuditRow, dt_s: f64) {
        self.min_margin = self.min_margin.min(r.margin_mps);
        if r.stop {
            self.stop_s += dt_s;
        }
        if r.margin_mps < 0.0 {
            self.violations.count += 1;
            self.violations.duration_s += dt_s;
            self.violations.worst_mps = self.violations.worst_mps.min(r.margin_mps);
        }
    }
}
