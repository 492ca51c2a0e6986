//! One reader of recorded sessions for every command: a log becomes maps, joint states, task
//! events and recorded safety states, in log order, all stamped on one time base.
//!
//! The time base: a message's acquisition time, the stamp of its header, read from the first
//! bytes of the payload (so that a map whose body is damaged keeps the time it was taken), and
//! the log time only for a message without a stamp.

use std::collections::BTreeSet;

use nalgebra::Point3;

use crate::bag::msg::{JointState, PointCloud2, SafetyStateMsg, TaskEventMsg, VoxelGridMsg, header_stamp_ns};
use crate::bag::{Bag, DecodeError, Filter, Messages, Problem, ProblemKind, RawMessage, check_schema, decode, topics};
use crate::error_chain;
use crate::robot::RobotModel;
use crate::safety::{Cell, GridGeometry, SafetyError, VoxelGrid, fuse};
use crate::schedule::{Actor, Task};

/// What happened to a task, as `/job/events` says (`hrc_msgs/msg/TaskEvent`).
#[derive(Debug, Clone, PartialEq)]
pub enum TaskEventKind {
    Started,
    Finished,
    Failed,
    /// A new task joins the job.
    Added(Task),
    /// An actor's nominal time for the task changes, s.
    TimeUpdate {
        time_s: f64,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct TaskEvent {
    pub task: String,
    pub actor: Option<Actor>,
    pub kind: TaskEventKind,
}

/// One item of a session, with its acquisition time `stamp_ns`.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionItem {
    /// A map of the cell (fused from the sensors' maps when the log has no fused map).
    Map(VoxelGrid),
    /// A map that arrived but cannot be used: the safety layer must stop until a good one.
    BadMap {
        stamp_ns: i64,
        reason: String,
    },
    /// The recorded robot, in the model's joint order.
    Joints {
        stamp_ns: i64,
        q: Vec<f64>,
        q_dot: Vec<f64>,
    },
    Task {
        stamp_ns: i64,
        event: TaskEvent,
    },
    /// What the recorded safety layer commanded.
    RecordedSafety {
        stamp_ns: i64,
        v_max_mps: f64,
        stop: bool,
    },
}

/// Where the maps come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MapSource {
    Fused,
    /// `/rs4/sensor_<k>/voxels`, fused here.
    Sensors(Vec<String>),
    Points,
}

impl MapSource {
    /// The topic, or the sensor topics joined with " + ".
    pub fn describe(&self) -> String {
        match self {
            MapSource::Fused => topics::FUSED_MAP.to_owned(),
            MapSource::Sensors(t) => t.join(" + "),
            MapSource::Points => topics::MAP_POINTS.to_owned(),
        }
    }
}

/// What a session must have.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SessionError {
    NoMaps,
    NoJointStates,
}

impl std::fmt::Display for SessionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SessionError::NoMaps => write!(
                f,
                "no {} (nor /rs4/sensor_<k>/voxels to fuse, nor {}) in the log: the voxel maps are needed",
                topics::FUSED_MAP,
                topics::MAP_POINTS
            ),
            SessionError::NoJointStates => {
                write!(f, "no {} in the log: the recorded robot is needed", topics::JOINT_STATES)
            }
        }
    }
}

impl std::error::Error for SessionError {}

/// Reads a session in log order. Damage is never fatal: it is recorded in
/// [`problems`](Self::problems) and reading goes on.
#[derive(Debug)]
pub struct SessionReader<'a> {
    bag: &'a Bag,
    messages: Messages<'a>,
    source: MapSource,
    /// With a model, `/joint_states` is read and mapped onto its joints.
    robot: Option<RobotModel>,
    joint_map: Option<Vec<usize>>,
    fusion_tolerance_ns: i64,
    pending_sensors: Vec<VoxelGrid>,
    checked: BTreeSet<String>,
    bad_channels: BTreeSet<String>,
    problems: Vec<Problem>,
    /// Items ready to be returned (a fused set and the map that closed it).
    ready: std::collections::VecDeque<SessionItem>,
    done: bool,
}

impl<'a> SessionReader<'a> {
    /// A reader of `bag`'s maps, task events and recorded safety, and, given a `robot`, of its
    /// joint states (then required).
    pub fn new(bag: &'a Bag, robot: Option<&RobotModel>, fusion_tolerance_ns: i64) -> Result<Self, SessionError> {
        let all = bag.topics();
        let sensors: Vec<String> = all.iter().filter(|t| topics::is_sensor_map(t)).cloned().collect();
        let source = if all.contains(topics::FUSED_MAP) {
            MapSource::Fused
        } else if !sensors.is_empty() {
            MapSource::Sensors(sensors)
        } else if all.contains(topics::MAP_POINTS) {
            MapSource::Points
        } else {
            return Err(SessionError::NoMaps);
        };
        if robot.is_some() && !all.contains(topics::JOINT_STATES) {
            return Err(SessionError::NoJointStates);
        }
        let mut wanted = vec![topics::JOB_EVENTS.to_owned(), topics::SAFETY.to_owned()];
        if robot.is_some() {
            wanted.push(topics::JOINT_STATES.to_owned());
        }
        match &source {
            MapSource::Fused => wanted.push(topics::FUSED_MAP.to_owned()),
            MapSource::Sensors(s) => wanted.extend(s.iter().cloned()),
            MapSource::Points => wanted.push(topics::MAP_POINTS.to_owned()),
        }
        Ok(Self {
            bag,
            messages: bag.messages(Filter { topics: Some(wanted), ..Filter::default() }),
            source,
            robot: robot.cloned(),
            joint_map: None,
            fusion_tolerance_ns,
            pending_sensors: Vec::new(),
            checked: BTreeSet::new(),
            bad_channels: BTreeSet::new(),
            problems: Vec::new(),
            ready: Default::default(),
            done: false,
        })
    }

    pub fn map_source(&self) -> &MapSource {
        &self.source
    }

    /// Everything that could not be read or used so far, the log's damage included once the
    /// reader is exhausted.
    pub fn problems(&self) -> &[Problem] {
        &self.problems
    }

    /// The log has been read to its end.
    pub fn is_done(&self) -> bool {
        self.done && self.ready.is_empty()
    }

    fn file(&self, m: &RawMessage) -> String {
        self.bag.files[m.file].display().to_string()
    }

    fn lost(&mut self, m: &RawMessage, kind: ProblemKind, detail: String) {
        let file = self.file(m);
        self.problems.push(Problem::new(file, kind, detail, 1));
    }

    /// Turns one raw message into items (none, one, or a fused set and more).
    fn take(&mut self, m: RawMessage) {
        let topic = m.channel.topic.clone();
        if self.checked.insert(topic.clone())
            && let Err(p) = check_schema(&m.channel)
        {
            let file = self.file(&m);
            let detail = format!("{}; its messages are skipped", error_chain(&p));
            self.problems.push(Problem::new(file, ProblemKind::SchemaMismatch, detail, 0));
            self.bad_channels.insert(topic.clone());
        }
        if self.bad_channels.contains(&topic) {
            return;
        }
        let stamp_ns = message_time_ns(&m);
        match topic.as_str() {
            topics::JOINT_STATES => self.joints(&m, stamp_ns),
            topics::JOB_EVENTS => match read_task_event(&m) {
                Ok(event) => self.ready.push_back(SessionItem::Task { stamp_ns, event }),
                Err(e) => self.lost(&m, e.kind(), error_chain(&e)),
            },
            topics::SAFETY => match decode::<SafetyStateMsg>(&m) {
                Ok(s) => {
                    self.ready.push_back(SessionItem::RecordedSafety { stamp_ns, v_max_mps: s.v_max, stop: s.stop })
                }
                Err(e) => self.lost(&m, e.kind(), error_chain(&e)),
            },
            _ => self.map(&m, stamp_ns),
        }
    }

    fn joints(&mut self, m: &RawMessage, stamp_ns: i64) {
        let Some(model) = &self.robot else { return };
        let js: JointState = match decode(m) {
            Ok(j) => j,
            Err(e) => return self.lost(m, e.kind(), error_chain(&e)),
        };
        let map = self.joint_map.get_or_insert_with(|| map_joints(model, &js.name));
        let (Some(q), Some(q_dot)) = (pick(&js.position, map), pick(&js.velocity, map)) else {
            let what = format!(
                "{} at {} ns: expected positions and velocities of {} joints ({}), got {} and {}",
                topics::JOINT_STATES,
                m.log_time_ns,
                model.dof(),
                model.joint_names().collect::<Vec<_>>().join(", "),
                js.position.len(),
                js.velocity.len()
            );
            return self.lost(m, ProblemKind::MalformedJointState, what);
        };
        self.ready.push_back(SessionItem::Joints { stamp_ns, q, q_dot });
    }

    fn map(&mut self, m: &RawMessage, stamp_ns: i64) {
        let decoded = if m.channel.topic == topics::MAP_POINTS {
            decode::<PointCloud2>(m).map_err(MapError::from).and_then(|p| grid_of_points(p, m, stamp_ns))
        } else {
            decode::<VoxelGridMsg>(m).map_err(MapError::from).and_then(|g| grid_of(g, m, stamp_ns))
        };
        let grid = match decoded {
            Ok(g) => g,
            Err(e) => {
                let reason = error_chain(&e);
                self.lost(m, e.kind(), format!("{reason}; counted as a stop"));
                self.ready.push_back(SessionItem::BadMap { stamp_ns, reason });
                return;
            }
        };
        if !matches!(self.source, MapSource::Sensors(_)) {
            self.ready.push_back(SessionItem::Map(grid));
            return;
        }
        // A new stamp closes the previous set of sensor maps: fuse it.
        let closes = self
            .pending_sensors
            .first()
            .is_some_and(|g| (grid.stamp_ns() - g.stamp_ns()).abs() > self.fusion_tolerance_ns);
        if closes {
            self.fuse_pending(m);
        }
        self.pending_sensors.push(grid);
    }

    fn fuse_pending(&mut self, m: &RawMessage) {
        let set = std::mem::take(&mut self.pending_sensors);
        if set.is_empty() {
            return;
        }
        match fuse(&set, self.fusion_tolerance_ns) {
            Ok(g) => self.ready.push_back(SessionItem::Map(g)),
            Err(e) => {
                let stamp_ns = set[0].stamp_ns();
                let file = self.file(m);
                let what = format!("sensor maps at {stamp_ns} ns not fused: {e}; counted as a stop");
                self.problems.push(Problem::new(file, ProblemKind::UnfusedMaps, what, set.len() as u64));
                self.ready.push_back(SessionItem::BadMap { stamp_ns, reason: e.to_string() });
            }
        }
    }
}

impl Iterator for SessionReader<'_> {
    type Item = SessionItem;

    fn next(&mut self) -> Option<SessionItem> {
        loop {
            if let Some(item) = self.ready.pop_front() {
                return Some(item);
            }
            if self.done {
                return None;
            }
            match self.messages.next() {
                Some(m) => self.take(m),
                None => {
                    self.done = true;
                    // The last set of sensor maps has nothing after it to close it.
                    if !self.pending_sensors.is_empty() {
                        let set = std::mem::take(&mut self.pending_sensors);
                        match fuse(&set, self.fusion_tolerance_ns) {
                            Ok(g) => self.ready.push_back(SessionItem::Map(g)),
                            Err(e) => self
                                .ready
                                .push_back(SessionItem::BadMap { stamp_ns: set[0].stamp_ns(), reason: e.to_string() }),
                        }
                    }
                    self.problems.extend(self.messages.problems());
                }
            }
        }
    }
}

/// The acquisition time of a message: its header stamp, else its log time.
pub fn message_time_ns(m: &RawMessage) -> i64 {
    header_stamp_ns(&m.data).unwrap_or_else(|| i64::try_from(m.log_time_ns).unwrap_or(i64::MAX))
}

/// Why a map message cannot be used as a map. Met in a log, it is a problem of its
/// [`kind`](Self::kind).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// A voxel grid whose geometry or cells are not valid.
    #[error("topic {topic}: map at {stamp_ns} ns")]
    Grid {
        topic: String,
        stamp_ns: i64,
        #[source]
        source: SafetyError,
    },
    #[error("topic {topic}: cloud at {stamp_ns} ns: needs float32 fields x, y, z and a uint8 field label")]
    CloudFields { topic: String, stamp_ns: i64 },
    #[error(
        "topic {topic}: cloud at {stamp_ns} ns: {points} points of {step} bytes do not fit its {bytes} bytes of little-endian data"
    )]
    CloudLayout { topic: String, stamp_ns: i64, points: usize, step: usize, bytes: usize },
    #[error("topic {topic}: cloud at {stamp_ns} ns: state/label byte {byte:#04x} is not a VoxelGrid cell code")]
    CloudCell { topic: String, stamp_ns: i64, byte: u8 },
    /// A cloud whose cell centres do not make a valid grid.
    #[error("topic {topic}: cloud at {stamp_ns} ns")]
    CloudGrid {
        topic: String,
        stamp_ns: i64,
        #[source]
        source: SafetyError,
    },
}

impl MapError {
    /// [`ProblemKind::MalformedMap`], or the kind of the decoding error.
    pub fn kind(&self) -> ProblemKind {
        match self {
            MapError::Decode(e) => e.kind(),
            _ => ProblemKind::MalformedMap,
        }
    }
}

/// The grid of a `/rs4/voxels` (or fused) map message.
fn grid_of(msg: VoxelGridMsg, m: &RawMessage, stamp_ns: i64) -> Result<VoxelGrid, MapError> {
    let geometry = GridGeometry {
        origin_m: Point3::new(msg.origin.x, msg.origin.y, msg.origin.z),
        resolution_m: f64::from(msg.resolution),
        size: msg.size,
    };
    VoxelGrid::new(stamp_ns, msg.header.frame_id, geometry, msg.cells).map_err(|source| MapError::Grid {
        topic: m.channel.topic.clone(),
        stamp_ns,
        source,
    })
}

/// The grid of a `/rs4/points` cloud: float32 `x`, `y`, `z` and uint8 `label` (and
/// optionally uint8 `state`, else occupied) per cell centre, the codes of VoxelGrid.
fn grid_of_points(msg: PointCloud2, m: &RawMessage, stamp_ns: i64) -> Result<VoxelGrid, MapError> {
    let topic = || m.channel.topic.clone();
    let grid = |source| MapError::CloudGrid { topic: topic(), stamp_ns, source };
    let field = |name: &str, datatype: u8| {
        msg.fields.iter().find(|f| f.name == name && f.datatype == datatype).map(|f| f.offset as usize)
    };
    let (Some(x), Some(y), Some(z), Some(label)) = (field("x", 7), field("y", 7), field("z", 7), field("label", 2))
    else {
        return Err(MapError::CloudFields { topic: topic(), stamp_ns });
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
        return Err(MapError::CloudLayout { topic: topic(), stamp_ns, points: n, step, bytes: msg.data.len() });
    }
    if n == 0 {
        // Nothing occupied anywhere: a map with no human (as an all-free grid would be).
        let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.05, size: [1, 1, 1] };
        return VoxelGrid::filled(stamp_ns, msg.header.frame_id, g, Cell::FREE).map_err(grid);
    }
    let f32_at = |p: &[u8], o: usize| f64::from(f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]));
    let mut cells = Vec::with_capacity(n);
    for p in msg.data.chunks_exact(step).take(n) {
        let byte = state.map_or(1, |s| p[s]) | (p[label] << 2);
        let cell = Cell::from_byte(byte).ok_or_else(|| MapError::CloudCell { topic: topic(), stamp_ns, byte })?;
        // float32 centres: round to the micrometre so that the lattice is found.
        let c = [f32_at(p, x), f32_at(p, y), f32_at(p, z)].map(|v| (v * 1e6).round() / 1e6);
        cells.push((Point3::new(c[0], c[1], c[2]), cell));
    }
    VoxelGrid::from_cell_centres(stamp_ns, msg.header.frame_id, &cells, 0.05, 64_000_000).map_err(grid)
}

/// Why a `/job/events` message is not a task event. Met in a log, it is a problem of its
/// [`kind`](Self::kind).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskEventError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The message decodes but does not say a valid event: the topic, time and task, and what.
    #[error("topic {topic} at {log_time_ns} ns: task {task:?}")]
    Invalid {
        topic: String,
        log_time_ns: u64,
        task: String,
        #[source]
        fault: TaskEventFault,
    },
}

impl TaskEventError {
    /// [`ProblemKind::MalformedTaskEvent`], or the kind of the decoding error.
    pub fn kind(&self) -> ProblemKind {
        match self {
            TaskEventError::Decode(e) => e.kind(),
            TaskEventError::Invalid { .. } => ProblemKind::MalformedTaskEvent,
        }
    }
}

/// What is wrong in a decoded task event.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskEventFault {
    #[error("actor {0:?}, expected \"human\", \"robot\" or empty")]
    Actor(String),
    #[error("ADDED payload is not a task")]
    Added(#[source] serde_json::Error),
    #[error("TIME_UPDATE payload, expected {{\"time\": s}}")]
    TimeUpdatePayload(#[source] serde_json::Error),
    #[error("TIME_UPDATE time {0}, expected > 0 s")]
    TimeUpdateTime(f64),
    #[error("kind {0}, expected 0-4 (STARTED..TIME_UPDATE)")]
    Kind(u8),
}

/// Decodes a `/job/events` message into a task event.
pub(crate) fn read_task_event(m: &RawMessage) -> Result<TaskEvent, TaskEventError> {
    task_event(&decode::<TaskEventMsg>(m)?, m)
}

/// The task event a decoded `/job/events` message says.
fn task_event(e: &TaskEventMsg, m: &RawMessage) -> Result<TaskEvent, TaskEventError> {
    let bad = |fault: TaskEventFault| TaskEventError::Invalid {
        topic: m.channel.topic.clone(),
        log_time_ns: m.log_time_ns,
        task: e.task_id.clone(),
        fault,
    };
    let actor = match e.actor.as_str() {
        "" => None,
        "human" => Some(Actor::Human),
        "robot" => Some(Actor::Robot),
        other => return Err(bad(TaskEventFault::Actor(other.to_owned()))),
    };
    let kind = match e.kind {
        0 => TaskEventKind::Started,
        1 => TaskEventKind::Finished,
        2 => TaskEventKind::Failed,
        3 => TaskEventKind::Added(serde_json::from_str(&e.payload).map_err(|err| bad(TaskEventFault::Added(err)))?),
        4 => {
            #[derive(serde::Deserialize)]
            struct Update {
                time: f64,
            }
            let u: Update =
                serde_json::from_str(&e.payload).map_err(|err| bad(TaskEventFault::TimeUpdatePayload(err)))?;
            if !(u.time.is_finite() && u.time > 0.0) {
                return Err(bad(TaskEventFault::TimeUpdateTime(u.time)));
            }
            TaskEventKind::TimeUpdate { time_s: u.time }
        }
        k => return Err(bad(TaskEventFault::Kind(k))),
    };
    Ok(TaskEvent { task: e.task_id.clone(), actor, kind })
}

/// Model joint k is `names[map[k]]`: by name when the names match, else by position.
fn map_joints(model: &RobotModel, names: &[String]) -> Vec<usize> {
    let by_name: Option<Vec<usize>> = model.joint_names().map(|n| names.iter().position(|m| m == n)).collect();
    by_name.unwrap_or_else(|| (0..model.dof()).collect())
}

fn pick(v: &[f64], map: &[usize]) -> Option<Vec<f64>> {
    map.iter().map(|&i| v.get(i).copied()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::msg::{Header, Time};
    use crate::bag::{BagWriter, WriteSettings};

    /// A map whose cells do not fill its grid, a task event of an unknown kind and one whose
    /// payload is not a task: each is a problem of its kind with the text it always had, and
    /// the bad map is a stop.
    #[test]
    fn unusable_messages_are_problems_of_their_kind() {
        let dir = std::env::temp_dir().join(format!("hrc-session-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.mcap");
        let header = |t: i64| Header { stamp: Time::from_ns(t), frame_id: "cell".into() };
        let mut w = BagWriter::create(&path, WriteSettings::default()).unwrap();
        let map = |t: i64, cells: usize| VoxelGridMsg {
            header: header(t),
            resolution: 0.1,
            size: [2, 2, 2],
            cells: vec![0; cells],
            ..VoxelGridMsg::default()
        };
        w.write(topics::FUSED_MAP, 10, &map(10, 8)).unwrap();
        w.write(topics::FUSED_MAP, 20, &map(20, 7)).unwrap();
        let event = |kind: u8, payload: &str| TaskEventMsg {
            header: header(30),
            task_id: "h1".into(),
            actor: "human".into(),
            kind,
            payload: payload.into(),
        };
        w.write(topics::JOB_EVENTS, 30, &event(9, "")).unwrap();
        w.write(topics::JOB_EVENTS, 31, &event(3, "{")).unwrap();
        w.finish().unwrap();

        let bag = Bag::open(&path).unwrap();
        let mut reader = SessionReader::new(&bag, None, 1_000_000).unwrap();
        let items: Vec<_> = reader.by_ref().collect();
        assert!(matches!(items[0], SessionItem::Map(_)), "{items:?}");
        let SessionItem::BadMap { stamp_ns: 20, reason } = &items[1] else { panic!("{items:?}") };
        assert_eq!(reason, "topic /rs4/voxels: map at 20 ns: cells: expected size_x*size_y*size_z = 8 bytes, got 7");
        assert_eq!(items.len(), 2);
        let problems = reader.problems();
        let kinds: Vec<_> = problems.iter().map(|p| (p.kind, p.lost)).collect();
        assert_eq!(
            kinds,
            [
                (ProblemKind::MalformedMap, 1),
                (ProblemKind::MalformedTaskEvent, 1),
                (ProblemKind::MalformedTaskEvent, 1)
            ]
        );
        assert_eq!(problems[0].detail, format!("{reason}; counted as a stop"));
        assert_eq!(
            problems[1].detail,
            "topic /job/events at 30 ns: task \"h1\": kind 9, expected 0-4 (STARTED..TIME_UPDATE)"
        );
        assert!(
            problems[2].detail.starts_with("topic /job/events at 31 ns: task \"h1\": ADDED payload is not a task: EOF"),
            "{}",
            problems[2].detail
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
