//! `hrc audit`: the recorded robot against the speed bound recomputed from the recorded maps.

use std::collections::BTreeSet;

use nalgebra::{Isometry3, Point3, Vector3};

use crate::bag::msg::{JointState, PointCloud2, SafetyStateMsg, VoxelGridMsg};
use crate::bag::{Bag, Filter, Problem, RawMessage, check_schema, decode};
use crate::robot::{Kinematics, RobotModel};
use crate::safety::{
    Capsule, Cell, GridGeometry, RobotSide, SafetyConfig, SafetyMonitor, SafetyState, VoxelGrid, fuse,
};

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

const FUSED: &str = "/rs4/voxels";
const POINTS: &str = "/rs4/points";
const JOINTS: &str = "/joint_states";
const RECORDED: &str = "/rs4/safety";

fn is_sensor_topic(t: &str) -> bool {
    t.starts_with("/rs4/sensor_") && t.ends_with("/voxels")
}

/// The acquisition time of a message: its header stamp, else the log time.
fn stamp_ns(stamp: i64, m: &RawMessage) -> i64 {
    if stamp != 0 { stamp } else { i64::try_from(m.log_time_ns).unwrap_or(i64::MAX) }
}

fn grid_of(msg: VoxelGridMsg, m: &RawMessage) -> Result<VoxelGrid, String> {
    let geometry = GridGeometry {
        origin_m: Point3::new(msg.origin.x, msg.origin.y, msg.origin.z),
        resolution_m: f64::from(msg.resolution),
        size: msg.size,
    };
    VoxelGrid::new(stamp_ns(msg.header.stamp.to_ns(), m), msg.header.frame_id, geometry, msg.cells)
        .map_err(|e| format!("topic {}: map at {} ns: {e}", m.channel.topic, m.log_time_ns))
}

/// The grid of a `/rs4/points` cloud: float32 `x`, `y`, `z` and uint8 `label` (and
/// optionally uint8 `state`, else occupied) per cell centre, the codes of VoxelGrid.
fn grid_of_points(msg: PointCloud2, m: &RawMessage) -> Result<VoxelGrid, String> {
    let what = |e: String| format!("topic {}: cloud at {} ns: {e}", m.channel.topic, m.log_time_ns);
    let field = |name: &str, datatype: u8| {
        msg.fields.iter().find(|f| f.name == name && f.datatype == datatype).map(|f| f.offset as usize)
    };
    let (Some(x), Some(y), Some(z), Some(label)) = (field("x", 7), field("y", 7), field("z", 7), field("label", 2))
    else {
        return Err(what("needs float32 fields x, y, z and a uint8 field label".into()));
    };
    let state = field("state", 2);
    let step = msg.point_step as usize;
    let n = (msg.width as usize).saturating_mul(msg.height as usize);
    if step == 0
        || msg.is_bigendian
        || n.saturating_mul(step) > msg.data.len()
        || [x, y, z].iter().any(|&o| o + 4 > step)
        || label >= step
        || state.is_some_and(|s| s >= step)
    {
        return Err(what(format!(
            "{n} points of {step} bytes do not fit its {} bytes of little-endian data",
            msg.data.len()
        )));
    }
    if n == 0 {
        // Nothing occupied anywhere: a map with no human (as an all-free grid would be).
        let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.05, size: [1, 1, 1] };
        return VoxelGrid::filled(stamp_ns(msg.header.stamp.to_ns(), m), msg.header.frame_id, g, Cell::FREE)
            .map_err(|e| what(e.to_string()));
    }
    let f32_at = |p: &[u8], o: usize| f64::from(f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]));
    let mut cells = Vec::with_capacity(n);
    for p in msg.data.chunks_exact(step).take(n) {
        let byte = state.map_or(1, |s| p[s]) | (p[label] << 2);
        let cell = Cell::from_byte(byte)
            .ok_or_else(|| what(format!("state/label byte {byte:#04x} is not a VoxelGrid cell code")))?;
        // float32 centres: round to the micrometre so that the lattice is found.
        let c = [f32_at(p, x), f32_at(p, y), f32_at(p, z)].map(|v| (v * 1e6).round() / 1e6);
        cells.push((Point3::new(c[0], c[1], c[2]), cell));
    }
    VoxelGrid::from_cell_centres(stamp_ns(msg.header.stamp.to_ns(), m), msg.header.frame_id, &cells, 0.05, 64_000_000)
        .map_err(|e| what(e.to_string()))
}

/// Runs the audit over the whole log, calling `row` for every joint state in time order.
///
/// Errors only when the log has no map topic or no joint states: every other problem is
/// recorded in the summary and the audit goes on.
pub fn audit(bag: &Bag, config: &AuditConfig, mut row: impl FnMut(&AuditRow)) -> Result<AuditSummary, String> {
    let topics = bag.topics();
    let sensors: Vec<String> = topics.iter().filter(|t| is_sensor_topic(t)).cloned().collect();
    let map_source = if topics.contains(FUSED) {
        FUSED.to_owned()
    } else if !sensors.is_empty() {
        sensors.join(" + ")
    } else if topics.contains(POINTS) {
        POINTS.to_owned()
    } else {
        return Err(format!(
            "no {FUSED} (nor /rs4/sensor_<k>/voxels to fuse, nor {POINTS}) in the log: the audit needs the voxel maps"
        ));
    };
    if !topics.contains(JOINTS) {
        return Err(format!("no {JOINTS} in the log: the audit needs the recorded robot"));
    }
    let use_sensors = !topics.contains(FUSED) && !sensors.is_empty();
    let mut wanted = vec![JOINTS.to_owned(), RECORDED.to_owned()];
    if use_sensors {
        wanted.extend(sensors.iter().cloned());
    } else {
        wanted.push(map_source.clone());
    }
    let mut monitor = SafetyMonitor::new(config.safety.clone()).map_err(|e| e.to_string())?;
    let model = &config.robot;
    let mut kin = Kinematics::new(model);
    let rot_inv = config.base_in_cell.rotation.inverse();
    let mut problems = Vec::new();
    let mut checked: BTreeSet<String> = BTreeSet::new();
    let mut bad_channels: BTreeSet<String> = BTreeSet::new();
    let mut pending_sensors: Vec<VoxelGrid> = Vec::new();
    let mut last_q: Option<Vec<f64>> = None;
    let mut capsules: Vec<Capsule> = Vec::new();
    let mut joint_map: Option<Vec<usize>> = None;
    let (mut frames, mut joint_states) = (0u64, 0u64);
    let mut summary = Summary::default();
    let mut recorded: Option<RecordedSafety> = None;
    let mut jac = vec![Vector3::zeros(); model.dof()];
    let mut messages = bag.messages(Filter { topics: Some(wanted), ..Filter::default() });
    let mut prev_row: Option<AuditRow> = None;
    let mut last_dt = 0.0;
    let mut was_stale = false;
    for m in messages.by_ref() {
        let topic = m.channel.topic.as_str();
        if !checked.contains(topic) {
            checked.insert(topic.to_owned());
            if let Some(p) = check_schema(&m.channel) {
                problems.push(Problem {
                    file: bag.files[m.file].display().to_string(),
                    what: format!("{p}; its messages are skipped"),
                    lost: 0,
                });
                bad_channels.insert(topic.to_owned());
            }
        }
        if bad_channels.contains(topic) {
            continue;
        }
        let file = || bag.files[m.file].display().to_string();
        if topic == JOINTS {
            let js: JointState = match decode(&m) {
                Ok(j) => j,
                Err(e) => {
                    problems.push(Problem { file: file(), what: e, lost: 1 });
                    continue;
                }
            };
            let map = joint_map.get_or_insert_with(|| map_joints(model, &js.name));
            let (Some(q), Some(qd)) = (pick(&js.position, map), pick(&js.velocity, map)) else {
                problems.push(Problem {
                    file: file(),
                    what: format!(
                        "{JOINTS} at {} ns: expected positions and velocities of {} joints ({}), got {} and {}",
                        m.log_time_ns,
                        model.dof(),
                        model.joint_names().collect::<Vec<_>>().join(", "),
                        js.position.len(),
                        js.velocity.len()
                    ),
                    lost: 1,
                });
                continue;
            };
            joint_states += 1;
            let t = stamp_ns(js.header.stamp.to_ns(), &m);
            let state = monitor.state_at(t);
            let stale = matches!(state.cause, Some(crate::safety::StopCause::StaleMap { .. }));
            if stale && !was_stale {
                summary.stale += 1;
            }
            was_stale = stale;
            kin.update(model, &q);
            let n_base = rot_inv * state.n_rh;
            let v_rh = if state.n_rh == Vector3::zeros() {
                0.0
            } else {
                model
                    .spheres()
                    .map(|(link, s)| {
                        let p = kin.pose(link) * s.centre_m;
                        kin.point_jacobian(model, link, &p, &mut jac);
                        (0..model.dof()).map(|j| n_base.dot(&jac[j]) * qd[j]).sum::<f64>()
                    })
                    .fold(0.0, f64::max)
            };
            let r = AuditRow {
                t_s: t as f64 * 1e-9,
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
        } else if topic == RECORDED {
            let s: SafetyStateMsg = match decode(&m) {
                Ok(s) => s,
                Err(e) => {
                    problems.push(Problem { file: file(), what: e, lost: 1 });
                    continue;
                }
            };
            let ours = monitor.state_at(stamp_ns(s.header.stamp.to_ns(), &m));
            let r = recorded.get_or_insert_with(RecordedSafety::default);
            r.messages += 1;
            if s.v_max.is_finite() && ours.v_max_mps.is_finite() {
                r.max_abs_diff_mps = r.max_abs_diff_mps.max((s.v_max - ours.v_max_mps).abs());
            }
            r.stop_disagreements += u64::from(s.stop != ours.stop);
        } else {
            let decoded = if topic == POINTS {
                decode::<PointCloud2>(&m).and_then(|p| grid_of_points(p, &m))
            } else {
                decode::<VoxelGridMsg>(&m).and_then(|g| grid_of(g, &m))
            };
            let grid = match decoded {
                Ok(g) => g,
                Err(e) => {
                    monitor.observe_malformed(i64::try_from(m.log_time_ns).unwrap_or(i64::MAX), e.clone());
                    problems.push(Problem { file: file(), what: format!("{e}; counted as a stop"), lost: 1 });
                    continue;
                }
            };
            let grid = if use_sensors {
                // A new stamp closes the previous set of sensor maps: fuse it.
                let closes = pending_sensors
                    .first()
                    .is_some_and(|g| (grid.stamp_ns() - g.stamp_ns()).abs() > config.fusion_tolerance_ns);
                let ready = if closes { Some(std::mem::take(&mut pending_sensors)) } else { None };
                pending_sensors.push(grid);
                match ready {
                    Some(set) => match fuse(&set, config.fusion_tolerance_ns) {
                        Ok(g) => g,
                        Err(e) => {
                            monitor.observe_malformed(set[0].stamp_ns(), e.to_string());
                            problems.push(Problem {
                                file: file(),
                                what: format!(
                                    "sensor maps at {} ns not fused: {e}; counted as a stop",
                                    set[0].stamp_ns()
                                ),
                                lost: set.len() as u64,
                            });
                            continue;
                        }
                    },
                    None => continue,
                }
            } else {
                grid
            };
            frames += 1;
            let state = observe(&mut monitor, &grid, config, model, &mut kin, last_q.as_deref(), &mut capsules);
            if state.distance_m.is_finite() {
                summary.min_distance = summary.min_distance.min(state.distance_m);
            }
        }
    }
    if let Some(p) = prev_row {
        summary.account(&p, last_dt);
    }
    problems.extend(messages.problems());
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
        problems,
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

fn observe(
    monitor: &mut SafetyMonitor,
    grid: &VoxelGrid,
    config: &AuditConfig,
    model: &RobotModel,
    kin: &mut Kinematics,
    q: Option<&[f64]>,
    capsules: &mut Vec<Capsule>,
) -> SafetyState {
    match config.geometry {
        RobotGeometry::Cells => monitor.observe(grid, RobotSide::Cells),
        RobotGeometry::Model => {
            capsules.clear();
            if let Some(q) = q {
                kin.update(model, q);
                capsules.extend(
                    model.spheres().map(|(link, s)| {
                        Capsule::sphere(config.base_in_cell * (kin.pose(link) * s.centre_m), s.radius_m)
                    }),
                );
            }
            // No joint state yet: no robot to measure from, which the monitor turns into a stop.
            monitor.observe(grid, RobotSide::Geometry(capsules))
        }
    }
}

/// Model joint k is `names[map[k]]`: by name when the names match, else by position.
fn map_joints(model: &RobotModel, names: &[String]) -> Vec<usize> {
    let by_name: Option<Vec<usize>> = model.joint_names().map(|n| names.iter().position(|m| m == n)).collect();
    by_name.unwrap_or_else(|| (0..model.dof()).collect())
}

fn pick(v: &[f64], map: &[usize]) -> Option<Vec<f64>> {
    map.iter().map(|&i| v.get(i).copied()).collect()
}
