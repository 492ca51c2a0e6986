//! `hrc bench replan`: Alg. 2 in a UR10e cell with a table and a machine, and a seeded human
//! walking across the robot's path, run through the closed-loop replay engine (safety layer,
//! scheduler, Alg. 2, the scaler and the simulated arm on one 500 Hz clock).

use std::collections::BTreeMap;

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::{LayerShares, Percentiles, ticks_in};
use crate::bag::Problem;
use crate::plan::{Blocked, CollisionChecker, Scene, Timing};
use crate::replay::cell::{CellToml, LatencySection, PlanSection, RobotSection, RobotTask, SafetySection};
use crate::replay::summary::{Event, EventKind, Layers, ReplanFigures, Violations};
use crate::replay::{Cell as CellFile, NullRecorder, ReplayConfig, ReplayError, ReplayInputs, World, WorldInput, run};
use crate::robot::{Kinematics, RobotModel, UrModel};
use crate::safety::{Cell, CellState, GridGeometry, Label, VoxelGrid};
use crate::schedule::{Actor, Capability, Events, Job, SchedulerKind, Task, TaskOutcome};

/// The workload.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplanSetup {
    /// Simulated time, s (`ReplayConfig::max_duration_s`).
    pub sim_s: f64,
    pub map_rate_hz: f64,
    pub horizon_steps: usize,
    pub step_s: f64,
    pub d_adm_m: f64,
    pub human_max_speed_mps: f64,
    /// Samples a plan, replan or retry may draw (`plan.budget` of the cell).
    pub budget: usize,
    /// Pick-and-place cycles (two motions each) in one task of the job.
    pub cycles_per_task: usize,
    pub seed: u64,
    /// How Alg. 2 times its plans, replans and retries (`plan.timing` of the cell).
    pub timing: Timing,
    /// Sampled checks while planning, m of sphere travel, 0 for certified ones
    /// (`plan.sampled_m` of the cell).
    pub sampled_m: f64,
}

impl Default for ReplanSetup {
    /// Ten minutes of 15 Hz maps, a human walking at up to 2 m/s, five cycles a task; the
    /// planner as a cell's defaults have it.
    fn default() -> Self {
        let plan = PlanSection::default();
        Self {
            sim_s: 600.0,
            map_rate_hz: 15.0,
            horizon_steps: plan.horizon_steps,
            step_s: plan.step_s,
            d_adm_m: SafetySection::default().d_adm_m,
            human_max_speed_mps: 2.0,
            budget: plan.budget,
            cycles_per_task: 5,
            seed: 1,
            timing: plan.timing,
            sampled_m: plan.sampled_m,
        }
    }
}

/// Why the replans that found no way failed ([`Blocked`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct BlockedCounts {
    /// The goal within d_adm of the human.
    pub goal: u64,
    /// `q_free` within d_adm (the human came at the robot faster than the horizon).
    pub start: u64,
    /// Both ends free, no path within the sample budget.
    pub no_path: u64,
    /// The planner refused the query.
    pub refused: u64,
}

/// The safety figures of the run (`Summary.safety`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplanSafety {
    pub violations: Violations,
    pub stop_s: f64,
    pub slowed_s: f64,
    pub accel_relaxed_ticks: u64,
    pub min_distance_m: Option<f64>,
    pub min_margin_mps: Option<f64>,
    pub stale_maps: u64,
    /// [`SafetyFigures::path_gap_rad`](crate::replay::summary::SafetyFigures::path_gap_rad).
    pub path_gap_rad: f64,
}

/// What `hrc bench replan` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplanBench {
    pub setup: ReplanSetup,
    /// The job: a chain of robot tasks, each `cycles_per_task` pick-and-place cycles, enough
    /// to fill `sim_s` at the joints' top speeds.
    pub tasks: usize,
    pub tasks_finished: usize,
    /// The nominal schedule's solve (Eq. 16 over the chain), ms.
    pub schedule_ms: f64,
    pub replayed_s: f64,
    pub ticks: u64,
    pub maps: u64,
    /// Motions started (each planned on the static cell), and robot tasks that failed (a
    /// motion refused or unreachable on the static cell: the rest of the chain is abandoned
    /// and the run ends), with why.
    pub motions: u64,
    pub motions_failed: u64,
    pub robot_failures: Vec<Event>,
    /// Static plan of each motion, us.
    pub plan_us: Percentiles,
    /// `Summary.replans`: collisions in the horizon (`count`: `solved` + `tmp_fails`), the
    /// retries after `T`, and motions found unreachable (`fails`).
    pub replans: ReplanFigures,
    /// Every replan and retry, us (wall clock, within the sample budget).
    pub replan_us: Percentiles,
    /// The replans that found a way around the human, us.
    pub replan_solved_us: Percentiles,
    pub tmp_fail_why: BlockedCounts,
    pub safety: ReplanSafety,
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub layers: Layers,
    pub layer_shares: LayerShares,
}

/// The cell: the robot's base at the origin, a table in front, a machine to the right, the
/// floor (`datasets/scenes/ur10e-cell.yaml`).
pub fn replan_cell() -> Scene {
    const CELL: &str = include_str!("../../../datasets/scenes/ur10e-cell.yaml");
    // The bundled file is checked by the tests: it parses.
    Scene::parse(CELL, "datasets/scenes/ur10e-cell.yaml").unwrap_or_else(|e| unreachable!("{e}"))
}

/// A free configuration whose tool lies in the box `lo`-`hi`, by seeded rejection sampling.
fn config_near(
    checker: &mut CollisionChecker,
    kin: &mut Kinematics,
    rng: &mut ChaCha8Rng,
    lo: [f64; 3],
    hi: [f64; 3],
) -> Vec<f64> {
    let model = checker.model().clone();
    loop {
        let q: Vec<f64> =
            model.joints.iter().map(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)).collect();
        kin.update(&model, &q);
        let p = kin.pose(model.tip).translation.vector;
        let inside = (0..3).all(|i| p[i] >= lo[i] && p[i] <= hi[i]);
        // A clearance of 5 cm keeps the goals away from the table's and machine's surfaces.
        if inside
            && checker.is_free(&q, false)
            && checker.probe_spheres(&q, false, 0.05)
            && checker.sphere_clearances().iter().all(|c| *c >= 0.05)
        {
            return q;
        }
    }
}

/// A human, 1.75 m tall, radius 0.25 m, walking between seeded waypoints at up to the
/// setup's speed, sometimes standing still: into the robot's path and away, by turns.
#[derive(Debug, Clone)]
struct Walker {
    at: [f64; 2],
    to: [f64; 2],
    speed_mps: f64,
    wait_s: f64,
    /// Heading for the gap (else away from the robot).
    into_gap: bool,
}

impl Walker {
    fn step(&mut self, rng: &mut ChaCha8Rng, dt: f64, max_speed: f64) {
        if self.wait_s > 0.0 {
            self.wait_s -= dt;
            return;
        }
        let d = [self.to[0] - self.at[0], self.to[1] - self.at[1]];
        let len = d[0].hypot(d[1]);
        let step = self.speed_mps * dt;
        if len <= step {
            self.at = self.to;
            // Into the gap between table and machine, which the robot's path crosses, and out
            // again, 1.5 to 2.3 m from the robot's reach: within 1.3 m of the robot the safety
            // layer holds it (Fig. 4), so a human who stayed in the gap would keep it still.
            self.into_gap = !self.into_gap;
            self.to = if self.into_gap {
                [rng.random_range(0.65..1.3), rng.random_range(-0.1..0.05)]
            } else {
                [rng.random_range(2.6..3.3), rng.random_range(-1.5..1.5)]
            };
            self.speed_mps = rng.random_range(0.3..max_speed);
            self.wait_s = if rng.random_bool(0.3) { rng.random_range(0.0..2.0) } else { 0.0 };
        } else {
            self.at = [self.at[0] + d[0] / len * step, self.at[1] + d[1] / len * step];
        }
    }

    fn map(&self, geometry: GridGeometry, stamp_ns: i64) -> VoxelGrid {
        // The geometry is fixed and valid: filling it cannot fail.
        let mut grid =
            VoxelGrid::filled(stamp_ns, "cell", geometry, Cell::FREE).unwrap_or_else(|e| unreachable!("{e}"));
        let human = Cell::new(CellState::Occupied, Label::Human);
        let (r, top) = (0.25, 0.8);
        let lo = Point3::new(self.at[0] - r, self.at[1] - r, geometry.origin_m.z);
        let hi = Point3::new(self.at[0] + r, self.at[1] + r, top);
        if let Some((a, b)) = grid.index_range(&lo, &hi) {
            for x in a[0]..=b[0] {
                for y in a[1]..=b[1] {
                    let c = geometry.centre_m([x, y, 0]);
                    if (c.x - self.at[0]).hypot(c.y - self.at[1]) <= r {
                        for z in a[2]..=b[2] {
                            grid.set([x, y, z], human);
                        }
                    }
                }
            }
        }
        grid
    }
}

/// The walking human's world: a map of the cell (cell frame, 5 cm voxels over 4 x 4 x 2 m)
/// at `map_rate_hz`, the human moved in 2 ms steps up to each map's stamp. Endless.
#[derive(Debug, Clone)]
pub struct ReplanWorld {
    walker: Walker,
    rng: ChaCha8Rng,
    geometry: GridGeometry,
    max_speed_mps: f64,
    map_rate_hz: f64,
    /// The next map's number, and how far the walker has walked, ns.
    next: i64,
    walked_ns: i64,
}

/// The walker's step, ns.
const WALK_STEP_NS: i64 = 2_000_000;

impl ReplanWorld {
    fn new(rng: ChaCha8Rng, setup: &ReplanSetup) -> Self {
        Self {
            walker: Walker {
                at: [3.0, 0.0],
                to: [0.8, 0.0],
                speed_mps: setup.human_max_speed_mps,
                wait_s: 0.0,
                into_gap: true,
            },
            rng,
            // The whole walk is in the map: the human is seen coming from afar, as the cameras
            // of a cell see them, and the bound falls as they come. As many cells as the demo
            // session's maps (80 x 80 x 40), the floor 0.95 m below the robot's base.
            geometry: GridGeometry { origin_m: Point3::new(-0.4, -2.0, -0.95), resolution_m: 0.05, size: [80, 80, 40] },
            max_speed_mps: setup.human_max_speed_mps,
            map_rate_hz: setup.map_rate_hz,
            next: 0,
            walked_ns: 0,
        }
    }

    fn stamp_ns(&self, k: i64) -> i64 {
        (k as f64 * 1e9 / self.map_rate_hz).round() as i64
    }
}

impl World for ReplanWorld {
    fn start_ns(&self) -> i64 {
        0
    }

    fn poll(&mut self, now_ns: i64, latency_ns: i64) -> Option<WorldInput> {
        let stamp = self.stamp_ns(self.next);
        if stamp.saturating_add(latency_ns) > now_ns {
            return None;
        }
        while self.walked_ns + WALK_STEP_NS <= stamp {
            self.walker.step(&mut self.rng, WALK_STEP_NS as f64 * 1e-9, self.max_speed_mps);
            self.walked_ns += WALK_STEP_NS;
        }
        self.next += 1;
        Some(WorldInput::Map(self.walker.map(self.geometry, stamp)))
    }

    fn exhausted(&self) -> bool {
        false
    }

    fn problems(&self) -> Vec<Problem> {
        Vec::new()
    }
}

/// The session of the bench: the cell (pick over the table and place at the machine, drawn by
/// seeded sampling as free configurations; the robot starts at the place), the job (a chain
/// of robot tasks, each `cycles_per_task` times pick then place) and the walking human's world.
pub fn replan_session(setup: &ReplanSetup) -> Result<(CellFile, Job, ReplanWorld), ReplayError> {
    let model: RobotModel = UrModel::Ur10e.model();
    let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
    let mut checker = CollisionChecker::new(model.clone(), replan_cell(), None);
    let mut kin = Kinematics::new(&model);
    let pick = config_near(&mut checker, &mut kin, &mut rng, [0.55, 0.5, 0.1], [0.95, 0.85, 0.4]);
    let place = config_near(&mut checker, &mut kin, &mut rng, [0.4, -0.7, 0.0], [0.8, -0.55, 0.4]);

    // The quickest a motion between them can be: its largest joint move at that joint's top
    // speed. The chain has enough cycles to fill `sim_s` even at that speed.
    let motion_s = model
        .joints
        .iter()
        .zip(pick.iter().zip(&place))
        .map(|(j, (a, b))| (a - b).abs() / j.limits.velocity)
        .fold(0.0, f64::max);
    let cycles = setup.cycles_per_task.max(1);
    let task_s = 2.0 * cycles as f64 * motion_s.max(1e-3);
    let tasks = (setup.sim_s / task_s).ceil() as usize + 1;

    let path: Vec<String> = (0..cycles).flat_map(|_| ["pick", "place"]).map(str::to_owned).collect();
    let ids: Vec<String> = (0..tasks).map(|k| format!("c{k}")).collect();
    let file = CellToml {
        name: "bench-replan".into(),
        robot: RobotSection {
            model: "ur10e".into(),
            base: None,
            home: place.clone(),
            scene: None,
            srdf: None,
            package_path: Vec::new(),
        },
        poses: [("pick".to_owned(), pick), ("place".to_owned(), place)].into(),
        robot_task: ids
            .iter()
            .map(|id| RobotTask { id: id.clone(), path: path.clone(), dwell_s: Vec::new() })
            .collect(),
        safety: SafetySection { d_adm_m: setup.d_adm_m, ..SafetySection::default() },
        plan: PlanSection {
            horizon_steps: setup.horizon_steps,
            step_s: setup.step_s,
            seed: setup.seed,
            budget: setup.budget,
            timing: setup.timing,
            sampled_m: setup.sampled_m,
            ..PlanSection::default()
        },
        latency: LatencySection::default(),
    };
    let mut cell = CellFile::from_toml(file, std::path::Path::new("bench-replan/cell.toml"))?;
    // The scene is bundled (a cell file names a scene file): the poses were drawn free in it.
    cell.scene = replan_cell();
    let job = Job {
        name: "bench-replan".into(),
        tasks: ids
            .iter()
            .enumerate()
            .map(|(k, id)| Task {
                id: id.clone(),
                name: String::new(),
                human: None,
                robot: Some(Capability { time_s: task_s, cost: 0.1 }),
                after: k.checked_sub(1).map(|p| ids[p].clone()).into_iter().collect(),
                quality: BTreeMap::new(),
            })
            .collect(),
        quality_bounds: BTreeMap::new(),
    };
    job.validate()?;
    Ok((cell, job, ReplanWorld::new(rng, setup)))
}

/// Runs the bench's session through the replay engine for `setup.sim_s` simulated seconds
/// with the levels scheduler and no recorder.
pub fn replan(setup: &ReplanSetup) -> Result<ReplanBench, ReplayError> {
    let (cell, job, mut world) = replan_session(setup)?;
    let events = Events::default();
    let inputs = ReplayInputs { cell: &cell, job: &job, events: &events, logged: &[], bag_name: "bench-replan" };
    let config = ReplayConfig {
        scheduler: SchedulerKind::Levels,
        max_duration_s: setup.sim_s,
        // The timeline is not reported: one row a second.
        timeline_every: 500,
        ..ReplayConfig::default()
    };
    let out = run(&mut world, inputs, &config, &mut NullRecorder)?;
    let (s, t) = (&out.summary, &out.timings);

    let mut why = BlockedCounts::default();
    let (mut motions, mut motions_failed) = (0, 0);
    let mut robot_failures = Vec::new();
    // `replans_us` holds one time per Replan, TmpFail and Retry event, in their order.
    let mut solved_us = Vec::new();
    let mut replan_events = 0;
    for e in &out.events {
        match &e.kind {
            EventKind::Motion { .. } => motions += 1,
            EventKind::TaskFailed { actor: Actor::Robot, .. } => {
                motions_failed += 1;
                robot_failures.push(e.clone());
            }
            EventKind::Replan { .. } => {
                if let Some(us) = t.replans_us.get(replan_events) {
                    solved_us.push(*us);
                }
                replan_events += 1;
            }
            EventKind::TmpFail { why: w, .. } => {
                *match w {
                    Blocked::Goal => &mut why.goal,
                    Blocked::Start => &mut why.start,
                    Blocked::NoPath => &mut why.no_path,
                    Blocked::Refused(_) => &mut why.refused,
                } += 1;
                replan_events += 1;
            }
            EventKind::Retry { .. } => replan_events += 1,
            _ => {}
        }
    }
    if replan_events != t.replans_us.len() {
        // Not one time per event: the split into solved replans would be wrong.
        solved_us.clear();
    }
    let sf = &s.safety;
    Ok(ReplanBench {
        setup: setup.clone(),
        tasks: job.tasks.len(),
        tasks_finished: s.tasks.iter().filter(|t| t.outcome == TaskOutcome::Finished).count(),
        schedule_ms: t.reschedules_ms.first().copied().unwrap_or(0.0),
        replayed_s: s.session.replayed_s,
        ticks: ticks_in(s.session.replayed_s),
        maps: s.session.maps,
        motions,
        motions_failed,
        robot_failures,
        plan_us: Percentiles::of(&mut t.plans_us.clone()),
        replans: s.replans,
        replan_us: Percentiles::of(&mut t.replans_us.clone()),
        replan_solved_us: Percentiles::of(&mut solved_us),
        tmp_fail_why: why,
        safety: ReplanSafety {
            violations: sf.violations,
            stop_s: sf.stop_s,
            slowed_s: sf.slowed_s,
            accel_relaxed_ticks: sf.accel_relaxed_ticks,
            min_distance_m: sf.min_distance_m,
            min_margin_mps: sf.min_margin_mps,
            path_gap_rad: sf.path_gap_rad,
            stale_maps: sf.stale_maps,
        },
        wall_s: t.wall_s,
        realtime_factor: t.realtime_factor,
        layers: t.layers,
        layer_shares: LayerShares::of(&t.layers, t.wall_s),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seeded_short_run_keeps_its_invariants_and_counts() {
        let setup = ReplanSetup { sim_s: 20.0, seed: 5, ..ReplanSetup::default() };
        let a = replan(&setup).unwrap();
        let r = &a.replans;
        assert_eq!(r.count, r.solved + r.tmp_fails);
        assert!(r.retries >= r.retries_solved);
        let why = a.tmp_fail_why;
        assert_eq!(why.goal + why.start + why.no_path + why.refused, r.tmp_fails);
        assert_eq!(a.safety.violations.outside_give_ups, 0);
        assert!(a.realtime_factor > 0.0 && a.wall_s > 0.0);
        // 15 Hz for 20 s, the first map at 0 and the last before 20 s; 500 Hz ticks from 0 up to
        // 20 s, the tick at 20 s not included.
        assert_eq!((a.maps, a.ticks), (300, 10_000));
        // Seeded, with a sample budget: the same counts on any machine.
        let expected = ReplanFigures {
            count: 18,
            solved: 15,
            tmp_fails: 3,
            retries: 6,
            retries_solved: 3,
            fails: 0,
            late_brakes: 0,
        };
        assert_eq!(a.replans, expected);
        // The arm keeps to its paths (12.2 mrad off them before the scaler's rate cap).
        assert!(a.safety.path_gap_rad < 3e-3, "{}", a.safety.path_gap_rad);
        assert_eq!(why, BlockedCounts { goal: 1, start: 2, ..BlockedCounts::default() });
        assert_eq!((a.motions, a.motions_failed, a.tasks_finished), (2, 0, 0));
        assert!(a.replan_solved_us.median > 0.0);
        let b = replan(&setup).unwrap();
        assert_eq!((a.replans, a.motions, a.tmp_fail_why, a.safety), (b.replans, b.motions, b.tmp_fail_why, b.safety));
    }

    #[test]
    fn the_chain_fills_the_time_and_the_world_is_on_the_map_clock() {
        let setup = ReplanSetup { sim_s: 600.0, ..ReplanSetup::default() };
        let (cell, job, mut world) = replan_session(&setup).unwrap();
        assert_eq!(cell.robot_tasks.len(), job.tasks.len());
        assert_eq!(cell.robot_tasks[0].path.len(), 2 * setup.cycles_per_task);
        // Each task at the joints' top speeds is at most sim_s / (tasks - 1).
        let nominal: f64 = job.tasks.iter().map(|t| t.robot.as_ref().unwrap().time_s).sum();
        assert!(nominal >= setup.sim_s, "{nominal}");
        // Maps at k / 15 s, each due when its stamp is.
        let stamps: Vec<i64> = (0..100_000_000)
            .step_by(2_000_000)
            .filter_map(|t| match world.poll(t, 0) {
                Some(WorldInput::Map(m)) => Some(m.stamp_ns()),
                _ => None,
            })
            .collect();
        assert_eq!(stamps, [0, 66_666_667]);
    }
}
