//! The recorder at the end of each tick: the replay's output log (`docs/log-format.md`, topics a
//! replay writes), or nothing (benchmarks).

use std::path::Path;

use crate::bag::msg::{
    Float64MultiArray, Header, JointState, PointCloud2, PointField, SafetyStateMsg, TaskEventMsg, Time, VoxelGridMsg,
    Xyz,
};
use crate::bag::{BagError, BagWriter, WriteSettings, topics};
use crate::safety::{HumanSide, SafetyState, VoxelGrid};

use super::summary::{Event, EventKind};

/// One tick as the recorder sees it.
#[derive(Debug, Clone, Copy)]
pub struct TickRecord<'a> {
    /// Absolute time (the log's clock), ns.
    pub t_ns: i64,
    pub q: &'a [f64],
    pub q_dot: &'a [f64],
    pub alpha: f64,
    pub s: f64,
    pub s_dot: f64,
    pub v_rh_mps: f64,
    pub v_max_filtered_mps: f64,
    pub state: &'a SafetyState,
}

/// What the engine hands on at each tick, map and event.
pub trait Recorder {
    fn tick(&mut self, tick: &TickRecord<'_>);
    fn map(&mut self, t_ns: i64, map: &VoxelGrid, side: HumanSide);
    /// One sensor's map before fusion (a simulated world's cameras).
    fn sensor_map(&mut self, _t_ns: i64, _sensor: usize, _map: &VoxelGrid) {}
    fn event(&mut self, t_ns: i64, event: &Event);
    /// Closes the output; the first write error met, if any.
    fn finish(&mut self) -> Result<(), BagError>;
}

/// Records nothing.
#[derive(Debug, Default)]
pub struct NullRecorder;

impl Recorder for NullRecorder {
    fn tick(&mut self, _: &TickRecord<'_>) {}
    fn map(&mut self, _: i64, _: &VoxelGrid, _: HumanSide) {}
    fn event(&mut self, _: i64, _: &Event) {}
    fn finish(&mut self) -> Result<(), BagError> {
        Ok(())
    }
}

/// Hands everything to both recorders (a log and a progress display, say).
#[derive(Debug)]
pub struct Tee<'a, A: Recorder + ?Sized, B: Recorder + ?Sized>(pub &'a mut A, pub &'a mut B);

impl<A: Recorder + ?Sized, B: Recorder + ?Sized> Recorder for Tee<'_, A, B> {
    fn tick(&mut self, tick: &TickRecord<'_>) {
        self.0.tick(tick);
        self.1.tick(tick);
    }
    fn map(&mut self, t_ns: i64, map: &VoxelGrid, side: HumanSide) {
        self.0.map(t_ns, map, side);
        self.1.map(t_ns, map, side);
    }
    fn sensor_map(&mut self, t_ns: i64, sensor: usize, map: &VoxelGrid) {
        self.0.sensor_map(t_ns, sensor, map);
        self.1.sensor_map(t_ns, sensor, map);
    }
    fn event(&mut self, t_ns: i64, event: &Event) {
        self.0.event(t_ns, event);
        self.1.event(t_ns, event);
    }
    fn finish(&mut self) -> Result<(), BagError> {
        let a = self.0.finish();
        let b = self.1.finish();
        a.and(b)
    }
}

/// Which log a [`BagRecorder`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// What a replay did (`/replay/...` topics, the human side of each map as points).
    Replay,
    /// A session as a cell would log it (`/joint_states`, `/rs4/safety`, `/rs4/voxels`,
    /// `/rs4/sensor_<k>/voxels`, `/job/events`): what `hrc record` writes and `hrc replay` reads.
    Session,
}

/// Writes the log of a run. [`Profile::Replay`]: `/replay/joint_states`, `/replay/scaling` and
/// `/replay/safety` every tick, `/replay/human_points` per map, `/replay/events`.
/// [`Profile::Session`]: the session topics of `docs/log-format.md`.
#[derive(Debug)]
pub struct BagRecorder {
    writer: Option<BagWriter>,
    names: Vec<String>,
    error: Option<BagError>,
    profile: Profile,
    /// Robot topics on one tick in this many.
    every: u64,
    ticks: u64,
}

impl BagRecorder {
    /// A replay's log.
    pub fn create(path: &Path, joint_names: Vec<String>) -> Result<Self, BagError> {
        Self::with_profile(path, joint_names, Profile::Replay, 1)
    }

    /// A session's log, the robot's topics on one tick in `every`.
    pub fn session(path: &Path, joint_names: Vec<String>, every: u64) -> Result<Self, BagError> {
        Self::with_profile(path, joint_names, Profile::Session, every)
    }

    fn with_profile(path: &Path, names: Vec<String>, profile: Profile, every: u64) -> Result<Self, BagError> {
        let writer = Some(BagWriter::create(path, WriteSettings::default())?);
        Ok(Self { writer, names, error: None, profile, every: every.max(1), ticks: 0 })
    }

    fn write<M: crate::bag::msg::RosMessage>(&mut self, topic: &str, t_ns: i64, msg: &M) {
        if self.error.is_some() {
            return;
        }
        if let Some(w) = self.writer.as_mut()
            && let Err(e) = w.write(topic, t_ns.max(0) as u64, msg)
        {
            self.error = Some(e);
        }
    }

    fn grid(&mut self, topic: &str, t_ns: i64, map: &VoxelGrid) {
        self.write(topic, t_ns, &grid_message(map));
    }
}

/// A map as the log carries it (`hrc_msgs/msg/VoxelGrid`), stamped with its acquisition time.
/// The cell side becomes a `float32`: a writer of maps that must replay exactly builds its grid
/// with that value.
pub fn grid_message(map: &VoxelGrid) -> VoxelGridMsg {
    let g = map.geometry();
    VoxelGridMsg {
        header: header(map.stamp_ns(), map.frame_id()),
        origin: Xyz { x: g.origin_m.x, y: g.origin_m.y, z: g.origin_m.z },
        resolution: g.resolution_m as f32,
        size: g.size,
        cells: map.bytes().to_vec(),
    }
}

fn header(t_ns: i64, frame: &str) -> Header {
    Header { stamp: Time::from_ns(t_ns), frame_id: frame.to_owned() }
}

impl Recorder for BagRecorder {
    fn tick(&mut self, t: &TickRecord<'_>) {
        let k = self.ticks;
        self.ticks += 1;
        if !k.is_multiple_of(self.every) {
            return;
        }
        let (joints, safety_topic) = match self.profile {
            Profile::Replay => (topics::REPLAY_JOINT_STATES, topics::REPLAY_SAFETY),
            Profile::Session => (topics::JOINT_STATES, topics::SAFETY),
        };
        let js = JointState {
            header: header(t.t_ns, "base"),
            name: self.names.clone(),
            position: t.q.to_vec(),
            velocity: t.q_dot.to_vec(),
            effort: Vec::new(),
        };
        self.write(joints, t.t_ns, &js);
        if self.profile == Profile::Replay {
            let scaling = Float64MultiArray {
                dim: Vec::new(),
                data_offset: 0,
                data: vec![t.alpha, t.s, t.s_dot, t.v_rh_mps, t.v_max_filtered_mps],
            };
            self.write(topics::REPLAY_SCALING, t.t_ns, &scaling);
        }
        let s = t.state;
        let safety = SafetyStateMsg {
            header: header(t.t_ns, "cell"),
            v_max: s.v_max_mps,
            n_rh: Xyz { x: s.n_rh.x, y: s.n_rh.y, z: s.n_rh.z },
            distance: s.distance_m,
            stop: s.stop,
        };
        self.write(safety_topic, t.t_ns, &safety);
    }

    fn sensor_map(&mut self, t_ns: i64, sensor: usize, map: &VoxelGrid) {
        if self.profile == Profile::Session {
            self.grid(&topics::sensor_map(sensor), t_ns, map);
        }
    }

    fn map(&mut self, t_ns: i64, map: &VoxelGrid, side: HumanSide) {
        if self.profile == Profile::Session {
            return self.grid(topics::FUSED_MAP, t_ns, map);
        }
        let g = map.geometry();
        let mut data = Vec::new();
        let mut n = 0u32;
        for (index, cell) in map.non_free() {
            if !side.contains(cell) {
                continue;
            }
            let c = g.centre_m(g.coords(index));
            for v in [c.x, c.y, c.z] {
                data.extend_from_slice(&(v as f32).to_le_bytes());
            }
            data.push(cell.byte() >> 2);
            data.push(cell.byte() & 0b11);
            n += 1;
        }
        let field =
            |name: &str, offset: u32, datatype: u8| PointField { name: name.into(), offset, datatype, count: 1 };
        let cloud = PointCloud2 {
            header: header(map.stamp_ns(), map.frame_id()),
            height: 1,
            width: n,
            fields: vec![
                field("x", 0, 7),
                field("y", 4, 7),
                field("z", 8, 7),
                field("label", 12, 2),
                field("state", 13, 2),
            ],
            is_bigendian: false,
            point_step: 14,
            row_step: 14 * n,
            data,
            is_dense: true,
        };
        self.write(topics::REPLAY_HUMAN_POINTS, t_ns, &cloud);
    }

    fn event(&mut self, t_ns: i64, event: &Event) {
        // The task events of the replayed job, in the codes of hrc_msgs/TaskEvent; the other
        // events (safety, replans) are in events.jsonl.
        let (task, actor, kind, payload) = match &event.kind {
            EventKind::Dispatch { task, actor, .. } => (task, Some(*actor), 0, String::new()),
            EventKind::TaskEnd { task, actor } => (task, Some(*actor), 1, String::new()),
            EventKind::TaskFailed { task, actor, reason } => {
                (task, Some(*actor), 2, serde_json::to_string(reason).unwrap_or_default())
            }
            _ => return,
        };
        let msg = TaskEventMsg {
            header: header(t_ns, ""),
            task_id: task.clone(),
            actor: actor.map(|a| a.name().to_owned()).unwrap_or_default(),
            kind,
            payload,
        };
        let topic = match self.profile {
            Profile::Replay => topics::REPLAY_EVENTS,
            Profile::Session => topics::JOB_EVENTS,
        };
        self.write(topic, t_ns, &msg);
    }

    fn finish(&mut self) -> Result<(), BagError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        match self.writer.take() {
            Some(w) => w.finish().map(|_| ()),
            None => Ok(()),
        }
    }
}
