//! What a replay reports (`docs/run-directory.md`): `summary.json` (deterministic), `timings.json` (wall
//! clock, never compared), the timeline, the events and the Gantt chart.

use serde::{Deserialize, Serialize};

use crate::bag::{Problem, ProblemKind};
use crate::output::DirKind;
use crate::plan::Blocked;
use crate::safety::StopCause;
use crate::schedule::{Actor, Cause, SchedulerKind, TaskOutcome};

pub const SCHEMA: &str = "hrc.replay/1";

/// `hrc replay`'s run directory; its marker holds the schema of its `summary.json`.
pub const RUN_DIR: DirKind = DirKind { what: "run directory", format: SCHEMA };

/// `summary.json`: the same bytes for the same inputs on any machine. It reads back with
/// serde (`hrc report` does), so a reader of run directories shares these types.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// [`SCHEMA`].
    pub schema: String,
    pub scheduler: SchedulerKind,
    pub cell: String,
    pub session: SessionFigures,
    /// When the last task ended, s from the session start; `None` (null) when tasks are left.
    pub makespan_s: Option<f64>,
    pub nominal_makespan_s: f64,
    pub nominal_objective: f64,
    pub unfinished: Vec<String>,
    pub tasks: Vec<TaskFigures>,
    /// After the nominal plan, in time order.
    pub reschedules: Vec<RescheduleFigures>,
    pub replans: ReplanFigures,
    pub safety: SafetyFigures,
    pub robot: Busy,
    pub human: Busy,
    /// Damage in the log; non-empty means the figures have gaps (exit code 3).
    pub problems: Vec<ProblemFigures>,
    /// The robot's links whose collision mesh could not be read, each with the reason and the
    /// weaker cover used instead (`docs/robots.md`); empty when the cover holds the robot.
    #[serde(default)]
    pub robot_cover: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionFigures {
    /// The log's file name.
    pub bag: String,
    /// Stamp of the first map: time zero, ns.
    pub start_ns: i64,
    /// From the first to the last map the replay consumed (it stops when the job is done), s.
    pub duration_s: f64,
    pub maps: u64,
    /// Simulated time replayed, s.
    pub replayed_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskFigures {
    pub id: String,
    pub actor: Actor,
    pub start_s: f64,
    pub end_s: f64,
    /// The actor's nominal time for the task when it was dispatched, s.
    pub nominal_s: Option<f64>,
    pub outcome: TaskOutcome,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RescheduleFigures {
    pub at_s: f64,
    pub cause: Vec<Cause>,
    pub objective: f64,
    pub makespan_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ReplanFigures {
    /// Collisions found in the horizon (Alg. 2 line 8), replanned or not.
    pub count: u64,
    /// Replans that found a way around.
    pub solved: u64,
    pub tmp_fails: u64,
    /// Retries after `T` in tmpFail, and those that found a way.
    pub retries: u64,
    pub retries_solved: u64,
    /// Motions whose goal was unreachable on the static map (Alg. 2 `Fail`).
    pub fails: u64,
    /// Collisions found too close ahead for the arm to stop at `q_free` within its
    /// acceleration limits: it stopped farther along its path (a late brake of Alg. 2).
    #[serde(default)]
    pub late_brakes: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Violations {
    /// Ticks where the robot's speed towards the human exceeded `v_max` by more than 1e-6 m/s.
    pub count: u64,
    pub duration_s: f64,
    /// The most negative margin, m/s (0 with none).
    pub worst_mps: f64,
    /// Violations in ticks where the scaler had not given up its acceleration limits: a bug if
    /// ever non-zero.
    pub outside_give_ups: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyFigures {
    /// Over the maps' closest pairs; `None` (null) when no human was ever seen.
    pub min_distance_m: Option<f64>,
    /// `v_max - v_RH` over the ticks with a human; `None` when there was none.
    pub min_margin_mps: Option<f64>,
    pub violations: Violations,
    /// Time the robot had motion left but was held (alpha = 0), s.
    pub stop_s: f64,
    /// Time it moved with 0 < alpha < 1, s.
    pub slowed_s: f64,
    pub accel_relaxed_ticks: u64,
    /// Times the newest map grew older than the watchdog allows.
    pub stale_maps: u64,
    /// The farthest the arm was from the point of its path the scaler stood at (`q_c = q(s)`,
    /// Eq. 20) after a tick of a motion, largest over the joints, rad. The arm trails `q_c` by
    /// about a millirad at full speed (it holds each tick's speed command over the tick); a
    /// larger gap opens where it cannot follow the path: a brake harder than its acceleration
    /// limits allow at the rate it runs. Alg. 2 brakes within them (past `q_free` if need be,
    /// [`ReplanFigures::late_brakes`]) and the scaler never runs a path faster than it can
    /// follow it to its next stop ([`RateCap`](crate::scale::RateCap)), so such gaps stay
    /// small. Since the command is a speed (Eq. 18), a gap stays as an offset from the
    /// planned, collision-checked path, and from the replans that start at `q_c`, until the
    /// motion ends.
    #[serde(default)]
    pub path_gap_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Busy {
    pub busy_s: f64,
    pub idle_s: f64,
}

/// A problem met reading the log: the file, its kind (`"truncated"`, `"chunk_crc"`, ...: see
/// [`ProblemKind`]), what was found and the messages lost, as `hrc info --json` gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProblemFigures {
    pub file: String,
    pub kind: ProblemKind,
    pub detail: String,
    pub lost: u64,
}

impl From<&Problem> for ProblemFigures {
    fn from(p: &Problem) -> Self {
        Self { file: p.file.clone(), kind: p.kind, detail: p.detail.clone(), lost: p.lost }
    }
}

/// `timings.json`: wall clock, measured and reported apart, never fed back into the loop.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Timings {
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// Wall seconds per layer.
    pub layers: Layers,
    /// Each plan (the static plan of a motion), replan and retry, us.
    pub plans_us: Vec<f64>,
    pub replans_us: Vec<f64>,
    /// Each reschedule's solve, ms (the nominal plan first).
    pub reschedules_ms: Vec<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Layers {
    /// Reading and decoding the maps, and the safety layer's closest pair on each.
    pub world_s: f64,
    pub safety_s: f64,
    pub planner_s: f64,
    pub scheduler_s: f64,
    pub scaler_s: f64,
    pub arm_s: f64,
    pub recorder_s: f64,
}

/// One row of `timeline.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimelineRow {
    pub t_s: f64,
    /// The robot's task, empty when it has none.
    pub task: String,
    pub s: f64,
    pub alpha: f64,
    /// The safety layer's bound (not filtered), m/s; `None` (empty) with no human.
    pub v_max_mps: Option<f64>,
    pub v_rh_mps: f64,
    pub margin_mps: Option<f64>,
    pub distance_m: Option<f64>,
    pub stop: bool,
}

impl TimelineRow {
    pub const HEADER: [&'static str; 9] =
        ["t_s", "task", "s", "alpha", "v_max_mps", "v_rh_mps", "margin_mps", "distance_m", "stop"];
}

/// One line of `events.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    pub t_s: f64,
    #[serde(flatten)]
    pub kind: EventKind,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    Dispatch {
        task: String,
        actor: Actor,
        level: Option<usize>,
    },
    TaskEnd {
        task: String,
        actor: Actor,
    },
    TaskFailed {
        task: String,
        actor: Actor,
        reason: FailReason,
    },
    Reschedule {
        cause: Vec<Cause>,
        objective: f64,
        makespan_s: f64,
    },
    /// A motion of a robot task towards a pose (planned on the static map).
    Motion {
        task: String,
        pose: String,
        duration_s: f64,
    },
    /// A collision in the horizon was replanned around.
    Replan {
        task: String,
        s_free: f64,
    },
    TmpFail {
        task: String,
        s_free: f64,
        why: Blocked,
    },
    Retry {
        task: String,
        solved: bool,
    },
    /// The robot, with motion left, is held (alpha = 0): by a safety-rated stop (`cause`: the
    /// watchdog, a forbidden zone) or by a speed bound of zero (the human too close).
    Stop {
        cause: Option<StopCause>,
        v_max_mps: f64,
        distance_m: Option<f64>,
    },
    /// It moves again (or its motion ended while held).
    Resume,
    StaleMap {
        age_s: f64,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "why", content = "detail")]
pub enum FailReason {
    /// The events file or the log said so.
    Injected,
    /// Alg. 2 found the pose unreachable on the static map.
    Unreachable { pose: String },
    /// The planner refused the motion (it names why).
    Refused(String),
    /// The logged human reported the task failed.
    Logged,
}

/// One row of `gantt.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GanttLine {
    /// `nominal` or `executed`.
    pub plan: &'static str,
    pub task: String,
    pub actor: Actor,
    pub level: Option<usize>,
    pub start_s: f64,
    pub end_s: f64,
    pub outcome: Option<TaskOutcome>,
}

impl GanttLine {
    pub const HEADER: [&'static str; 7] = ["plan", "task", "actor", "level", "start_s", "end_s", "outcome"];
}

/// Everything a replay produced.
#[derive(Debug, Clone)]
pub struct ReplayOutput {
    pub summary: Summary,
    pub timings: Timings,
    pub timeline: Vec<TimelineRow>,
    pub events: Vec<Event>,
    pub gantt: Vec<GanttLine>,
}
