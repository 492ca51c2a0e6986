//! Measurement harnesses behind `hrc bench`: seeded workloads, timed with the wall clock (the
//! one place the stack reads it), reported as distributions.

mod planner;
mod replan;
mod replay;

use std::time::Instant;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::replay::TICK_NS;
use crate::replay::summary::Layers;
use crate::robot::{RobotModel, SimConfig, SimulatedArm};
use crate::scale::{Eq17Solver, JointTrajectory, PathVelocity, SafetyInput, Scaler, ScalerConfig};
use crate::schedule::{Backend, Events, Job, ModelSize, Plan, SchedulerKind, execute, random_job};

/// Median, 99th percentile and maximum of a set of durations, ns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    pub median: f64,
    pub p95: f64,
    pub p99: f64,
    pub max: f64,
}

impl Percentiles {
    /// Nearest-rank percentiles; zeros for an empty set.
    pub fn of(samples: &mut [f64]) -> Self {
        if samples.is_empty() {
            return Self { median: 0.0, p95: 0.0, p99: 0.0, max: 0.0 };
        }
        samples.sort_unstable_by(f64::total_cmp);
        let at = |q: f64| samples[((q * samples.len() as f64).ceil() as usize).clamp(1, samples.len()) - 1];
        Self { median: at(0.5), p95: at(0.95), p99: at(0.99), max: samples[samples.len() - 1] }
    }
}

pub use planner::{FamilyBench, PlannerBench, planner_mbm};
pub use replan::{
    BlockedCounts, ReplanBench, ReplanSafety, ReplanSetup, ReplanWorld, replan, replan_cell, replan_session,
};
pub use replay::{RecordingCost, ReplayBench, replay};

/// Each layer's share of a replay's wall time (`Timings.layers` over `Timings.wall_s`);
/// `other` is the rest: loading the cell, the nominal schedule and the clock reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LayerShares {
    pub world: f64,
    pub safety: f64,
    pub planner: f64,
    pub scheduler: f64,
    pub scaler: f64,
    pub arm: f64,
    pub recorder: f64,
    pub other: f64,
}

impl LayerShares {
    pub fn of(layers: &Layers, wall_s: f64) -> Self {
        let l = layers;
        let sum = l.world_s + l.safety_s + l.planner_s + l.scheduler_s + l.scaler_s + l.arm_s + l.recorder_s;
        let share = |s: f64| if wall_s > 0.0 { s / wall_s } else { 0.0 };
        Self {
            world: share(l.world_s),
            safety: share(l.safety_s),
            planner: share(l.planner_s),
            scheduler: share(l.scheduler_s),
            scaler: share(l.scaler_s),
            arm: share(l.arm_s),
            recorder: share(l.recorder_s),
            other: share((wall_s - sum).max(0.0)),
        }
    }
}

/// Ticks of the engine's clock in `replayed_s`.
fn ticks_in(replayed_s: f64) -> u64 {
    (replayed_s * 1e9 / TICK_NS as f64).round() as u64
}

/// What `hrc bench scaler` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScalerBench {
    pub robot: String,
    pub ticks: u64,
    pub speed_points: usize,
    pub infeasible_ticks: u64,
    pub tick_ns: Percentiles,
    pub reference_ticks: u64,
    pub reference_tick_ns: Percentiles,
    /// Ticks where fast path and reference disagreed on alpha by more than 1e-7.
    pub reference_disagreements: u64,
}

/// A seeded random rest-to-rest move within the joint range, 1 to 4 s long.
fn random_path(model: &RobotModel, rng: &mut ChaCha8Rng, from: &[f64]) -> PathVelocity {
    let to: Vec<f64> = from
        .iter()
        .zip(&model.joints)
        .map(|(&q, j)| (q + rng.random_range(-1.5..1.5)).clamp(j.limits.lower.max(-3.0), j.limits.upper.min(3.0)))
        .collect();
    let duration = rng.random_range(1.0..4.0);
    // Finite joint values and a positive duration: the trajectory is valid by construction.
    PathVelocity::new(JointTrajectory::rest_to_rest(from, &to, duration).unwrap_or_else(|e| unreachable!("{e}")))
}

/// Runs `ticks` ticks of the scaler in closed loop with the simulated arm, on seeded random
/// moves, with a seeded random safety input (the bound and direction change as maps arrive
/// at about 15 Hz; stops now and then). Times the whole tick: FK, the modified Jacobians of
/// every speed point, the filter and Eq. 17. The same workload then runs with the clarabel
/// reference for `reference_ticks` ticks.
pub fn scaler(model: &RobotModel, ticks: u64, reference_ticks: u64, seed: u64) -> ScalerBench {
    let run = |solver: Eq17Solver, count: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q0: Vec<f64> =
            model.joints.iter().map(|j| rng.random_range(j.limits.lower.max(-2.0)..j.limits.upper.min(2.0))).collect();
        let mut arm = SimulatedArm::new(model, &q0, SimConfig::default());
        let mut sc = Scaler::new(model, random_path(model, &mut rng, &q0), ScalerConfig::default(), solver);
        let mut input = SafetyInput { v_max_mps: 1.0, n_rh: Vector3::x(), stop: false };
        let mut times = Vec::with_capacity(count as usize);
        let mut alphas = Vec::with_capacity(count as usize);
        let (mut q, mut q_dot) = (vec![0.0; model.dof()], vec![0.0; model.dof()]);
        let mut relaxed = 0u64;
        for _ in 0..count {
            if rng.random_bool(1.0 / 33.0) {
                input.v_max_mps = if rng.random_bool(0.1) { f64::INFINITY } else { rng.random_range(0.0..1.5) };
                input.n_rh =
                    Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                        .normalize();
                input.stop = rng.random_bool(0.02);
            }
            q.copy_from_slice(arm.q());
            q_dot.copy_from_slice(arm.q_dot());
            let start = Instant::now();
            let r = sc.tick(&input, &q, &q_dot);
            times.push(start.elapsed().as_nanos() as f64);
            alphas.push(r.alpha);
            relaxed += u64::from(r.accel_relaxed);
            arm.step(sc.q_dot_cmd());
            if r.done {
                sc = Scaler::new(model, random_path(model, &mut rng, arm.q()), ScalerConfig::default(), solver);
            }
        }
        (times, alphas, relaxed, sc.speed_points())
    };
    let (mut fast, fast_alpha, relaxed, speed_points) = run(Eq17Solver::Fast, ticks);
    let (mut reference, ref_alpha, _, _) = run(Eq17Solver::Clarabel, reference_ticks);
    let reference_disagreements =
        fast_alpha.iter().zip(&ref_alpha).filter(|(a, b)| (*a - *b).abs() > 1e-7).count() as u64;
    ScalerBench {
        robot: model.name.clone(),
        ticks,
        speed_points,
        infeasible_ticks: relaxed,
        tick_ns: Percentiles::of(&mut fast),
        reference_ticks,
        reference_tick_ns: Percentiles::of(&mut reference),
        reference_disagreements,
    }
}

/// One measured case of `hrc bench schedule`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduleCase {
    pub case: String,
    pub tasks: usize,
    /// How the plan is dispatched: `levels` (Eq. 16) or `baseline`.
    pub model: &'static str,
    /// The baseline's MILP, `tight` or `literal`; `None` for Eq. 16.
    pub baseline_model: Option<&'static str>,
    /// The literal model's big-M.
    pub big_m: Option<f64>,
    pub solver: &'static str,
    /// Median over the runs, ms.
    pub solve_ms: f64,
    pub runs: usize,
    pub objective: Option<f64>,
    /// The MILP handed to the solver (`None` when no solve returned).
    pub model_size: Option<ModelSize>,
    /// `optimal`, `time_limit` (stopped with the best schedule found),
    /// `time_limit_no_schedule` (stopped before finding any) or the error.
    pub status: String,
}

impl ScheduleCase {
    /// `levels`, `tight` or `literal`: the MILP this case solved, for tables.
    pub fn milp(&self) -> &'static str {
        self.baseline_model.unwrap_or("eq16")
    }
}

/// The paper's headline pair on one backend: the literal baseline's reschedule of the mock-up
/// after the T3 failure against Eq. 16's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReschedulePair {
    pub solver: &'static str,
    pub literal_ms: f64,
    pub eq16_ms: f64,
    /// `literal_ms / eq16_ms`; `None` unless both solved.
    pub ratio: Option<f64>,
    pub literal_status: String,
    pub eq16_status: String,
}

/// The paper's figures for the pair, CBC (Sec. VII-B): 31.6 s against 0.03 s.
pub const PAPER_RESCHEDULE_S: (f64, f64) = (31.6, 0.03);

/// The mock-up reschedule pair of every backend in `cases` that has both models.
pub fn reschedule_pairs(cases: &[ScheduleCase]) -> Vec<ReschedulePair> {
    let find = |solver: &str, milp: &str| {
        cases.iter().find(|c| c.case == "mockup-reschedule" && c.solver == solver && c.milp() == milp)
    };
    let mut solvers: Vec<&'static str> = cases.iter().map(|c| c.solver).collect();
    solvers.dedup();
    solvers
        .into_iter()
        .filter_map(|solver| {
            let (l, e) = (find(solver, "literal")?, find(solver, "eq16")?);
            let solved = |c: &ScheduleCase| c.status == "optimal" && c.runs > 0;
            Some(ReschedulePair {
                solver,
                literal_ms: l.solve_ms,
                eq16_ms: e.solve_ms,
                ratio: (solved(l) && solved(e)).then(|| l.solve_ms / e.solve_ms.max(1e-9)),
                literal_status: l.status.clone(),
                eq16_status: e.status.clone(),
            })
        })
        .collect()
}

/// A solver's error as a status: a time limit reached before any schedule, or the error.
fn error_status(e: &crate::schedule::ScheduleError) -> String {
    match e {
        crate::schedule::ScheduleError::TimeLimit { .. } => "time_limit_no_schedule".to_owned(),
        other => crate::error_chain(other),
    }
}

/// Solve times of the `models` with every backend built in: the mock-up's nominal plan and
/// its reschedule after the T3 failure (from an execution under `t3_events`), and seeded
/// random jobs of `sizes` tasks. Each case runs `repeat` times (a random job once when a run
/// takes over a second, the mock-up until it has taken 30 s); `limit_s` bounds every solve but
/// the reschedule's (the dispatcher solves it without a limit). `progress` hears of each case
/// as it starts.
#[allow(clippy::too_many_arguments)]
pub fn schedule(
    mockup: &Job,
    t3_events: &Events,
    models: &[SchedulerKind],
    sizes: &[usize],
    repeat: usize,
    limit_s: f64,
    seed: u64,
    mut progress: impl FnMut(&str),
) -> Vec<ScheduleCase> {
    let mut cases = Vec::new();
    let median = |mut v: Vec<f64>| Percentiles::of(&mut v).median;
    for backend in Backend::available() {
        for &kind in models {
            let model = kind.name();
            let baseline_model = kind.baseline_model().map(|m| m.name());
            let big_m = kind.big_m();
            let milp = kind.model_name();
            let solver = backend.name();
            progress(&format!("mock-up, {milp}, {solver}"));
            let (mut nominal, mut resched) = (Vec::new(), Vec::new());
            let mut figures = (None, None, String::from("optimal"));
            let mut sizes_seen = (None, None);
            let case_start = Instant::now();
            for _ in 0..repeat.max(1) {
                let start = Instant::now();
                let plan = Plan::solve(mockup, kind, backend, Some(limit_s));
                if plan.is_err() {
                    // No plan: the time it took to find none.
                    nominal.push(start.elapsed().as_secs_f64() * 1e3);
                }
                match plan.and_then(|p| execute(mockup, t3_events, kind, backend, p)) {
                    Ok(ex) => {
                        nominal.push(ex.plans[0].solve_ms);
                        if let Some(r) = ex.plans.get(1) {
                            resched.push(r.solve_ms);
                        }
                        figures = (Some(ex.plans[0].objective), ex.plans.get(1).map(|r| r.objective), "optimal".into());
                        sizes_seen = (Some(ex.plans[0].model_size), ex.plans.get(1).map(|r| r.model_size));
                    }
                    Err(e) => {
                        figures.2 = error_status(&e);
                        break;
                    }
                }
                // The reschedule is the paper's figure: runs go on while the case has taken
                // under 30 s, so that a nominal solve of seconds still gives a median of it.
                if nominal.last().is_some_and(|&ms| ms > 1e3) && case_start.elapsed().as_secs_f64() > 30.0 {
                    break;
                }
            }
            // An error (no schedule) says more than the time it took.
            let status = |ms: f64, base: &str| {
                if base == "optimal" && ms >= 0.98 * limit_s * 1e3 { "time_limit".to_owned() } else { base.to_owned() }
            };
            let n = mockup.tasks.len();
            let nominal_ms = median(nominal.clone());
            let resched_ms = median(resched.clone());
            cases.push(ScheduleCase {
                case: "mockup-nominal".into(),
                tasks: n,
                model,
                baseline_model,
                big_m,
                solver,
                solve_ms: nominal_ms,
                runs: nominal.len(),
                objective: figures.0,
                model_size: sizes_seen.0,
                status: status(nominal_ms, &figures.2),
            });
            cases.push(ScheduleCase {
                case: "mockup-reschedule".into(),
                tasks: n + 1 - 10,
                model,
                baseline_model,
                big_m,
                solver,
                solve_ms: resched_ms,
                runs: resched.len(),
                objective: figures.1,
                model_size: sizes_seen.1,
                status: status(resched_ms, &figures.2),
            });
            for &size in sizes {
                progress(&format!("random {size} tasks, {milp}, {solver}"));
                let job = random_job(size, seed.wrapping_add(size as u64));
                let mut times = Vec::new();
                let mut objective = None;
                let mut model_size = None;
                let mut error = None;
                for _ in 0..repeat.max(1) {
                    let start = Instant::now();
                    let result = Plan::solve(&job, kind, backend, Some(limit_s));
                    let ms = start.elapsed().as_secs_f64() * 1e3;
                    times.push(ms);
                    match result {
                        Ok(p) => {
                            objective = Some(p.figures().0);
                            model_size = Some(p.model_size());
                        }
                        Err(e) => {
                            error = Some(error_status(&e));
                            break;
                        }
                    }
                    if ms > 1e3 {
                        break;
                    }
                }
                let ms = median(times.clone());
                let status = error.unwrap_or_else(|| status(ms, "optimal"));
                cases.push(ScheduleCase {
                    case: format!("random-{size}"),
                    tasks: size,
                    model,
                    baseline_model,
                    big_m,
                    solver,
                    solve_ms: ms,
                    runs: times.len(),
                    objective,
                    model_size,
                    status,
                });
            }
        }
    }
    cases
}

/// What `hrc bench read` measures: every message read and, for the types hrc knows,
/// decoded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReadBench {
    pub messages: u64,
    pub decoded: u64,
    /// Message payload bytes.
    pub bytes: u64,
    pub seconds: f64,
    pub messages_per_s: f64,
    pub mb_per_s: f64,
    pub problems: usize,
}

/// Reads the whole log and decodes every message of a known type, timed.
pub fn read(bag: &crate::bag::Bag) -> ReadBench {
    use crate::bag::msg::{
        Float64MultiArray, JointState, PointCloud2, RosMessage, SafetyStateMsg, TaskEventMsg, VoxelGridMsg,
    };
    let start = Instant::now();
    let (mut messages, mut decoded, mut bytes) = (0u64, 0u64, 0u64);
    let mut stream = bag.messages(crate::bag::Filter::default());
    for m in stream.by_ref() {
        messages += 1;
        bytes += m.data.len() as u64;
        let ok = match m.channel.schema_name.as_str() {
            JointState::TYPE => std::hint::black_box(JointState::decode(&m.data)).is_ok(),
            VoxelGridMsg::TYPE => std::hint::black_box(VoxelGridMsg::decode(&m.data)).is_ok(),
            SafetyStateMsg::TYPE => std::hint::black_box(SafetyStateMsg::decode(&m.data)).is_ok(),
            TaskEventMsg::TYPE => std::hint::black_box(TaskEventMsg::decode(&m.data)).is_ok(),
            Float64MultiArray::TYPE => std::hint::black_box(Float64MultiArray::decode(&m.data)).is_ok(),
            PointCloud2::TYPE => std::hint::black_box(PointCloud2::decode(&m.data)).is_ok(),
            _ => false,
        };
        decoded += u64::from(ok);
    }
    let seconds = start.elapsed().as_secs_f64();
    ReadBench {
        messages,
        decoded,
        bytes,
        seconds,
        messages_per_s: messages as f64 / seconds.max(1e-12),
        mb_per_s: bytes as f64 / 1e6 / seconds.max(1e-12),
        problems: stream.problems().len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;

    #[test]
    fn percentiles_by_hand() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = Percentiles::of(&mut v);
        assert_eq!((p.median, p.p95, p.p99, p.max), (50.0, 95.0, 99.0, 100.0));
    }

    /// Seed 9 has known counts (measured once: 194 of 3000 ticks relax the acceleration rows,
    /// on the UR10e's 38 speed points); only the clock differs between runs, and the fast path
    /// always agrees with the reference.
    #[test]
    fn scaler_bench_of_a_seed_has_its_known_counts() {
        let m = UrModel::Ur10e.model();
        let a = scaler(&m, 3000, 300, 9);
        assert_eq!((a.ticks, a.reference_ticks), (3000, 300));
        assert_eq!((a.infeasible_ticks, a.speed_points), (194, 38));
        assert_eq!(a.reference_disagreements, 0);
        for p in [&a.tick_ns, &a.reference_tick_ns] {
            assert!(0.0 < p.median && p.median <= p.p95 && p.p95 <= p.p99 && p.p99 <= p.max, "{p:?}");
        }
        let b = scaler(&m, 3000, 300, 9);
        assert_eq!((b.infeasible_ticks, b.speed_points, b.reference_disagreements), (194, 38, 0));
    }
}
