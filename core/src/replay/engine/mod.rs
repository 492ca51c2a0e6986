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
//! Nothing here reads the wall clock except to fill [`Timings`], which is never fed back:
//! planning budgets are counted in samples, latencies are parameters.

mod summarize;
mod timed;

use std::time::Instant;

use nalgebra::Vector3;

use self::summarize::{Figures, summarize};
use self::timed::{Timed, timed_inputs};
use super::ReplayError;
use super::cell::Cell;
use super::frames::CellFrame;
use super::record::{Recorder, TickRecord};
use super::robot_task::{RobotRun, Stage, Steps, alg2_config};
use super::session::TaskEvent;
use super::summary::{
    Event, EventKind, FailReason, Layers, ProblemFigures, ReplanFigures, ReplayOutput, SessionFigures, TimelineRow,
    Timings, Violations,
};
use super::world::{LoggedSpan, World, WorldInput, logged_finish};
use crate::plan::joint_space::max_abs_diff;
use crate::plan::{Alg2Event, MotionOutcome};
use crate::robot::{DirectedRows, Kinematics, SimConfig, SimulatedArm};
use crate::safety::{Capsule, RobotSide, SafetyMonitor, StopCause, VoxelGrid};
use crate::scale::{Eq17Solver, PathVelocity, Scaler, ScalerConfig};
use crate::schedule::{
    Actor, Assignment, Backend, DispatchInput, Dispatcher, Events, FailurePolicy, Job, Plan, SchedulerKind, execute,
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

/// Replays `world` through the whole stack.
pub fn run(
    world: &mut dyn World,
    inputs: ReplayInputs<'_>,
    config: &ReplayConfig,
    recorder: &mut dyn Recorder,
) -> Result<ReplayOutput, ReplayError> {
    let began = Instant::now();
    let cell = inputs.cell;
    let model = &cell.model;
    cell.check_job(inputs.job, std::path::Path::new("job"))?;
    let frame = CellFrame::new(cell.base_in_cell);
    let side = cell.safety.human_side();
    let mut monitor = SafetyMonitor::new(cell.safety.config())?;
    let planner = cell.planner();
    let alg2 = alg2_config(cell);
    let mut arm = SimulatedArm::new(model, &cell.home, SimConfig::default());
    let mut kin = Kinematics::new(model);
    let mut rows = DirectedRows::new(model);
    let mut capsules: Vec<Capsule> = Vec::new();
    let mut scaler: Option<Scaler> = None;
    let start_ns = world.start_ns();

    let nominal = Plan::solve(inputs.job, config.scheduler, config.backend, None)?;
    let nominal_gantt = execute(inputs.job, &Events::default(), config.scheduler, config.backend, nominal.clone())?;
    let (mut dispatcher, first) = Dispatcher::new(inputs.job, config.scheduler, config.backend, nominal, 0.0);

    let timed = timed_inputs(inputs.events, inputs.logged, start_ns);
    let mut next_timed = 0;

    let mut out = Records::default();
    let mut timings = Timings::default();
    let mut layers = Layers::default();
    let mut watch = Stopwatch { on: config.profile_layers, last: None };
    timings.reschedules_ms.push(dispatcher.plans()[0].solve_ms);

    let mut pending: Vec<(i64, Assignment)> = first.into_iter().map(|a| (0, a)).collect();
    let mut inputs_due: Vec<DispatchInput> = Vec::new();
    let mut robot: Option<RobotRun> = None;
    let mut human: Option<HumanRun> = None;
    let mut planner_maps: std::collections::VecDeque<(i64, VoxelGrid)> = Default::default();
    let mut started_tasks: std::collections::BTreeSet<String> = Default::default();
    // The actor's nominal time when the task was dispatched (a failure may remove it later).
    let mut nominal_at_dispatch: std::collections::BTreeMap<(String, Actor), f64> = Default::default();
    let mut was_held = false;
    let mut was_stale = false;
    let max_ticks = (config.max_duration_s / TICK_S).ceil() as i64;
    let map_latency_ns = nanos(cell.latency.map_s);
    let replan_latency_ns = nanos(cell.latency.replan_s);
    let reschedule_latency_ns = nanos(cell.latency.reschedule_s);
    let mut tick: i64 = 0;
    let mut flushed = 0;
    let mut maps: u64 = 0;
    let mut last_map_ns = start_ns;

    loop {
        let now_ns = tick * TICK_NS;
        let now_s = secs(now_ns);
        let abs_ns = start_ns + now_ns;
        watch.lap(&mut layers.recorder_s);

        // 1. Inputs due.
        // The robot's spheres of this tick, computed once for the world and the maps.
        let mut spheres_fresh = false;
        if world.wants_robot(abs_ns) {
            kin.update(model, arm.q());
            frame.robot_spheres(model, &kin, &mut capsules);
            spheres_fresh = true;
            world.see_robot(abs_ns, &capsules);
        }
        while let Some(input) = world.poll(abs_ns, map_latency_ns) {
            match input {
                WorldInput::Map(map) => {
                    maps += 1;
                    last_map_ns = last_map_ns.max(map.stamp_ns());
                    if !spheres_fresh {
                        kin.update(model, arm.q());
                        frame.robot_spheres(model, &kin, &mut capsules);
                        spheres_fresh = true;
                    }
                    let state = monitor.observe(&map, RobotSide::Geometry(&capsules));
                    if state.distance_m.is_finite() {
                        out.min_distance_m =
                            Some(out.min_distance_m.map_or(state.distance_m, |d: f64| d.min(state.distance_m)));
                    }
                    recorder.map(abs_ns, &map, side);
                    planner_maps.push_back((now_ns.saturating_add(replan_latency_ns), map));
                }
                WorldInput::SensorMap { sensor, map } => recorder.sensor_map(abs_ns, sensor, &map),
                WorldInput::BadMap { stamp_ns, reason } => {
                    maps += 1;
                    monitor.observe_malformed(stamp_ns, reason);
                }
            }
        }
        watch.lap(&mut layers.world_s);

        // 2. The safety state of this tick.
        let state = monitor.state_at(abs_ns);
        let stale = matches!(state.cause, Some(StopCause::StaleMap { .. }));
        if stale && !was_stale {
            out.stale_maps += 1;
            let age_s = match state.cause {
                Some(StopCause::StaleMap { age_ns }) => secs(age_ns),
                _ => 0.0,
            };
            out.event(now_s, EventKind::StaleMap { age_s });
        }
        was_stale = stale;
        watch.lap(&mut layers.safety_s);

        // 3. Alg. 2 on the maps it has now.
        while planner_maps.front().is_some_and(|(due, _)| *due <= now_ns) {
            let Some((_, map)) = planner_maps.pop_front() else { break };
            if let Some(run) = robot.as_mut()
                && let Stage::Moving(alg) = &mut run.stage
            {
                let (s, s_dot) = scaler.as_ref().map_or((0.0, 1.0), |sc| (sc.s(), sc.s_dot()));
                let event = alg.on_map(now_s, s, s_dot, frame.human_obstacles(&map, side, cell.safety.d_adm_m));
                handle_alg2(&event, run.task.clone(), alg.trajectory(), scaler.as_mut(), &mut out, &mut timings, now_s);
            }
        }
        watch.lap(&mut layers.planner_s);

        // 4. The scheduler.
        if let Some(run) = robot.as_ref()
            && let Some(at) = run.fail_at_ns
            && now_ns >= at
            && !matches!(run.stage, Stage::Done | Stage::Failed(_))
        {
            let task = run.task.clone();
            out.event(
                now_s,
                EventKind::TaskFailed { task: task.clone(), actor: Actor::Robot, reason: FailReason::Injected },
            );
            inputs_due.push(DispatchInput::Failed { actor: Actor::Robot, policy: policy_of(inputs.events, &task) });
            robot = None;
        }
        let human_ended = match human.as_ref().map(|h| h.ends_ns) {
            Some(Some(end)) => end <= now_ns,
            Some(None) => world.human_finished(abs_ns),
            None => false,
        };
        if human_ended && let Some(h) = human.take() {
            if h.fails.is_some() {
                world.human_stopped(abs_ns);
            }
            match h.fails {
                Some(policy) => {
                    out.event(
                        now_s,
                        EventKind::TaskFailed { task: h.task, actor: Actor::Human, reason: FailReason::Injected },
                    );
                    inputs_due.push(DispatchInput::Failed { actor: Actor::Human, policy: Some(policy) });
                }
                None => {
                    out.event(now_s, EventKind::TaskEnd { task: h.task, actor: Actor::Human });
                    inputs_due.push(DispatchInput::Ended { actor: Actor::Human });
                }
            }
        }
        while let Some((at, t)) = timed.get(next_timed) {
            if *at > now_ns {
                break;
            }
            match t {
                Timed::Change(c) => inputs_due.push(DispatchInput::Changed(c.clone())),
                Timed::RobotFailed { task } => {
                    if robot.as_ref().is_some_and(|r| &r.task == task) {
                        robot = None;
                        out.event(
                            now_s,
                            EventKind::TaskFailed {
                                task: task.clone(),
                                actor: Actor::Robot,
                                reason: FailReason::Logged,
                            },
                        );
                        inputs_due.push(DispatchInput::Failed {
                            actor: Actor::Robot,
                            policy: policy_of(inputs.events, task),
                        });
                    }
                }
                Timed::HumanFailed { task } => {
                    if human.as_ref().is_some_and(|h| &h.task == task) {
                        human = None;
                        world.human_stopped(abs_ns);
                        out.event(
                            now_s,
                            EventKind::TaskFailed {
                                task: task.clone(),
                                actor: Actor::Human,
                                reason: FailReason::Logged,
                            },
                        );
                        inputs_due.push(DispatchInput::Failed {
                            actor: Actor::Human,
                            policy: policy_of(inputs.events, task),
                        });
                    }
                }
            }
            next_timed += 1;
        }
        if !inputs_due.is_empty() {
            let plans_before = dispatcher.plans().len();
            let assigned = dispatcher.step(now_s, std::mem::take(&mut inputs_due))?;
            let rescheduled = dispatcher.plans().len() > plans_before;
            if rescheduled {
                for r in &dispatcher.plans()[plans_before..] {
                    timings.reschedules_ms.push(r.solve_ms);
                    out.event(
                        now_s,
                        EventKind::Reschedule {
                            cause: r.causes.clone(),
                            objective: r.objective,
                            makespan_s: r.makespan_s,
                        },
                    );
                }
            }
            let due = now_ns.saturating_add(if rescheduled { reschedule_latency_ns } else { 0 });
            pending.extend(assigned.into_iter().map(|a| (due, a)));
        }
        let mut k = 0;
        while k < pending.len() {
            if pending[k].0 > now_ns {
                k += 1;
                continue;
            }
            let (_, a) = pending.remove(k);
            out.event(now_s, EventKind::Dispatch { task: a.task.clone(), actor: a.actor, level: a.level });
            let first_time = started_tasks.insert(a.task.clone());
            let failure = inputs.events.failures.iter().find(|f| f.task == a.task).filter(|_| first_time);
            let job = dispatcher.job();
            let nominal_s =
                job.index_of(&a.task).and_then(|i| job.tasks[i].capability(a.actor)).map_or(0.0, |c| c.time_s);
            nominal_at_dispatch.insert((a.task.clone(), a.actor), nominal_s);
            match a.actor {
                Actor::Robot => {
                    let mut run = RobotRun::new(
                        a.task.clone(),
                        failure.map(|f| now_ns.saturating_add(nanos(f.at_s))),
                        Steps::of(cell, &a.task, nominal_s),
                    );
                    start_step(&mut run, &planner, &alg2, &arm, &mut scaler, cell, now_ns, &mut out, &mut timings);
                    robot = Some(run);
                }
                Actor::Human => {
                    let work_s = human_duration_s(inputs.events, &a.task, nominal_s);
                    let duration_ns = nanos(work_s);
                    let world_times = world.human_assigned(abs_ns, &a.task, work_s);
                    let logged = logged_finish(inputs.logged, &a.task).map(|s| LoggedSpan {
                        started_ns: s.started_ns.map(|t| t - start_ns),
                        finished_ns: s.finished_ns - start_ns,
                    });
                    let ends_ns = match (failure, logged) {
                        (Some(f), _) => Some(now_ns.saturating_add(nanos(f.at_s).min(duration_ns))),
                        _ if world_times => None,
                        (None, Some(span)) if span.finished_ns >= now_ns => Some(span.finished_ns),
                        (None, Some(span)) => {
                            Some(now_ns.saturating_add(span.started_ns.map_or(duration_ns, |s| span.finished_ns - s)))
                        }
                        (None, None) => Some(now_ns.saturating_add(duration_ns)),
                    };
                    human = Some(HumanRun { task: a.task.clone(), ends_ns, fails: failure.map(|f| f.policy.clone()) });
                }
            }
        }
        watch.lap(&mut layers.scheduler_s);

        // 5. Alg. 2's tick, the dwell, the end of the robot's task.
        if let Some(run) = robot.as_mut() {
            let s = scaler.as_ref().map_or(0.0, Scaler::s);
            if let Stage::Moving(alg) = &mut run.stage {
                let event = alg.on_tick(now_s, s);
                handle_alg2(&event, run.task.clone(), alg.trajectory(), scaler.as_mut(), &mut out, &mut timings, now_s);
                if run.motion_outcome() == Some(MotionOutcome::Reached) {
                    run.arrived(now_ns);
                }
            }
            if matches!(run.stage, Stage::Dwelling { until_ns } if until_ns <= now_ns) {
                run.step += 1;
                start_step(run, &planner, &alg2, &arm, &mut scaler, cell, now_ns, &mut out, &mut timings);
            }
            match &run.stage {
                Stage::Done => {
                    out.event(now_s, EventKind::TaskEnd { task: run.task.clone(), actor: Actor::Robot });
                    inputs_due.push(DispatchInput::Ended { actor: Actor::Robot });
                    robot = None;
                }
                Stage::Failed(reason) => {
                    out.replans.fails += u64::from(matches!(reason, FailReason::Unreachable { .. }));
                    out.event(
                        now_s,
                        EventKind::TaskFailed { task: run.task.clone(), actor: Actor::Robot, reason: reason.clone() },
                    );
                    inputs_due.push(DispatchInput::Failed { actor: Actor::Robot, policy: None });
                    robot = None;
                }
                _ => {}
            }
        }
        watch.lap(&mut layers.planner_s);

        // 6. The scaler, 7. the arm.
        let moving = robot.as_ref().is_some_and(|r| matches!(r.stage, Stage::Moving(_)));
        let input = frame.safety_input(&state);
        let q_before: Vec<f64> = arm.q().to_vec();
        let (report, zero) = match (moving, scaler.as_mut()) {
            (true, Some(sc)) => (Some(sc.tick(&input, arm.q(), arm.q_dot())), false),
            _ => (None, true),
        };
        watch.lap(&mut layers.scaler_s);
        if zero {
            arm.step(&vec![0.0; model.dof()]);
        } else if let Some(sc) = scaler.as_ref() {
            arm.step(sc.q_dot_cmd());
        }
        // Where the arm could not follow (a give-up), the path parameter follows the arm.
        let realized_alpha = match (report.as_ref(), scaler.as_mut()) {
            (Some(r), Some(sc)) => {
                let alpha = sc.follow_measured(arm.q_dot(), r.alpha);
                out.path_gap_rad = out.path_gap_rad.max(max_abs_diff(arm.q(), sc.q_c()));
                alpha
            }
            _ => 1.0,
        };
        watch.lap(&mut layers.arm_s);

        // 8. Figures and records.
        let v_rh = if state.n_rh == Vector3::zeros() || arm.q_dot().iter().all(|v| *v == 0.0) {
            0.0
        } else if let (Some(sc), false) = (scaler.as_ref(), zero) {
            sc.speed_towards_human_mps(arm.q_dot())
        } else {
            kin.update(model, &q_before);
            rows.update(model, &kin, &input.n_rh);
            rows.speed_mps(arm.q_dot())
        };
        let has_human = state.v_max_mps.is_finite();
        let margin = has_human.then_some(state.v_max_mps - v_rh);
        if let Some(m) = margin {
            out.min_margin_mps = Some(out.min_margin_mps.map_or(m, |x: f64| x.min(m)));
        }
        let relaxed = report.as_ref().is_some_and(|r| r.accel_relaxed);
        if v_rh > state.v_max_mps + VIOLATION_MPS {
            let v = &mut out.violations;
            v.count += 1;
            v.duration_s += TICK_S;
            v.worst_mps = v.worst_mps.min(state.v_max_mps - v_rh);
            v.outside_give_ups += u64::from(!relaxed);
        }
        let alpha = realized_alpha;
        let motion_left = moving && !report.as_ref().is_some_and(|r| r.done);
        let held = motion_left && alpha <= 0.0;
        if motion_left {
            if held {
                out.stop_s += TICK_S;
            } else if alpha < 1.0 {
                out.slowed_s += TICK_S;
            }
        }
        if held != was_held {
            let kind = if held {
                EventKind::Stop {
                    cause: state.cause.clone(),
                    v_max_mps: state.v_max_mps,
                    distance_m: state.distance_m.is_finite().then_some(state.distance_m),
                }
            } else {
                EventKind::Resume
            };
            out.event(now_s, kind);
            was_held = held;
        }
        let record = TickRecord {
            t_ns: abs_ns,
            q: arm.q(),
            q_dot: arm.q_dot(),
            alpha,
            s: scaler.as_ref().filter(|_| report.is_some()).map_or(0.0, Scaler::s),
            s_dot: report.as_ref().map_or(0.0, |r| r.s_dot),
            v_rh_mps: v_rh,
            v_max_filtered_mps: report.as_ref().map_or(state.v_max_mps, |r| r.v_max_mps),
            state: &state,
        };
        recorder.tick(&record);
        for e in &out.events[flushed..] {
            recorder.event(abs_ns, e);
        }
        flushed = out.events.len();
        if tick % config.timeline_every.max(1) as i64 == 0 {
            out.timeline.push(TimelineRow {
                t_s: now_s,
                task: robot.as_ref().map(|r| r.task.clone()).unwrap_or_default(),
                s: record.s,
                alpha,
                v_max_mps: has_human.then_some(state.v_max_mps),
                v_rh_mps: v_rh,
                margin_mps: margin,
                distance_m: state.distance_m.is_finite().then_some(state.distance_m),
                stop: state.stop,
            });
        }

        tick += 1;
        let finished = dispatcher.is_finished()
            && pending.is_empty()
            && robot.is_none()
            && human.is_none()
            && inputs_due.is_empty();
        let log_over = world.exhausted() && state.stop;
        if finished || log_over || tick >= max_ticks {
            break;
        }
    }
    watch.lap(&mut layers.recorder_s);
    let replayed_s = secs(tick * TICK_NS);
    recorder.finish()?;

    let figures = Figures {
        records: &out,
        nominal_at_dispatch: &nominal_at_dispatch,
        accel_relaxed_ticks: scaler.as_ref().map_or(0, |s| s.stats().accel_relaxed_ticks),
        session: SessionFigures {
            bag: inputs.bag_name.to_owned(),
            start_ns,
            duration_s: secs(last_map_ns - start_ns),
            maps,
            replayed_s,
        },
        problems: world.problems().iter().map(ProblemFigures::from).collect(),
    };
    let (summary, gantt) = summarize(config.scheduler, cell, dispatcher.into_execution(), &nominal_gantt, figures);
    timings.wall_s = began.elapsed().as_secs_f64();
    timings.realtime_factor = if timings.wall_s > 0.0 { replayed_s / timings.wall_s } else { 0.0 };
    timings.layers = layers;
    Ok(ReplayOutput { summary, timings, timeline: out.timeline, events: out.events, gantt })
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

/// The events file's recovery policy for `task`, if it has one.
fn policy_of(events: &Events, task: &str) -> Option<FailurePolicy> {
    events.failures.iter().find(|f| f.task == task).map(|f| f.policy.clone())
}

/// The human's time for a task: the events file's actual duration, else the nominal time.
fn human_duration_s(events: &Events, task: &str, nominal_s: f64) -> f64 {
    let d = &events.durations;
    d.get(&(task.to_owned(), Some(Actor::Human)))
        .or_else(|| d.get(&(task.to_owned(), None)))
        .copied()
        .unwrap_or(nominal_s)
}

/// Starts the current step of `run` (a motion, or a dwell), and the following ones while they
/// take no time; a motion's path goes to the scaler.
#[allow(clippy::too_many_arguments)]
fn start_step(
    run: &mut RobotRun,
    planner: &crate::plan::Planner,
    alg2: &crate::plan::Alg2Config,
    arm: &SimulatedArm,
    scaler: &mut Option<Scaler>,
    cell: &Cell,
    now_ns: i64,
    out: &mut Records,
    timings: &mut Timings,
) {
    loop {
        if let Some(m) = run.begin_step(planner, alg2, arm.q(), now_ns) {
            timings.plans_us.push(m.planning_us);
            out.event(
                secs(now_ns),
                EventKind::Motion { task: run.task.clone(), pose: m.pose, duration_s: m.duration_s },
            );
        }
        match &run.stage {
            Stage::Moving(alg) => {
                if let Some(t) = alg.trajectory() {
                    let path = PathVelocity::new(t.clone());
                    match scaler {
                        Some(sc) => sc.start_path(path),
                        None => {
                            *scaler = Some(Scaler::new(&cell.model, path, ScalerConfig::default(), Eq17Solver::Fast))
                        }
                    }
                }
                return;
            }
            Stage::Dwelling { until_ns } if *until_ns <= now_ns => run.step += 1,
            _ => return,
        }
    }
}

/// Records what Alg. 2 did and hands a changed trajectory to the scaler.
fn handle_alg2(
    event: &Alg2Event,
    task: String,
    trajectory: Option<&crate::scale::JointTrajectory>,
    scaler: Option<&mut Scaler>,
    out: &mut Records,
    timings: &mut Timings,
    now_s: f64,
) {
    let changed = match event {
        Alg2Event::Replanned { s_free, late_brake, planning_us } => {
            out.replans.count += 1;
            out.replans.solved += 1;
            out.replans.late_brakes += u64::from(*late_brake);
            timings.replans_us.push(*planning_us);
            out.event(now_s, EventKind::Replan { task, s_free: *s_free });
            true
        }
        Alg2Event::TmpFail { s_free, late_brake, planning_us, why } => {
            out.replans.count += 1;
            out.replans.tmp_fails += 1;
            out.replans.late_brakes += u64::from(*late_brake);
            timings.replans_us.push(*planning_us);
            out.event(now_s, EventKind::TmpFail { task, s_free: *s_free, why: why.clone() });
            true
        }
        Alg2Event::Retried { solved, planning_us } => {
            out.replans.retries += 1;
            out.replans.retries_solved += u64::from(*solved);
            timings.replans_us.push(*planning_us);
            out.event(now_s, EventKind::Retry { task, solved: *solved });
            *solved
        }
        Alg2Event::Clear | Alg2Event::Finished => false,
    };
    if changed && let (Some(sc), Some(t)) = (scaler, trajectory) {
        sc.replace_path(PathVelocity::new(t.clone()));
    }
}
