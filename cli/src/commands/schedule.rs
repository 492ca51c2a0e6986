//! `hrc schedule`: assign a job's tasks to the human and the robot (Eq. 16 or the baseline),
//! and optionally execute it under events (Alg. 1).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use hrc_core::schedule::{
    Actor, Backend, BaselineModel, DEFAULT_BIG_M, Events, Execution, Job, ModelSize, Plan, SchedulerKind, execute,
};
use hrc_reports::{Table, write_atomically};
use serde_json::json;

use super::print_json;
use crate::exit::{Outcome, UsageError};

/// Schedule a collaborative job between the human and the robot.
///
/// `levels` (default) solves the level-based assignment of Eq. 16 and dispatches it with the
/// dynamic scheduler of Alg. 1; `baseline` solves the disjunctive start-time MILP after
/// Lippi & Marino and starts each actor's next task as soon as its predecessors are done, in
/// its tight form (default) or with --baseline-model literal as such models are usually
/// written (every order binary, big-M --big-m), the model the paper's timing compares with.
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
///
///   hrc schedule datasets/jobs/mockup.toml --scheduler baseline --baseline-model literal --solver cbc
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The job (TOML: [[task]] with id, human/robot = { time_s, cost }, after).
    job: PathBuf,
    #[arg(long, value_enum, default_value_t = Scheduler::Levels)]
    scheduler: Scheduler,
    #[command(flatten)]
    baseline: BaselineArgs,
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

/// Which MILP the baseline scheduler solves: the flags of every command that runs it.
#[derive(Debug, Clone, clap::Args)]
pub struct BaselineArgs {
    /// The baseline's MILP: tight (order binaries only for pairs no precedence orders, one per
    /// pair, big-M the job's horizon) or literal (the literal disjunctive model after Lippi &
    /// Marino: both assignment binaries, one order binary per actor and pair, big-M --big-m).
    /// [default: tight]
    #[arg(long, value_enum, value_name = "MODEL")]
    baseline_model: Option<BaselineModelArg>,
    /// The literal model's big-M, s; at least the job's horizon (the sum of each task's
    /// longest time). [default: 1e6]
    #[arg(long, value_name = "M", value_parser = super::positive)]
    big_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BaselineModelArg {
    Tight,
    Literal,
}

impl From<BaselineModelArg> for BaselineModel {
    fn from(m: BaselineModelArg) -> BaselineModel {
        match m {
            BaselineModelArg::Tight => BaselineModel::Tight,
            BaselineModelArg::Literal => BaselineModel::Literal,
        }
    }
}

impl BaselineArgs {
    /// The baseline scheduler the flags choose. --big-m without the literal model is a usage
    /// error.
    pub fn kind(&self) -> anyhow::Result<SchedulerKind> {
        let model = self.baseline_model.map_or(BaselineModel::Tight, BaselineModel::from);
        if self.big_m.is_some() && model != BaselineModel::Literal {
            return Err(UsageError(
                "--big-m is the literal model's: add --baseline-model literal (the tight model takes the horizon)"
                    .into(),
            )
            .into());
        }
        Ok(SchedulerKind::baseline(model, self.big_m.unwrap_or(DEFAULT_BIG_M)))
    }

    /// `kind` solving the MILP the flags choose: a baseline kind becomes the chosen baseline,
    /// Eq. 16 stays. For commands that pick the scheduler first (hrc replay: `scheduler:
    /// args.baseline.apply(kind)?`).
    pub fn apply(&self, kind: SchedulerKind) -> anyhow::Result<SchedulerKind> {
        if kind.is_levels() { Ok(kind) } else { self.kind() }
    }

    /// Whether any of the flags was given.
    pub fn given(&self) -> bool {
        self.baseline_model.is_some() || self.big_m.is_some()
    }
}

/// `model_size` in the JSON outputs.
pub fn model_size_json(m: ModelSize) -> serde_json::Value {
    json!({ "binaries": m.binaries, "continuous": m.continuous, "rows": m.rows })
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
        Scheduler::Levels if args.baseline.given() => {
            return Err(UsageError(
                "--baseline-model and --big-m choose the baseline's MILP: add --scheduler baseline".into(),
            )
            .into());
        }
        Scheduler::Levels => SchedulerKind::Levels,
        Scheduler::Baseline => args.baseline.apply(SchedulerKind::Baseline)?,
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
            "model_size": model_size_json(plan.model_size()),
        });
        if let Some(m) = kind.baseline_model() {
            v["baseline_model"] = json!(m.name());
        }
        if let Some(m) = kind.big_m() {
            v["big_m"] = json!(m);
        }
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
                .map(|r| json!({ "at_s": r.at_s, "solve_ms": r.solve_ms, "objective": r.objective, "makespan_s": r.makespan_s, "model_size": model_size_json(r.model_size), "cause": r.cause_text() }))
                .collect();
            v["unfinished"] = json!(ex.unfinished);
        }
        print_json(&v)?;
    } else {
        let mut out = std::io::stdout().lock();
        let model = match (kind.baseline_model(), kind.big_m()) {
            (Some(m), Some(big_m)) => format!(" ({} model, big-M {big_m})", m.name()),
            (Some(m), None) => format!(" ({} model)", m.name()),
            _ => String::new(),
        };
        let size = plan.model_size();
        writeln!(
            out,
            "{} with {}{model} ({}): objective {objective:.4}, nominal makespan {makespan_s} s, solved in {solve_ms:.1} ms \
             ({} binaries, {} continuous, {} rows)",
            job.name,
            kind.name(),
            backend.name(),
            size.binaries,
            size.continuous,
            size.rows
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
