//! What the numbers of a run directory may be. `hrc report` reads back what `hrc replay` wrote,
//! or what a user edited or a disk cut: each number it uses is checked against a range here
//! (the ones of `hrc_core::limits`, and a few of the figures a replay computes), so that a
//! figure drawn, a table written or a mean taken never meets NaN, an infinity or a value no
//! replay writes. An error names the key and says what was expected.

use hrc_core::limits::{ANGLE_RAD, DECELERATION_MPS2, HUMAN_SPEED_MPS, Limit, REACTION_S, SAFETY_DISTANCE_M, TIME_S};
use hrc_core::replay::summary::{SCHEMA, Summary};
use hrc_core::safety::SsmParams;

use super::csv_file::{Column, Kind};

/// A speed of the safety layer (v_max, v_RH, their margin), m/s. Eq. 15 gives at most
/// `sqrt(v_h^2 + (a T_r)^2 + 2 a d)`, under 2000 m/s with the largest `a`, `T_r` and `v_h` the
/// cell allows at a [`SEPARATION_M`]; a robot is far slower.
const SPEED_MPS: Limit = Limit::closed(-1e4, 1e4, "m/s");

/// The separation of the human and the robot, m: ten kilometres, far beyond any cell
/// (`hrc_core::limits::POSITION_M` keeps the robot within a kilometre of the cell's origin).
const SEPARATION_M: Limit = Limit::closed(0.0, 1e4, "m");

/// The scaling alpha of Alg. 3 the arm realised: 1 at full speed, 0 held. Commanded it lies in
/// [0, 1]; after a tick the arm could not follow, it is the arm's own progress along the path
/// over the nominal (`Scaler::follow_measured`) and may pass 1, for which 100 leaves room.
const SCALING: Limit = Limit::closed(0.0, 100.0, "");

/// A plan's objective (Eq. 16 or the baseline's): the sum of its tasks' costs, each within
/// `hrc_core::limits::COST`, and a makespan term below one; 1e12 allows a million tasks.
const OBJECTIVE: Limit = Limit::closed(-1e12, 1e12, "");

/// A solve's wall-clock time, ms (`timings.json`): at most a day.
const SOLVE_MS: Limit = Limit::closed(0.0, 86_400_000.0, "ms");

/// A task's 1-based level of Alg. 1 in `gantt.csv`; a job has far fewer levels than a million
/// tasks.
const LEVEL: Limit = Limit::closed(1.0, 1e6, "");

/// The largest gap between the arm and its path (`safety.path_gap_rad`), rad: a difference of
/// two joint positions, each within `hrc_core::limits::ANGLE_RAD` of zero.
const PATH_GAP_RAD: Limit = Limit::closed(0.0, 2.0 * ANGLE_RAD.max, "rad");

/// The literal baseline's big-M (`scheduler.baseline_literal.big_m`): above zero, as it bounds
/// the order constraints, and small enough that a MILP solver's tolerances still tell it from
/// infinity.
const BIG_M: Limit = Limit::above(0.0, 1e12, "");

/// The plans of `gantt.csv`: the first one, and what was executed.
const PLANS: &[&str] = &["nominal", "executed"];

/// How an executed task ended, as `gantt.csv` spells `hrc_core::schedule::TaskOutcome`.
const OUTCOMES: &[&str] = &["finished", "failed"];

/// `hrc_core::schedule::Actor::name` of each actor.
const ACTORS: &[&str] = &["human", "robot"];

/// The columns of `timeline.csv`, named as `TimelineRow::HEADER`; the empty fields of a tick
/// with no human seen (or of a robot with no task) read as null.
pub const TIMELINE: [Column; 9] = [
    Column::required("t_s", Kind::Ascending(TIME_S)),
    Column::optional("task", Kind::Text),
    // The path parameter of Alg. 3 is the trajectory's time (its nominal `s_dot` is 1).
    Column::required("s", Kind::Number(TIME_S)),
    Column::required("alpha", Kind::Number(SCALING)),
    Column::optional("v_max_mps", Kind::Number(SPEED_MPS)),
    Column::required("v_rh_mps", Kind::Number(SPEED_MPS)),
    Column::optional("margin_mps", Kind::Number(SPEED_MPS)),
    Column::optional("distance_m", Kind::Number(SEPARATION_M)),
    Column::required("stop", Kind::Bool),
];

/// The columns of `gantt.csv`; `level` is empty for the baseline, `outcome` for the nominal
/// plan.
pub const GANTT: [Column; 7] = [
    Column::required("plan", Kind::OneOf(PLANS)),
    Column::required("task", Kind::Text),
    Column::required("actor", Kind::OneOf(ACTORS)),
    Column::optional("level", Kind::Integer(LEVEL)),
    Column::required("start_s", Kind::Number(TIME_S)),
    Column::required("end_s", Kind::Number(TIME_S)),
    Column::optional("outcome", Kind::OneOf(OUTCOMES)),
];

/// `key: expected a value in [0, 86400] s, got -5.0` when `value` is outside `limit`; the value
/// as `{:?}` shows it, which writes 1e308 as such and not in 309 digits.
fn check(key: &str, limit: Limit, value: f64) -> Result<(), String> {
    if limit.contains(value) { Ok(()) } else { Err(format!("{key}: expected {limit}, got {value:?}")) }
}

fn check_some(key: &str, limit: Limit, value: Option<f64>) -> Result<(), String> {
    value.map_or(Ok(()), |v| check(key, limit, v))
}

/// `summary.json`: its schema is the one this hrc writes, and every number in its range.
pub fn summary(s: &Summary) -> Result<(), String> {
    if s.schema != SCHEMA {
        return Err(format!("schema: expected {SCHEMA:?} (the run directories this hrc writes), got {:?}", s.schema));
    }
    if let Some(big_m) = s.scheduler.big_m() {
        check("scheduler.baseline_literal.big_m", BIG_M, big_m)?;
    }
    check("session.duration_s", TIME_S, s.session.duration_s)?;
    check("session.replayed_s", TIME_S, s.session.replayed_s)?;
    check_some("makespan_s", TIME_S, s.makespan_s)?;
    check("nominal_makespan_s", TIME_S, s.nominal_makespan_s)?;
    check("nominal_objective", OBJECTIVE, s.nominal_objective)?;
    for (i, t) in s.tasks.iter().enumerate() {
        check(&format!("tasks.{i}.start_s"), TIME_S, t.start_s)?;
        check(&format!("tasks.{i}.end_s"), TIME_S, t.end_s)?;
        check_some(&format!("tasks.{i}.nominal_s"), TIME_S, t.nominal_s)?;
    }
    for (i, r) in s.reschedules.iter().enumerate() {
        check(&format!("reschedules.{i}.at_s"), TIME_S, r.at_s)?;
        check(&format!("reschedules.{i}.objective"), OBJECTIVE, r.objective)?;
        check(&format!("reschedules.{i}.makespan_s"), TIME_S, r.makespan_s)?;
    }
    let safety = &s.safety;
    check_some("safety.min_distance_m", SEPARATION_M, safety.min_distance_m)?;
    check_some("safety.min_margin_mps", SPEED_MPS, safety.min_margin_mps)?;
    check("safety.violations.duration_s", TIME_S, safety.violations.duration_s)?;
    check("safety.violations.worst_mps", SPEED_MPS, safety.violations.worst_mps)?;
    check("safety.stop_s", TIME_S, safety.stop_s)?;
    check("safety.slowed_s", TIME_S, safety.slowed_s)?;
    check("safety.path_gap_rad", PATH_GAP_RAD, safety.path_gap_rad)?;
    for (actor, busy) in [("robot", &s.robot), ("human", &s.human)] {
        check(&format!("{actor}.busy_s"), TIME_S, busy.busy_s)?;
        check(&format!("{actor}.idle_s"), TIME_S, busy.idle_s)?;
    }
    Ok(())
}

/// `timings.json`'s solve times, ms.
pub fn reschedules_ms(values: &[f64]) -> Result<(), String> {
    values.iter().enumerate().try_for_each(|(i, &v)| check(&format!("reschedules_ms.{i}"), SOLVE_MS, v))
}

/// The SSM parameters of `settings.json`, in the ranges `cell.toml` allows.
pub fn ssm(p: &SsmParams) -> Result<(), String> {
    check("safety.v_human_mps", HUMAN_SPEED_MPS, p.v_human_mps)?;
    check("safety.a_max_mps2", DECELERATION_MPS2, p.a_max_mps2)?;
    check("safety.t_reaction_s", REACTION_S, p.t_reaction_s)?;
    check("safety.c_m", SAFETY_DISTANCE_M, p.c_m)?;
    check("safety.z_d_m", SAFETY_DISTANCE_M, p.z_d_m)?;
    check("safety.z_r_m", SAFETY_DISTANCE_M, p.z_r_m)
}

/// An event's time in `events.jsonl`.
pub fn event_time(t_s: f64) -> Result<(), String> {
    check("t_s", TIME_S, t_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_core::replay::summary::{GanttLine, TimelineRow};
    use hrc_core::schedule::{Actor, TaskOutcome};

    #[test]
    fn columns_are_what_hrc_writes() {
        let names: Vec<&str> = TIMELINE.iter().map(|c| c.name).collect();
        assert_eq!(names, TimelineRow::HEADER);
        let names: Vec<&str> = GANTT.iter().map(|c| c.name).collect();
        assert_eq!(names, GanttLine::HEADER);
        let actors: Vec<&str> = Actor::BOTH.iter().map(|a| a.name()).collect();
        assert_eq!(actors, ACTORS);
        for (outcome, name) in [(TaskOutcome::Finished, "finished"), (TaskOutcome::Failed, "failed")] {
            assert_eq!(serde_json::to_value(outcome).unwrap(), name);
            assert!(OUTCOMES.contains(&name));
        }
    }

    #[test]
    fn ssm_defaults_pass_and_nan_does_not() {
        assert_eq!(ssm(&SsmParams::default()), Ok(()));
        let p = SsmParams { v_human_mps: 1e308, ..SsmParams::default() };
        assert_eq!(ssm(&p).unwrap_err(), "safety.v_human_mps: expected a value in [0, 10] m/s, got 1e308");
        let p = SsmParams { a_max_mps2: f64::NAN, ..SsmParams::default() };
        assert_eq!(ssm(&p).unwrap_err(), "safety.a_max_mps2: expected a value in (0, 100] m/s^2, got NaN");
    }

    #[test]
    fn solve_times_are_named_by_index() {
        assert_eq!(reschedules_ms(&[1.0, 2.5]), Ok(()));
        assert_eq!(
            reschedules_ms(&[1.0, -2.5]).unwrap_err(),
            "reschedules_ms.1: expected a value in [0, 86400000] ms, got -2.5"
        );
    }
}
