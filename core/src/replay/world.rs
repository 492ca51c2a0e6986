//! What feeds the closed loop from outside the robot: maps of the cell and human task events.
//!
//! Two worlds sit behind [`World`]: the logged one ([`LoggedWorld`], a bag replayed as it was
//! recorded; the logged human does not react to the replayed robot) and the simulated cell of
//! the recorder. The engine asks the world for what is due at each tick; the world never sees
//! the wall clock.

use nalgebra::Point3;

use super::session::{SessionItem, SessionReader, TaskEvent, TaskEventKind};
use crate::bag::{Bag, Filter, Problem, ProblemKind, check_schema, topics};
use crate::error_chain;
use crate::safety::{Capsule, Cell, GridGeometry, VoxelGrid};
use crate::schedule::Actor;

/// An input from the world, due at `due_ns` (its stamp plus the modelled delivery latency).
#[derive(Debug, Clone, PartialEq)]
pub enum WorldInput {
    /// The fused map of the cell: what the safety layer and the planner see.
    Map(VoxelGrid),
    /// One sensor's map before fusion: recorded, not used (the fused map holds it).
    SensorMap { sensor: usize, map: VoxelGrid },
    /// A map arrived but cannot be used.
    BadMap { stamp_ns: i64, reason: String },
}

/// The world of a replay.
pub trait World {
    /// The stamp of the session's first map: time zero of the replay, ns.
    fn start_ns(&self) -> i64;
    /// The next input whose acquisition stamp plus `latency_ns` is at or before `now_ns`.
    fn poll(&mut self, now_ns: i64, latency_ns: i64) -> Option<WorldInput>;
    /// Nothing more will come.
    fn exhausted(&self) -> bool;
    /// Problems met so far (damage in a log).
    fn problems(&self) -> Vec<Problem>;

    /// Whether the world looks at the robot at `now_ns` (a simulated camera fires): the engine
    /// then calls [`see_robot`](Self::see_robot) before [`poll`](Self::poll).
    fn wants_robot(&self, _now_ns: i64) -> bool {
        false
    }
    /// The simulated robot's spheres at `now_ns`, cell frame.
    fn see_robot(&mut self, _now_ns: i64, _spheres: &[Capsule]) {}
    /// The scheduler gave the human `task`, whose work takes `work_s`. `true` when the world
    /// times it and reports its end through [`human_finished`](Self::human_finished) (a
    /// simulated human); `false` leaves the timing to the engine (a log's human, who does what
    /// the log says).
    fn human_assigned(&mut self, _now_ns: i64, _task: &str, _work_s: f64) -> bool {
        false
    }
    /// Whether the human's task, timed by the world, ended by `now_ns` (once per task).
    fn human_finished(&mut self, _now_ns: i64) -> bool {
        false
    }
    /// The human's task failed: they stop working at it.
    fn human_stopped(&mut self, _now_ns: i64) {}
}

/// What to do when the log ends before the job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterLog {
    /// No more maps: the watchdog stops the robot, as it would in the cell.
    #[default]
    Stop,
    /// An empty cell at the log's map rate, for logs shorter than the replayed job.
    Empty,
}

/// A bag's maps, in log order, each due at its stamp plus the latency.
#[derive(Debug)]
pub struct LoggedWorld<'a> {
    reader: SessionReader<'a>,
    peeked: Option<WorldInput>,
    start_ns: i64,
    last_stamp_ns: i64,
    delivered: u64,
    after_log: AfterLog,
    /// Stamp of the next empty map after the log ([`AfterLog::Empty`]), once the log is over.
    next_empty_ns: Option<i64>,
}

impl WorldInput {
    /// The acquisition stamp, ns: the input is due at this plus the delivery latency.
    pub fn stamp_ns(&self) -> i64 {
        match self {
            WorldInput::Map(m) | WorldInput::SensorMap { map: m, .. } => m.stamp_ns(),
            WorldInput::BadMap { stamp_ns, .. } => *stamp_ns,
        }
    }
}

fn next_input(reader: &mut SessionReader<'_>) -> Option<WorldInput> {
    for item in reader.by_ref() {
        match item {
            SessionItem::Map(m) => return Some(WorldInput::Map(m)),
            SessionItem::BadMap { stamp_ns, reason } => return Some(WorldInput::BadMap { stamp_ns, reason }),
            _ => {}
        }
    }
    None
}

impl<'a> LoggedWorld<'a> {
    /// The world of `reader`'s maps; time zero is the first map's stamp. `None` when the log
    /// holds no map at all (which a reader without a robot has refused already, saying why).
    pub fn new(mut reader: SessionReader<'a>, after_log: AfterLog) -> Option<Self> {
        let first = next_input(&mut reader)?;
        let start_ns = first.stamp_ns();
        Some(Self {
            reader,
            peeked: Some(first),
            start_ns,
            last_stamp_ns: start_ns,
            delivered: 0,
            after_log,
            next_empty_ns: None,
        })
    }

    /// Maps (good and bad) delivered so far, and the stamp of the last.
    pub fn delivered(&self) -> (u64, i64) {
        (self.delivered, self.last_stamp_ns)
    }

    /// The log's mean map period, ns.
    fn period_ns(&self) -> i64 {
        if self.delivered > 1 {
            ((self.last_stamp_ns - self.start_ns) / (self.delivered as i64 - 1)).max(1)
        } else {
            66_666_667
        }
    }
}

impl World for LoggedWorld<'_> {
    fn start_ns(&self) -> i64 {
        self.start_ns
    }

    fn poll(&mut self, now_ns: i64, latency_ns: i64) -> Option<WorldInput> {
        if self.peeked.is_none() && !self.reader.is_done() {
            self.peeked = next_input(&mut self.reader);
        }
        match &self.peeked {
            Some(input) if input.stamp_ns().saturating_add(latency_ns) <= now_ns => {
                self.delivered += 1;
                self.last_stamp_ns = self.last_stamp_ns.max(input.stamp_ns());
                self.peeked.take()
            }
            Some(_) => None,
            None if self.after_log == AfterLog::Empty => {
                let period = self.period_ns();
                let next = *self.next_empty_ns.get_or_insert(self.last_stamp_ns + period);
                (next.saturating_add(latency_ns) <= now_ns).then(|| {
                    self.next_empty_ns = Some(next + period);
                    WorldInput::Map(empty_map(next))
                })
            }
            None => None,
        }
    }

    fn exhausted(&self) -> bool {
        self.after_log == AfterLog::Stop && self.peeked.is_none() && self.reader.is_done()
    }

    fn problems(&self) -> Vec<Problem> {
        self.reader.problems()
    }
}

/// A cell with nothing in it: one free cell.
fn empty_map(stamp_ns: i64) -> VoxelGrid {
    let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.05, size: [1, 1, 1] };
    // A valid one-cell geometry: this cannot fail.
    VoxelGrid::filled(stamp_ns, "cell", g, Cell::FREE).unwrap_or_else(|e| unreachable!("{e}"))
}

/// The task events of a log (`/job/events`), in time order, with the problems met reading
/// them: a small topic, read whole before the replay so that a human task knows from the start
/// whether the log will say when it ends. Reading it reads every chunk of the log, so the
/// problems are also the damage of the whole log, met before the replay's world meets it (or
/// never, when the job is done first).
pub fn logged_task_events(bag: &Bag) -> (Vec<(i64, TaskEvent)>, Vec<Problem>) {
    let mut out = Vec::new();
    let mut problems = Vec::new();
    let mut messages = bag.messages(Filter { topics: Some(vec![topics::JOB_EVENTS.to_owned()]), ..Filter::default() });
    let mut checked = false;
    for m in messages.by_ref() {
        if !checked {
            checked = true;
            if let Err(p) = check_schema(&m.channel) {
                let file = bag.files[m.file].display().to_string();
                let detail = format!("{}; its messages are skipped", error_chain(&p));
                problems.push(Problem::new(file, ProblemKind::SchemaMismatch, detail, 0));
                break;
            }
        }
        match super::session::read_task_event(&m) {
            Ok(event) => out.push((super::session::message_time_ns(&m), event)),
            Err(e) => problems.push(Problem::of_error(bag.files[m.file].display().to_string(), e.kind(), &e, 1)),
        }
    }
    out.sort_by_key(|(t, _)| *t);
    problems.extend(messages.problems());
    (out, problems)
}

/// Whether the log says when `task` ends for the human (a FINISHED event).
pub fn logged_finish(events: &[(i64, TaskEvent)], task: &str) -> Option<LoggedSpan> {
    // The robot's events for the same task say nothing of the human's time.
    let human = |e: &TaskEvent, kind: TaskEventKind| e.task == task && e.kind == kind && e.actor != Some(Actor::Robot);
    let started = events.iter().find(|(_, e)| human(e, TaskEventKind::Started)).map(|(t, _)| *t);
    let finished = events.iter().find(|(_, e)| human(e, TaskEventKind::Finished)).map(|(t, _)| *t)?;
    Some(LoggedSpan { started_ns: started, finished_ns: finished })
}

/// When the logged human did a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoggedSpan {
    pub started_ns: Option<i64>,
    pub finished_ns: i64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::msg::{Header, TaskEventMsg, Time};
    use crate::bag::testing::{chunk_offsets, spoil_chunk, write_maps};
    use crate::bag::{BagWriter, WriteSettings};

    /// Reading the events reads the whole log: damage far from any event, where the replay's
    /// world may never get to, is a problem of the events' reading too.
    #[test]
    fn the_events_reading_reports_the_damage_of_the_whole_log() {
        let dir = std::env::temp_dir().join(format!("hrc-world-events-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.mcap");
        let mut w = BagWriter::create(&path, WriteSettings { chunk_size: 512 }).unwrap();
        let event = TaskEventMsg {
            header: Header { stamp: Time::from_ns(0), frame_id: "cell".into() },
            task_id: "h1".into(),
            actor: "human".into(),
            kind: 0,
            payload: String::new(),
        };
        w.write(topics::JOB_EVENTS, 0, &event).unwrap();
        write_maps(&mut w);
        w.finish().unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        let chunks = chunk_offsets(&bytes);
        let last = chunks[chunks.len() - 1];
        spoil_chunk(&mut bytes, last);
        std::fs::write(&path, &bytes).unwrap();

        let bag = Bag::open(&path).unwrap();
        let (events, problems) = logged_task_events(&bag);
        assert_eq!(events.len(), 1);
        assert_eq!(problems.iter().map(|p| p.kind).collect::<Vec<_>>(), [ProblemKind::ChunkNotDecompressible]);
        assert!(problems[0].detail.starts_with(&format!("chunk at byte {last} ")), "{}", problems[0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
