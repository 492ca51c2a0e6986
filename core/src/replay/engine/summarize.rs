//! The figures of a finished replay: `summary.json` and the Gantt chart.

use std::collections::BTreeMap;

use super::Records;
use crate::replay::cell::Cell;
use crate::replay::summary::{
    Busy, GanttLine, ProblemFigures, RescheduleFigures, SCHEMA, SafetyFigures, SessionFigures, Summary, TaskFigures,
};
use crate::schedule::{Actor, Execution, GanttRow, SchedulerKind};

/// What the loop measured besides the execution.
pub(super) struct Figures<'a> {
    pub records: &'a Records,
    /// The actor's nominal time when the task was dispatched (a failure may remove it later).
    pub nominal_at_dispatch: &'a BTreeMap<(String, Actor), f64>,
    pub accel_relaxed_ticks: u64,
    pub session: SessionFigures,
    pub problems: Vec<ProblemFigures>,
}

fn line(plan: &'static str, g: &GanttRow, executed: bool) -> GanttLine {
    GanttLine {
        plan,
        task: g.task.clone(),
        actor: g.actor,
        level: g.level,
        start_s: g.start_s,
        end_s: g.end_s,
        outcome: executed.then_some(g.outcome),
    }
}

/// The summary of `execution` (what the dispatcher did) and the Gantt chart, nominal (the plan
/// executed at the nominal times, without events) then executed.
pub(super) fn summarize(
    scheduler: SchedulerKind,
    cell: &Cell,
    execution: Execution,
    nominal: &Execution,
    f: Figures<'_>,
) -> (Summary, Vec<GanttLine>) {
    let out = f.records;
    let plans = &execution.plans;
    let makespan_s = execution.unfinished.is_empty().then_some(execution.executed_makespan_s);
    let tasks = execution
        .gantt
        .iter()
        .map(|g| TaskFigures {
            id: g.task.clone(),
            actor: g.actor,
            start_s: g.start_s,
            end_s: g.end_s,
            nominal_s: f.nominal_at_dispatch.get(&(g.task.clone(), g.actor)).copied(),
            outcome: g.outcome,
        })
        .collect();
    // Idle time over the makespan, or over the whole replay when the job did not finish.
    let span_s = makespan_s.unwrap_or(f.session.replayed_s);
    let busy = |a: Actor| {
        let b: f64 = execution.gantt.iter().filter(|g| g.actor == a).map(|g| g.end_s - g.start_s).sum();
        Busy { busy_s: b, idle_s: (span_s - b).max(0.0) }
    };
    let mut gantt: Vec<GanttLine> = nominal.gantt.iter().map(|g| line("nominal", g, false)).collect();
    gantt.extend(execution.gantt.iter().map(|g| line("executed", g, true)));
    let summary = Summary {
        schema: SCHEMA.to_owned(),
        scheduler,
        cell: cell.name.clone(),
        session: f.session,
        makespan_s,
        nominal_makespan_s: plans[0].makespan_s,
        nominal_objective: plans[0].objective,
        unfinished: execution.unfinished.clone(),
        tasks,
        reschedules: plans[1..]
            .iter()
            .map(|r| RescheduleFigures {
                at_s: r.at_s,
                cause: r.causes.clone(),
                objective: r.objective,
                makespan_s: r.makespan_s,
            })
            .collect(),
        replans: out.replans,
        safety: SafetyFigures {
            min_distance_m: out.min_distance_m,
            min_margin_mps: out.min_margin_mps,
            violations: out.violations,
            stop_s: out.stop_s,
            slowed_s: out.slowed_s,
            accel_relaxed_ticks: f.accel_relaxed_ticks,
            stale_maps: out.stale_maps,
            path_gap_rad: out.path_gap_rad,
        },
        robot: busy(Actor::Robot),
        human: busy(Actor::Human),
        problems: f.problems,
        robot_cover: cell.model.approximations.clone(),
    };
    (summary, gantt)
}
