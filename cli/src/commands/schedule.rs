//! `hrc schedule`: assign a job's tasks to the human and the robot (Eq. 16 or the baseline),
//! and optionally execute it under events (Alg. 1).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use hrc_core::schedule::{Actor, Backend, Events, Execution, Job, Plan, SchedulerKind, execute};
use hrc_reports::{Table, write_atomically};
use serde_json::json;

use super::print_json;
use crate::exit::{Outcome, UsageError};

/// Schedule a collaborative job between the human and the robot.
///
/// `levels` (default) solves the level-based assignment of Eq. 16 and dispatches it with the
/// dynamic scheduler of Alg. 1; `baseline` solves the disjunctive start-time MILP after
/// Lippi & Marino and starts each actor's next task as soon as its predecessors are done.
/// With --events the job is executed: failures (with their recovery policy), tasks added and
/// times changed trigger a reschedule of what is left.
///
/// Examples:
///
///   hrc schedule datasets/jobs/mockup.toml
///
///   hrc schedule datasets/jobs/mockup.toml --events datasets/jobs/mockup-t3-fails.toml --json
///
///   hrc schedule datasets/jobs/mockup.toml --scheduler baseline --gantt gantt.csv
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The job (TOML: [[task]] with id, human/robot = { time_s, cost }, after).
    job: PathBuf,
    #[arg(long, value_enum, default_value_t = Scheduler::Levels)]
    scheduler: Scheduler,
    /// MILP backend; microlp is always built in, highs and cbc with the cargo features of
    /// the same names.
    #[arg(long, default_value = "microlp", value_parser = ["microlp", "highs", "cbc"])]
    solver: String,
    /// Events to execute the job under (TOML: [[failure]], [[duration]], [[add]], [[time_update]]).
    #[arg(long, value_name = "EVENTS.toml")]
    events: Option<PathBuf>,
    /// Write the executed schedule (the nominal one without --events) as CSV:
    /// task,actor,level,start_s,end_s. A failed attempt is a row of its own.
    #[arg(long, value_name = "OUT.csv")]
    gantt: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Scheduler {
    Levels,
    Baseline,
}

/// Parses `--solver` against the backends built in: one that is not is a usage error.
pub fn backend(name: &str) -> anyhow::Result<Backend> {
    let b = Backend::from_name(name).ok_or_else(|| UsageError(format!("--solver: unknown solver {name:?}")))?;
    if !Backend::available().contains(&b) {
        let have: Vec<&str> = Backend::available().iter().map(|b| b.name()).collect();
        return Err(UsageError(format!(
            "--solver {name}: not built in (this build has {}); rebuild with --features {name}",
            have.join(", ")
        ))
        .into());
    }
    Ok(b)
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let backend = backend(&args.solver)?;
    let kind = match args.scheduler {
        Scheduler::Levels => SchedulerKind::Levels,
        Scheduler::Baseline => SchedulerKind::Baseline,
    };
    let job = Job::load(&args.job)?;
    let events = match &args.events {
        Some(p) => Some(Events::load(p, &job)?),
        None => None,
    };
    let plan = Plan::solve(&job, kind, backend, None)?;
    let execution = if events.is_some() || args.gantt.is_some() {
        Some(execute(&job, events.as_ref().unwrap_or(&Events::default()), kind, backend, plan.clone())?)
    } else {
        None
    };
    if let (Some(path), Some(ex)) = (&args.gantt, &execution) {
        let table = gantt(ex);
        write_atomically(path, |w| table.write_csv(w)).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("hrc: wrote {} ({} rows)", path.display(), table.rows().len());
    }
    let id = |i: usize| job.tasks[i].id.clone();
    let (objective, makespan_s, solve_ms) = plan.figures();
    let with_events = events.is_some().then_some(execution.as_ref()).flatten();
    if args.json {
        let mut v = json!({
            "job": job.name,
            "scheduler": kind.name(),
            "solver": backend.name(),
            "objective": objective,
            "makespan_s": makespan_s,
            "solve_ms": solve_ms,
        });
        match &plan {
            Plan::Levels(p) => {
                v["levels"] = p.levels.iter().map(|(h, r)| json!({ "human": h.iter().map(|&i| id(i)).collect::<Vec<_>>(), "robot": r.iter().map(|&i| id(i)).collect::<Vec<_>>() })).collect();
            }
            Plan::Sequence(p) => {
                let seq = |a: Actor| {
                    p.sequence(a)
                        .iter()
                        .map(|s| json!({ "id": id(s.task), "start_s": s.start_s, "end_s": s.end_s }))
                        .collect::<Vec<_>>()
                };
                v["sequence"] = json!({ "human": seq(Actor::Human), "robot": seq(Actor::Robot) });
            }
        }
        if let Some(ex) = with_events {
            v["executed_makespan_s"] = json!(ex.executed_makespan_s);
            v["reschedules"] = ex.plans[1..]
                .iter()
                .map(|r| json!({ "at_s": r.at_s, "solve_ms": r.solve_ms, "objective": r.objective, "makespan_s": r.makespan_s, "cause": r.cause_text() }))
                .collect();
            v["unfinished"] = json!(ex.unfinished);
        }
        print_json(&v)?;
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{} with {} ({}): objective {objective:.4}, nominal makespan {makespan_s} s, solved in {solve_ms:.1} ms",
            job.name,
            kind.name(),
            backend.name()
        )?;
        match &plan {
            Plan::Levels(p) => {
                for (l, (h, r)) in p.levels.iter().enumerate() {
                    let list = |v: &[usize]| {
                        if v.is_empty() {
                            "-".to_owned()
                        } else {
                            v.iter().map(|&i| id(i)).collect::<Vec<_>>().join(" ")
                        }
                    };
                    writeln!(out, "  level {:>2}: human [{}]  robot [{}]", l + 1, list(h), list(r))?;
                }
            }
            Plan::Sequence(p) => {
                for a in Actor::BOTH {
                    let s: Vec<String> =
                        p.sequence(a).iter().map(|s| format!("{}@{}", id(s.task), s.start_s)).collect();
                    writeln!(out, "  {:<5}: {}", a.name(), s.join(" "))?;
                }
            }
        }
        if let Some(ex) = with_events {
            for r in &ex.plans[1..] {
                writeln!(
                    out,
                    "  reschedule at {} s ({}): objective {:.4}, nominal makespan {} s, solved in {:.1} ms",
                    r.at_s,
                    r.cause_text(),
                    r.objective,
                    r.makespan_s,
                    r.solve_ms
                )?;
            }
            writeln!(out, "  executed makespan {} s", ex.executed_makespan_s)?;
            if !ex.unfinished.is_empty() {
                writeln!(out, "  not done: {}", ex.unfinished.join(", "))?;
            }
        }
    }
    Ok(Outcome::Complete)
}

fn gantt(ex: &Execution) -> Table {
    let mut t = Table::new(["task", "actor", "level", "start_s", "end_s"]);
    for g in &ex.gantt {
        let level = g.level.map_or_else(String::new, |l| l.to_string());
        t.push(vec![g.task.clone().into(), g.actor.name().into(), level.into(), g.start_s.into(), g.end_s.into()]);
    }
    t
}
