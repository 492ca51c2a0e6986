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
    /// What the log `lacks` may have been in it: the problems met reading it (skipped chunks,
    /// a cut, unusable messages) are why none could be read.
    Damaged {
        lacks: Box<SessionError>,
        problems: Vec<Problem>,
    },
}

/// The problems a refusal names, at most: a person reads it, and `hrc info` lists them all.
const NAMED_PROBLEMS: usize = 10;

impl SessionError {
    /// This lack with the problems that may explain it; itself when there are none.
    pub(crate) fn explained_by(self, problems: Vec<Problem>) -> SessionError {
        if problems.is_empty() { self } else { SessionError::Damaged { lacks: Box::new(self), problems } }
    }
}

/// `3 chunks could not be read: DETAIL; DETAIL; ...`, each problem by its detail (and its file
/// when they are not all of one).
fn describe(problems: &[Problem]) -> String {
    let n = problems.len();
    let s = if n == 1 { "" } else { "s" };
    let head = if problems.iter().all(|p| p.kind.skips_chunk()) {
        format!("{n} chunk{s} could not be read")
    } else {
        format!("{n} problem{s} met reading it")
    };
    let one_file = problems.iter().all(|p| p.file == problems[0].file);
    let mut named: Vec<String> =
        problems.iter().take(NAMED_PROBLEMS).map(|p| if one_file { p.detail.clone() } else { p.to_string() }).collect();
    if n > NAMED_PROBLEMS {
        named.push(format!("and {} more (hrc info lists them all)", n - NAMED_PROBLEMS));
    }
    format!("{head}: {}", named.join("; "))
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
            SessionError::Damaged { lacks, problems } => write!(f, "{lacks} ({})", describe(problems)),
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
    /// The file of the first of `pending_sensors`, which a set that cannot be fused is named by.
    pending_file: usize,
    checked: BTreeSet<String>,
    bad_channels: BTreeSet<String>,
    problems: Vec<Problem>,
    /// Items ready to be returned (a fused set and the map that closed it).
    ready: std::collections::VecDeque<SessionItem>,
    done: bool,
}

impl<'a> SessionReader<'a> {
    /// A reader of `bag`'s maps, task events and recorded safety, and, given a `robot`, of its
    /// joint states (then required). Without a robot it is the world of a replay, which starts
    /// at the first map: a log where none can be read is refused too, with what was met reading
    /// it (damage, a map topic of the wrong type), as is a log whose damage hides its topics.
    pub fn new(bag: &'a Bag, robot: Option<&RobotModel>, fusion_tolerance_ns: i64) -> Result<Self, SessionError> {
        let (all, damage) = bag.topics();
        let sensors: Vec<String> = all.iter().filter(|t| topics::is_sensor_map(t)).cloned().collect();
        let source = if all.contains(topics::FUSED_MAP) {
            MapSource::Fused
        } else if !sensors.is_empty() {
            MapSource::Sensors(sensors)
        } else if all.contains(topics::MAP_POINTS) {
            MapSource::Points
        } else {
            return Err(SessionError::NoMaps.explained_by(damage));
        };
        if robot.is_some() && !all.contains(topics::JOINT_STATES) {
            return Err(SessionError::NoJointStates.explained_by(damage));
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
        let mut reader = Self {
            bag,
            messages: bag.messages(Filter { topics: Some(wanted), ..Filter::default() }),
            source,
            robot: robot.cloned(),
            joint_map: None,
            fusion_tolerance_ns,
            pending_sensors: Vec::new(),
            pending_file: 0,
            checked: BTreeSet::new(),
            bad_channels: BTreeSet::new(),
            problems: Vec::new(),
            ready: Default::default(),
            done: false,
        };
        if robot.is_none() {
            reader.read_to_first_map()?;
        }
        Ok(reader)
    }

    /// Reads on until a map (good or bad) is ready, keeping what comes before it for the caller.
    fn read_to_first_map(&mut self) -> Result<(), SessionError> {
        let is_map = |i: &SessionItem| matches!(i, SessionItem::Map(_) | SessionItem::BadMap { .. });
        let mut seen = 0;
        while !self.ready.range(seen..).any(is_map) {
            if self.done {
                return Err(SessionError::NoMaps.explained_by(self.problems()));
            }
            seen = self.ready.len();
            self.advance();
        }
        Ok(())
    }

    pub fn map_source(&self) -> &MapSource {
        &self.source
    }

    /// Everything that could not be used so far, then the damage met so far in the log (the
    /// reader reads a little ahead of what it has returned).
    pub fn problems(&self) -> Vec<Problem> {
        self.problems.iter().cloned().chain(self.messages.problems()).collect()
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
            self.fuse_pending();
        }
        if self.pending_sensors.is_empty() {
            self.pending_file = m.file;
        }
        self.pending_sensors.push(grid);
    }

    fn fuse_pending(&mut self) {
        let set = std::mem::take(&mut self.pending_sensors);
        if set.is_empty() {
            return;
        }
        match fuse(&set, self.fusion_tolerance_ns) {
            Ok(g) => self.ready.push_back(SessionItem::Map(g)),
            Err(e) => {
                let stamp_ns = set[0].stamp_ns();
                let file = self.bag.files[self.pending_file].display().to_string();
                let what = format!("sensor maps at {stamp_ns} ns not fused: {e}; counted as a stop");
                self.problems.push(Problem::new(file, ProblemKind::UnfusedMaps, what, set.len() as u64));
                self.ready.push_back(SessionItem::BadMap { stamp_ns, reason: e.to_string() });
            }
        }
    }

    /// Reads one message, or ends the log.
    fn advance(&mut self) {
        match self.messages.next() {
            Some(m) => self.take(m),
            None => {
                self.done = true;
                // The last set of sensor maps has nothing after it to close it.
                self.fuse_pending();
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
            self.advance();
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
    use crate::bag::testing::{chunk_offsets, spoil_chunk, tiny_map, write_maps};
    use crate::bag::{BagWriter, WriteSettings};

    /// A log of 100 fused maps 10 ms apart in small chunks, whose bytes `damage` changes.
    fn maps_log(name: &str, damage: impl FnOnce(&mut Vec<u8>)) -> (std::path::PathBuf, Bag) {
        let dir = std::env::temp_dir().join(format!("hrc-session-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.mcap");
        let mut w = BagWriter::create(&path, WriteSettings { chunk_size: 512 }).unwrap();
        write_maps(&mut w);
        w.finish().unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        damage(&mut bytes);
        std::fs::write(&path, &bytes).unwrap();
        let bag = Bag::open(&path).unwrap();
        (dir, bag)
    }

    /// A skipped chunk is a problem as soon as the reader has passed it, not only once the
    /// log has been read to its end (a replay stops reading when its job is done).
    #[test]
    fn damage_is_a_problem_as_soon_as_it_is_met() {
        let (dir, bag) = maps_log("met", |b| {
            let chunks = chunk_offsets(b);
            assert!(chunks.len() > 4, "{chunks:?}");
            spoil_chunk(b, chunks[1]);
        });
        let mut reader = SessionReader::new(&bag, None, 1_000_000).unwrap();
        let mut read = 0;
        while reader.problems().is_empty() {
            assert!(reader.next().is_some(), "the log ended before its damage was met");
            read += 1;
        }
        assert!(!reader.is_done() && read < 50, "{read} maps read");
        let problems = reader.problems();
        assert_eq!(problems.iter().map(|p| p.kind).collect::<Vec<_>>(), [ProblemKind::ChunkNotDecompressible]);
        assert!(problems[0].detail.starts_with("chunk at byte "), "{}", problems[0]);
        // The rest is read past the damage, which stays one problem.
        let all = read + reader.by_ref().count();
        assert!(all > 80 && all < 100, "{all} of 100 maps");
        assert_eq!(reader.problems(), problems);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A log whose maps cannot be read says why: the chunks that hold them, or the cut and the
    /// spoiled chunk that hide their topic, when there is no summary section to name it.
    #[test]
    fn a_log_without_readable_maps_is_refused_with_its_damage() {
        let (dir, bag) = maps_log("lost", |b| {
            for at in chunk_offsets(b) {
                spoil_chunk(b, at);
            }
        });
        let e = SessionReader::new(&bag, None, 1_000_000).unwrap_err();
        let SessionError::Damaged { lacks, problems } = &e else { panic!("{e:?}") };
        assert_eq!(**lacks, SessionError::NoMaps);
        assert!(problems.iter().all(|p| p.kind == ProblemKind::ChunkNotDecompressible), "{problems:?}");
        let text = e.to_string();
        let head = format!("{} ({} chunks could not be read: chunk at byte ", SessionError::NoMaps, problems.len());
        assert!(problems.len() > NAMED_PROBLEMS && text.starts_with(&head), "{text}");
        assert!(text.ends_with("more (hrc info lists them all))"), "{text}");
        std::fs::remove_dir_all(&dir).unwrap();

        let (dir, bag) = maps_log("hidden", |b| {
            let first = chunk_offsets(b)[0];
            spoil_chunk(b, first);
            b.truncate(b.len() / 2);
        });
        let e = SessionReader::new(&bag, None, 1_000_000).unwrap_err();
        let SessionError::Damaged { lacks, problems } = &e else { panic!("{e:?}") };
        assert_eq!(**lacks, SessionError::NoMaps);
        let kinds: Vec<_> = problems.iter().map(|p| p.kind).collect();
        assert_eq!(kinds, [ProblemKind::ChunkNotDecompressible, ProblemKind::Truncated, ProblemKind::UnknownChannel]);
        assert!(e.to_string().contains(" (3 problems met reading it: chunk at byte "), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Sensor maps that cannot be fused are a problem at the end of the log too.
    #[test]
    fn the_last_set_of_sensor_maps_is_fused_like_the_others() {
        let dir = std::env::temp_dir().join(format!("hrc-session-fuse-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.mcap");
        let mut w = BagWriter::create(&path, WriteSettings::default()).unwrap();
        for (t, side) in [(0, 2), (100_000_000, 2), (100_000_000, 3)] {
            w.write(&topics::sensor_map(usize::from(side == 3)), t as u64, &tiny_map(t, side)).unwrap();
        }
        w.finish().unwrap();
        let bag = Bag::open(&path).unwrap();
        let mut reader = SessionReader::new(&bag, None, 1_000_000).unwrap();
        let items: Vec<_> = reader.by_ref().collect();
        assert!(
            matches!(items[..], [SessionItem::Map(_), SessionItem::BadMap { stamp_ns: 100_000_000, .. }]),
            "{items:?}"
        );
        let problems = reader.problems();
        assert_eq!(problems.iter().map(|p| (p.kind, p.lost)).collect::<Vec<_>>(), [(ProblemKind::UnfusedMaps, 2)]);
        assert_eq!(problems[0].file, path.display().to_string());
        std::fs::remove_dir_all(&dir).unwrap();
    }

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
