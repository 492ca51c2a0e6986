//! The closed loop (`docs/architecture.md`): one clock at the robot rate, in integer nanoseconds, drives
//! the whole stack through a session, in one fixed order per tick:
//!
//! 1. inputs due: maps (their stamp plus the modelled delivery latency) reach the safety
//!    monitor, which measures from the simulated robot's geometry at its current configuration;
//! 2. the safety state of the tick (the watchdog stops the robot on a stale or missing map);
//! 3. Alg. 2 on a new map (the planner sees it `latency.replan_s` after the safety layer);
//! 4. the scheduler (Alg. 1 or the baseline's sequences): task ends, failures and job changes
//!    of the previous tick, new assignments (`latency.reschedule_s` after a reschedule);
//! 5. Alg. 2's tick: a motion's end, the retry after `T`;
//! 6. the scaler (Alg. 3) and 7. the simulated arm;
//! 8. the recorder and the figures.
//!
//! [`Engine`] is the loop as a value, one method per stage, stepped one tick at a time by its
//! caller ([`run`] steps it to the end). Nothing here reads the wall clock except to fill
//! [`Timings`], which is never fed back: planning budgets are counted in samples, latencies
//! are parameters.

mod dispatch;
mod execution;
mod figures;
mod summarize;
mod timed;

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::time::Instant;

use self::summarize::{Figures, summarize};
use self::timed::{Timed, timed_inputs};
use super::ReplayError;
use super::cell::Cell;
use super::frames::CellFrame;
use super::record::Recorder;
use super::robot_task::{RobotRun, Stage, alg2_config};
use super::session::TaskEvent;
use super::summary::{
    Event, EventKind, Layers, ProblemFigures, ReplanFigures, ReplayOutput, SessionFigures, TimelineRow, Timings,
    Violations,
};
use super::world::{World, WorldInput};
use crate::plan::joint_space::max_abs_diff;
use crate::plan::{Alg2Config, Planner};
use crate::robot::{DirectedRows, Kinematics, SimConfig, SimulatedArm};
use crate::safety::{Capsule, HumanSide, RobotSide, SafetyMonitor, SafetyState, StopCause, VoxelGrid};
use crate::scale::{Scaler, TickReport};
use crate::schedule::{
    Actor, Assignment, Backend, DispatchInput, Dispatcher, Events, Execution, FailurePolicy, Job, Plan, SchedulerKind,
    execute,
};

/// The robot rate: 500 Hz.
pub const TICK_NS: i64 = 2_000_000;
const TICK_S: f64 = TICK_NS as f64 * 1e-9;
/// A violation: the speed towards the human above `v_max` by more than this, m/s.
const VIOLATION_MPS: f64 = 1e-6;

/// How to run a replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayConfig {
    pub scheduler: SchedulerKind,
    pub backend: Backend,
    /// One timeline row every this many ticks (1: every tick).
    pub timeline_every: usize,
    /// Stop after this much simulated time, s (a job that cannot finish): the ticks before it
    /// run, so 600 s are 300000 ticks, the last at 599.998 s.
    pub max_duration_s: f64,
    /// Measure the wall time of each layer (two clock reads per layer and tick).
    pub profile_layers: bool,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            scheduler: SchedulerKind::Levels,
            backend: Backend::Microlp,
            timeline_every: 1,
            max_duration_s: 24.0 * 3600.0,
            profile_layers: true,
        }
    }
}

/// What a replay runs on besides the world.
#[derive(Debug, Clone, Copy)]
pub struct ReplayInputs<'a> {
    pub cell: &'a Cell,
    pub job: &'a Job,
    /// Injected failures, actual human durations and job changes (the format of
    /// `hrc schedule --events`).
    pub events: &'a Events,
    /// The log's task events, in time order.
    pub logged: &'a [(i64, TaskEvent)],
    /// The log's name, for the summary.
    pub bag_name: &'a str,
}

/// The human's task in execution.
#[derive(Debug, Clone)]
struct HumanRun {
    task: String,
    /// When the task ends, ns from the start; `None` when the world says (a simulated human).
    ends_ns: Option<i64>,
    fails: Option<FailurePolicy>,
}

fn secs(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

/// Saturates at the ends of the clock (and NaN is 0); times are added to the clock with
/// `saturating_add`, so a time too large for it is its end, never a wrap into the past.
fn nanos(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// A clock for the layers' wall time that reads nothing when profiling is off.
struct Stopwatch {
    on: bool,
    last: Option<Instant>,
}

impl Stopwatch {
    fn lap(&mut self, slot: &mut f64) {
        if self.on {
            let now = Instant::now();
            if let Some(l) = self.last {
                *slot += (now - l).as_secs_f64();
            }
            self.last = Some(now);
        }
    }
}

/// The time of one tick, on the engine's clock (from the session's start) and the world's.
#[derive(Debug, Clone, Copy)]
struct Now {
    ns: i64,
    s: f64,
    /// `ns` on the world's clock: the session's start plus `ns`.
    abs_ns: i64,
}

/// The modelled delivery latencies of the cell (`[latency]`), ns.
#[derive(Debug, Clone, Copy)]
struct Latencies {
    map_ns: i64,
    replan_ns: i64,
    reschedule_ns: i64,
}

/// What the scaler and the arm did in one tick (stages 6 and 7), for the figures.
struct ArmStep {
    /// A robot task was moving along a path this tick.
    moving: bool,
    /// The scaler's tick, when it ran.
    report: Option<TickReport>,
    /// The path speed fraction the arm realized (1 when the scaler did not run).
    alpha: f64,
}

/// Whether the loop goes on after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tick {
    Continue,
    /// The job is done, the log is over with the robot stopped, or the time limit is reached:
    /// call [`Engine::finish`].
    Done,
}

/// Replays `world` through the whole stack: [`Engine`] from the first tick to the last.
pub fn run(
    world: &mut dyn World,
    inputs: ReplayInputs<'_>,
    config: &ReplayConfig,
    recorder: &mut dyn Recorder,
) -> Result<ReplayOutput, ReplayError> {
    let mut engine = Engine::new(&*world, inputs, config)?;
    while engine.tick(world, recorder)? == Tick::Continue {}
    engine.finish(&*world, recorder)
}

/// The closed loop as a value, driven one tick at a time by its caller, who owns the world
/// and the recorder: [`Engine::new`], then [`Engine::tick`] until it says
/// [`Tick::Done`], then [`Engine::finish`]. Each tick runs the stages in the order of the
/// module's documentation, one method each.
///
/// A session's log replayed tick by tick, looked at once per simulated second:
///
/// ```
/// use hrc_core::replay::{AfterLog, Engine, LoadedSession, NullRecorder, ReplayConfig, SessionFiles, Tick};
///
/// let demo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions/demo");
/// let session = LoadedSession::load(SessionFiles::resolve(&demo, None, None, None)?, &[])?;
/// let (output, _) = session.with_world(AfterLog::Stop, |world, inputs| {
///     let mut engine = Engine::new(&*world, inputs, &ReplayConfig::default())?;
///     let mut seconds = 0;
///     while engine.tick(world, &mut NullRecorder)? == Tick::Continue {
///         if engine.now_ns() % 1_000_000_000 == 0 {
///             seconds += 1; // a viewer would draw the cell here
///         }
///     }
///     assert!(seconds > 10);
///     engine.finish(&*world, &mut NullRecorder)
/// })?;
/// assert!(output?.summary.makespan_s.is_some());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Engine<'a> {
    inputs: ReplayInputs<'a>,
    config: ReplayConfig,
    began: Instant,
    start_ns: i64,
    latency: Latencies,
    max_ticks: i64,
    tick: i64,

    // The safety layer.
    frame: CellFrame,
    side: HumanSide,
    monitor: SafetyMonitor,
    /// The robot's geometry at its current configuration, for the world and the monitor.
    kin: Kinematics,
    capsules: Vec<Capsule>,
    maps: u64,
    last_map_ns: i64,
    was_stale: bool,

    // The scheduling layer.
    dispatcher: Dispatcher,
    nominal_gantt: Execution,
    timed: Vec<(i64, Timed)>,
    next_timed: usize,
    inputs_due: Vec<DispatchInput>,
    /// Assignments and when they take effect (after `latency.reschedule_s`).
    pending: Vec<(i64, Assignment)>,
    started_tasks: BTreeSet<String>,
    /// The actor's nominal time when the task was dispatched (a failure may remove it later).
    nominal_at_dispatch: BTreeMap<(String, Actor), f64>,
    human: Option<HumanRun>,

    // The execution layer.
    planner: Planner,
    alg2: Alg2Config,
    /// Maps and when the planner sees them (after `latency.replan_s`).
    planner_maps: VecDeque<(i64, VoxelGrid)>,
    robot: Option<RobotRun>,
    scaler: Option<Scaler>,
    arm: SimulatedArm,
    rows: DirectedRows,
    /// The arm's configuration before this tick's step, and a zero command: kept so that a
    /// tick allocates nothing.
    q_before: Vec<f64>,
    zero_cmd: Vec<f64>,

    // Figures and records.
    out: Records,
    was_held: bool,
    flushed: usize,
    timings: Timings,
    layers: Layers,
    watch: Stopwatch,
}

impl std::fmt::Debug for Engine<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("now_ns", &self.now_ns())
            .field("scheduler", &self.config.scheduler)
            .field("robot_task", &self.robot.as_ref().map(|r| &r.task))
            .field("human_task", &self.human.as_ref().map(|h| &h.task))
            .finish_non_exhaustive()
    }
}

impl<'a> Engine<'a> {
    /// Checks the cell against the job, solves the nominal plan and sets every layer at its
    /// start: the arm at the cell's home, no map seen, the first assignments pending.
    pub fn new(world: &dyn World, inputs: ReplayInputs<'a>, config: &ReplayConfig) -> Result<Self, ReplayError> {
        let began = Instant::now();
        let cell = inputs.cell;
        let model = &cell.model;
        cell.check_job(inputs.job, std::path::Path::new("job"))?;
        let start_ns = world.start_ns();
        let nominal = Plan::solve(inputs.job, config.scheduler, config.backend, None)?;
        let nominal_gantt = execute(inputs.job, &Events::default(), config.scheduler, config.backend, nominal.clone())?;
        let (dispatcher, first) = Dispatcher::new(inputs.job, config.scheduler, config.backend, nominal, 0.0);
        let mut timings = Timings::default();
        timings.reschedules_ms.push(dispatcher.plans()[0].solve_ms);
        Ok(Engine {
            inputs,
            config: config.clone(),
            began,
            start_ns,
            latency: Latencies {
                map_ns: nanos(cell.latency.map_s),
                replan_ns: nanos(cell.latency.replan_s),
                reschedule_ns: nanos(cell.latency.reschedule_s),
            },
            max_ticks: (config.max_duration_s / TICK_S).ceil() as i64,
            tick: 0,
            frame: CellFrame::new(cell.base_in_cell),
            side: cell.safety.human_side(),
            monitor: SafetyMonitor::new(cell.safety.config())?,
            kin: Kinematics::new(model),
            capsules: Vec::new(),
            maps: 0,
            last_map_ns: start_ns,
            was_stale: false,
            dispatcher,
            nominal_gantt,
            timed: timed_inputs(inputs.events, inputs.logged, start_ns),
            next_timed: 0,
            inputs_due: Vec::new(),
            pending: first.into_iter().map(|a| (0, a)).collect(),
            started_tasks: BTreeSet::new(),
            nominal_at_dispatch: BTreeMap::new(),
            human: None,
            planner: cell.planner(),
            alg2: alg2_config(cell),
            planner_maps: VecDeque::new(),
            robot: None,
            scaler: None,
            arm: SimulatedArm::new(model, &cell.home, SimConfig::default()),
            rows: DirectedRows::new(model),
            q_before: Vec::with_capacity(model.dof()),
            zero_cmd: vec![0.0; model.dof()],
            out: Records::default(),
            was_held: false,
            flushed: 0,
            timings,
            layers: Layers::default(),
            watch: Stopwatch { on: config.profile_layers, last: None },
        })
    }

    /// Runs one tick, every stage in order, and says whether the loop goes on.
    pub fn tick(&mut self, world: &mut dyn World, recorder: &mut dyn Recorder) -> Result<Tick, ReplayError> {
        let ns = self.now_ns();
        let now = Now { ns, s: secs(ns), abs_ns: self.start_ns + ns };
        self.watch.lap(&mut self.layers.recorder_s);
        self.world_inputs(world, recorder, now);
        self.watch.lap(&mut self.layers.world_s);
        let state = self.safety_state(now);
        self.watch.lap(&mut self.layers.safety_s);
        self.planner_maps(now);
        self.watch.lap(&mut self.layers.planner_s);
        self.dispatch(world, now)?;
        self.watch.lap(&mut self.layers.scheduler_s);
        self.robot_step(now);
        self.watch.lap(&mut self.layers.planner_s);
        let step = self.scale_and_arm(&state);
        self.figures_and_record(recorder, now, &state, &step);

        self.tick += 1;
        let finished = self.dispatcher.is_finished()
            && self.pending.is_empty()
            && self.robot.is_none()
            && self.human.is_none()
            && self.inputs_due.is_empty();
        let log_over = world.exhausted() && state.stop;
        Ok(if finished || log_over || self.tick >= self.max_ticks { Tick::Done } else { Tick::Continue })
    }

    /// The engine's clock: the time of the next tick, ns from the session's start.
    pub fn now_ns(&self) -> i64 {
        self.tick * TICK_NS
    }

    /// Closes the recorder and computes the figures of the run.
    pub fn finish(mut self, world: &dyn World, recorder: &mut dyn Recorder) -> Result<ReplayOutput, ReplayError> {
        self.watch.lap(&mut self.layers.recorder_s);
        let replayed_s = secs(self.tick * TICK_NS);
        recorder.finish()?;
        let figures = Figures {
            records: &self.out,
            nominal_at_dispatch: &self.nominal_at_dispatch,
            accel_relaxed_ticks: self.scaler.as_ref().map_or(0, |s| s.stats().accel_relaxed_ticks),
            session: SessionFigures {
                bag: self.inputs.bag_name.to_owned(),
                start_ns: self.start_ns,
                duration_s: secs(self.last_map_ns - self.start_ns),
                maps: self.maps,
                replayed_s,
            },
            problems: world.problems().iter().map(ProblemFigures::from).collect(),
        };
        let (summary, gantt) = summarize(
            self.config.scheduler,
            self.inputs.cell,
            self.dispatcher.into_execution(),
            &self.nominal_gantt,
            figures,
        );
        let mut timings = self.timings;
        timings.wall_s = self.began.elapsed().as_secs_f64();
        timings.realtime_factor = if timings.wall_s > 0.0 { replayed_s / timings.wall_s } else { 0.0 };
        timings.layers = self.layers;
        Ok(ReplayOutput { summary, timings, timeline: self.out.timeline, events: self.out.events, gantt })
    }

    /// Stage 1: the robot's spheres for the world when it asks, and every input due: maps
    /// reach the monitor (measured from the robot's geometry now) and queue for the planner.
    fn world_inputs(&mut self, world: &mut dyn World, recorder: &mut dyn Recorder, now: Now) {
        // The robot's spheres of this tick, computed once for the world and the maps.
        let mut spheres_fresh = false;
        if world.wants_robot(now.abs_ns) {
            self.update_spheres();
            spheres_fresh = true;
            world.see_robot(now.abs_ns, &self.capsules);
        }
        while let Some(input) = world.poll(now.abs_ns, self.latency.map_ns) {
            match input {
                WorldInput::Map(map) => {
                    self.maps += 1;
                    self.last_map_ns = self.last_map_ns.max(map.stamp_ns());
                    if !spheres_fresh {
                        self.update_spheres();
                        spheres_fresh = true;
                    }
                    let state = self.monitor.observe(&map, RobotSide::Geometry(&self.capsules));
                    if state.distance_m.is_finite() {
                        let d = state.distance_m;
                        self.out.min_distance_m = Some(self.out.min_distance_m.map_or(d, |m: f64| m.min(d)));
                    }
                    recorder.map(now.abs_ns, &map, self.side);
                    self.planner_maps.push_back((now.ns.saturating_add(self.latency.replan_ns), map));
                }
                WorldInput::SensorMap { sensor, map } => recorder.sensor_map(now.abs_ns, sensor, &map),
                WorldInput::BadMap { stamp_ns, reason } => {
                    self.maps += 1;
                    self.monitor.observe_malformed(stamp_ns, reason);
                }
            }
        }
    }

    fn update_spheres(&mut self) {
        let model = &self.inputs.cell.model;
        self.kin.update(model, self.arm.q());
        self.frame.robot_spheres(model, &self.kin, &mut self.capsules);
    }

    /// Stage 2: the safety state of this tick; the watchdog's stop on a stale map is an event.
    fn safety_state(&mut self, now: Now) -> SafetyState {
        let state = self.monitor.state_at(now.abs_ns);
        let stale = matches!(state.cause, Some(StopCause::StaleMap { .. }));
        if stale && !self.was_stale {
            self.out.stale_maps += 1;
            let age_s = match state.cause {
                Some(StopCause::StaleMap { age_ns }) => secs(age_ns),
                _ => 0.0,
            };
            self.out.event(now.s, EventKind::StaleMap { age_s });
        }
        self.was_stale = stale;
        state
    }

    /// Stages 6 and 7: the scaler (Alg. 3) under this tick's bound while a motion runs, then
    /// the arm; where the arm could not follow (a give-up), the path parameter follows the arm.
    fn scale_and_arm(&mut self, state: &SafetyState) -> ArmStep {
        let moving = self.robot.as_ref().is_some_and(|r| matches!(r.stage, Stage::Moving(_)));
        let input = self.frame.safety_input(state);
        self.q_before.clear();
        self.q_before.extend_from_slice(self.arm.q());
        let report = match (moving, self.scaler.as_mut()) {
            (true, Some(sc)) => Some(sc.tick(&input, self.arm.q(), self.arm.q_dot())),
            _ => None,
        };
        self.watch.lap(&mut self.layers.scaler_s);
        match (report.is_some(), self.scaler.as_ref()) {
            (true, Some(sc)) => self.arm.step(sc.q_dot_cmd()),
            _ => self.arm.step(&self.zero_cmd),
        }
        let alpha = match (report.as_ref(), self.scaler.as_mut()) {
            (Some(r), Some(sc)) => {
                let alpha = sc.follow_measured(self.arm.q_dot(), r.alpha);
                self.out.path_gap_rad = self.out.path_gap_rad.max(max_abs_diff(self.arm.q(), sc.q_c()));
                alpha
            }
            _ => 1.0,
        };
        self.watch.lap(&mut self.layers.arm_s);
        ArmStep { moving, report, alpha }
    }
}

/// Figures gathered along the run.
#[derive(Debug, Default)]
pub(super) struct Records {
    pub min_distance_m: Option<f64>,
    pub min_margin_mps: Option<f64>,
    pub violations: Violations,
    pub stop_s: f64,
    pub slowed_s: f64,
    pub stale_maps: u64,
    /// See [`SafetyFigures::path_gap_rad`].
    pub path_gap_rad: f64,
    pub replans: ReplanFigures,
    timeline: Vec<TimelineRow>,
    events: Vec<Event>,
}

impl Records {
    fn event(&mut self, t_s: f64, kind: EventKind) {
        self.events.push(Event { t_s, kind });
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::replay::record::NullRecorder;
    use crate::replay::world::{AfterLog, LoggedWorld};
    use crate::replay::{LoadedSession, SessionFiles};

    fn demo() -> LoadedSession {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions/demo");
        LoadedSession::load(SessionFiles::resolve(&dir, None, None, None).unwrap(), &[]).unwrap()
    }

    /// The demo's world and inputs, handed to `f`.
    fn with_demo<T>(f: impl FnOnce(&mut LoggedWorld<'_>, ReplayInputs<'_>) -> T) -> T {
        demo().with_world(AfterLog::Stop, f).unwrap().0
    }

    /// A caller that steps the engine itself, and looks at it between ticks, gets the run of
    /// `run`: the same summary, timeline and events.
    #[test]
    fn stepped_from_outside_it_is_the_same_run() {
        let config = ReplayConfig { timeline_every: 50, profile_layers: false, ..ReplayConfig::default() };
        let whole = with_demo(|world, inputs| run(world, inputs, &config, &mut NullRecorder).unwrap());
        let stepped = with_demo(|world, inputs| {
            let mut engine = Engine::new(&*world, inputs, &config).unwrap();
            let mut ticks = 0_i64;
            while engine.tick(world, &mut NullRecorder).unwrap() == Tick::Continue {
                ticks += 1;
                assert_eq!(engine.now_ns(), ticks * TICK_NS);
            }
            engine.finish(&*world, &mut NullRecorder).unwrap()
        });
        assert_eq!(serde_json::to_value(&whole.summary).unwrap(), serde_json::to_value(&stepped.summary).unwrap());
        assert_eq!(whole.timeline, stepped.timeline);
        assert_eq!(whole.events, stepped.events);
        assert!(whole.summary.makespan_s.is_some_and(|m| m > 0.0) && whole.events.len() > 10);
    }

    /// The safety stage alone: a second without a new map is one stale-map event (the
    /// watchdog's stop), not one per tick.
    #[test]
    fn the_safety_stage_reports_a_stale_map_once() {
        with_demo(|world, inputs| {
            let mut engine = Engine::new(&*world, inputs, &ReplayConfig::default()).unwrap();
            while engine.maps == 0 {
                engine.tick(world, &mut NullRecorder).unwrap();
            }
            let stale = |e: &Event| matches!(e.kind, EventKind::StaleMap { .. });
            assert_eq!(engine.out.events.iter().filter(|e| stale(e)).count(), 0);
            for late_ns in [1_000_000_000, 1_002_000_000] {
                let ns = engine.now_ns() + late_ns;
                let state = engine.safety_state(Now { ns, s: secs(ns), abs_ns: engine.start_ns + ns });
                assert!(state.stop && matches!(state.cause, Some(StopCause::StaleMap { .. })), "{state:?}");
            }
            assert_eq!(engine.out.events.iter().filter(|e| stale(e)).count(), 1);
            assert_eq!(engine.out.stale_maps, 1);
        });
    }

    /// The dispatch stage alone: at the first tick it starts the nominal plan's first
    /// assignments, one per actor, each a dispatch event.
    #[test]
    fn the_dispatch_stage_starts_the_first_assignments_at_once() {
        with_demo(|world, inputs| {
            let mut engine = Engine::new(&*world, inputs, &ReplayConfig::default()).unwrap();
            assert!(!engine.pending.is_empty());
            engine.dispatch(world, Now { ns: 0, s: 0.0, abs_ns: engine.start_ns }).unwrap();
            assert!(engine.pending.is_empty());
            let dispatched: Vec<Actor> = engine
                .out
                .events
                .iter()
                .filter_map(|e| match &e.kind {
                    EventKind::Dispatch { actor, .. } => Some(*actor),
                    _ => None,
                })
                .collect();
            assert_eq!(dispatched.len(), usize::from(engine.robot.is_some()) + usize::from(engine.human.is_some()));
            assert!(engine.robot.is_some(), "the demo's robot starts with r1");
        });
    }
}
