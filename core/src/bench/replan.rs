//! `hrc bench replan`: Alg. 2 in a UR10e cell with a table and a machine, and a seeded human
//! walking across the robot's path.

use std::time::Instant;

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::Percentiles;
use crate::plan::joint_space::max_abs_diff;
use crate::plan::{
    Alg2Config, Alg2Event, Blocked, CollisionChecker, HumanObstacles, Phase, Planner, PlannerConfig, RrtConfig, Scene,
    TrajectoryPlanner,
};
use crate::robot::{Kinematics, RobotModel, UrModel};
use crate::safety::{Cell, CellState, GridGeometry, HumanSide, Label, VoxelGrid};

/// The workload.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplanSetup {
    pub sim_s: f64,
    pub map_rate_hz: f64,
    pub control_rate_hz: f64,
    pub horizon_steps: usize,
    pub step_s: f64,
    pub d_adm_m: f64,
    pub human_max_speed_mps: f64,
    pub seed: u64,
}

impl Default for ReplanSetup {
    fn default() -> Self {
        Self {
            sim_s: 600.0,
            map_rate_hz: 15.0,
            control_rate_hz: 500.0,
            horizon_steps: 20,
            step_s: 0.05,
            d_adm_m: 0.1,
            human_max_speed_mps: 2.0,
            seed: 1,
        }
    }
}

/// What `hrc bench replan` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplanBench {
    pub setup: ReplanSetup,
    pub maps: usize,
    pub motions_started: usize,
    pub motions_completed: usize,
    /// Motions whose start was refused or found no path on the static cell.
    pub motions_failed: usize,
    /// Collisions found in the horizon and replanned (successful or not).
    pub replans: usize,
    /// Wall time of every replan, us, successful or not (a replan whose goal or start is
    /// already within d_adm of the human fails at once).
    pub replan_us: Percentiles,
    /// Replans that found a way around the human, and their times.
    pub replans_solved: usize,
    pub replan_solved_us: Percentiles,
    pub tmp_fails: usize,
    /// Why the failed replans failed: the goal within d_adm of the human, `q_free` within it
    /// (the human came at the robot faster than the horizon), or no path within the limit.
    pub blocked_goal: usize,
    pub blocked_start: usize,
    pub no_path: usize,
    pub retries: usize,
    pub retries_solved: usize,
    pub hard_brakes: usize,
    /// Largest jump between the old and the merged trajectory at a junction: position (rad),
    /// velocity (rad/s), acceleration (rad/s^2).
    pub junction_jump: [f64; 3],
    /// Largest change between two control ticks of the commanded position (rad) and velocity
    /// (rad/s) over the whole run, next to what the joint limits allow in one tick.
    pub max_tick_position_step_rad: f64,
    pub max_tick_velocity_step_radps: f64,
    pub tick_position_step_limit_rad: f64,
    /// Whether every merge kept position, velocity and acceleration continuous (junction jumps
    /// below 1e-9).
    pub continuous: bool,
    /// Time to turn each map into human obstacles, us (not part of the replan times).
    pub map_us: Percentiles,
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

/// A human, 1.8 m tall, radius 0.25 m, walking between seeded waypoints at up to the
/// setup's speed, sometimes standing still.
struct Walker {
    at: [f64; 2],
    to: [f64; 2],
    speed_mps: f64,
    wait_s: f64,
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
            // Along the gap between table and machine, which the robot's path crosses.
            self.to = [rng.random_range(0.65..1.3), rng.random_range(-0.1..0.05)];
            self.speed_mps = rng.random_range(0.3..max_speed);
            self.wait_s = if rng.random_bool(0.3) { rng.random_range(0.0..2.0) } else { 0.0 };
        } else {
            self.at = [self.at[0] + d[0] / len * step, self.at[1] + d[1] / len * step];
        }
    }

    fn map(&self, geometry: GridGeometry, stamp_ns: i64) -> VoxelGrid {
        // The geometry is fixed and valid: filling it cannot fail.
        let mut grid =
            VoxelGrid::filled(stamp_ns, "base", geometry, Cell::FREE).unwrap_or_else(|e| unreachable!("{e}"));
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

/// Runs the cell for `setup.sim_s` simulated seconds: the robot goes back and forth between a
/// pick over the table and a place in front of the machine, each motion planned by Alg. 2 on the
/// static cell and executed at its nominal timing (the scaler is not in the loop), while the
/// human's maps arrive at `map_rate_hz`. Replan times are wall-clock.
pub fn replan(setup: &ReplanSetup) -> ReplanBench {
    let model: RobotModel = UrModel::Ur10e.model();
    let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
    let mut checker = CollisionChecker::new(model.clone(), replan_cell(), None);
    let mut kin = Kinematics::new(&model);
    let pick = config_near(&mut checker, &mut kin, &mut rng, [0.55, 0.5, 0.1], [0.95, 0.85, 0.4]);
    let place = config_near(&mut checker, &mut kin, &mut rng, [0.4, -0.7, 0.0], [0.8, -0.55, 0.4]);
    let goals = [pick, place];
    let config = PlannerConfig {
        rrt: RrtConfig { seed: setup.seed, time_limit_s: 0.5, ..RrtConfig::default() },
        ..PlannerConfig::default()
    };
    let planner = Planner::new(checker, config);
    let alg2 = Alg2Config { horizon_steps: setup.horizon_steps, step_s: setup.step_s, ..Alg2Config::default() };
    let geometry = GridGeometry { origin_m: Point3::new(-2.0, -2.0, -0.95), resolution_m: 0.05, size: [80, 80, 56] };
    let mut walker = Walker { at: [1.8, 0.0], to: [0.8, 0.0], speed_mps: setup.human_max_speed_mps, wait_s: 0.0 };

    let dt = 1.0 / setup.control_rate_hz;
    // A map whenever the map clock ticks over: exactly `map_rate_hz` on average.
    let map_index = |tick: usize| (tick as f64 * setup.map_rate_hz / setup.control_rate_hz).floor() as i64;
    let ticks = (setup.sim_s * setup.control_rate_hz).round() as usize;
    let mut q = goals[1].clone();
    let mut next_goal = 0;
    let mut current: Option<(TrajectoryPlanner, f64)> = None;
    let (mut replan_us, mut solved_us, mut map_us) = (Vec::new(), Vec::new(), Vec::new());
    let mut out = ReplanBench {
        setup: setup.clone(),
        maps: 0,
        motions_started: 0,
        motions_completed: 0,
        motions_failed: 0,
        replans: 0,
        replan_us: Percentiles::of(&mut []),
        replans_solved: 0,
        replan_solved_us: Percentiles::of(&mut []),
        tmp_fails: 0,
        blocked_goal: 0,
        blocked_start: 0,
        no_path: 0,
        retries: 0,
        retries_solved: 0,
        hard_brakes: 0,
        junction_jump: [0.0; 3],
        max_tick_position_step_rad: 0.0,
        max_tick_velocity_step_radps: 0.0,
        tick_position_step_limit_rad: model.joints.iter().map(|j| j.limits.velocity * dt).fold(0.0, f64::max),
        continuous: true,
        map_us: Percentiles::of(&mut []),
    };
    let (mut qd, mut vd, mut ad) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
    let mut prev: Option<(Vec<f64>, Vec<f64>)> = None;
    let fold = |out: &mut ReplanBench, alg: &TrajectoryPlanner| {
        let st = alg.stats();
        out.hard_brakes += st.hard_brakes;
        for (o, j) in out.junction_jump.iter_mut().zip(st.junction_jump) {
            *o = o.max(j);
        }
    };
    for tick in 0..ticks {
        let now = tick as f64 * dt;
        walker.step(&mut rng, dt, setup.human_max_speed_mps);
        if current.is_none() {
            let goal = goals[next_goal].clone();
            next_goal = (next_goal + 1) % goals.len();
            out.motions_started += 1;
            // The goals were drawn free and the robot only stops at free configurations.
            match TrajectoryPlanner::start(planner.clone(), alg2.clone(), &q, &goal) {
                Ok(alg) if alg.phase() == Phase::Executing => current = Some((alg, 0.0)),
                _ => {
                    out.motions_failed += 1;
                    continue;
                }
            }
        }
        let Some((alg, s)) = current.as_mut() else { continue };
        if tick == 0 || map_index(tick) > map_index(tick - 1) {
            let began = Instant::now();
            let grid = walker.map(geometry, (now * 1e9) as i64);
            let human = HumanObstacles::from_grid(&grid, HumanSide::default(), setup.d_adm_m);
            map_us.push(began.elapsed().as_secs_f64() * 1e6);
            out.maps += 1;
            let event = match alg.on_map(now, *s, human) {
                Alg2Event::Clear => alg.on_tick(now, *s),
                event => event,
            };
            match event {
                Alg2Event::Replanned { planning_us, .. } => {
                    replan_us.push(planning_us);
                    solved_us.push(planning_us);
                }
                Alg2Event::TmpFail { planning_us, why, .. } => {
                    replan_us.push(planning_us);
                    *match why {
                        Blocked::Goal => &mut out.blocked_goal,
                        Blocked::Start => &mut out.blocked_start,
                        Blocked::NoPath | Blocked::Refused(_) => &mut out.no_path,
                    } += 1;
                }
                Alg2Event::Retried { solved, .. } => {
                    out.retries += 1;
                    out.retries_solved += usize::from(solved);
                }
                Alg2Event::Finished => {
                    out.motions_completed += 1;
                    fold(&mut out, alg);
                    current = None;
                    continue;
                }
                Alg2Event::Clear => {}
            }
        }
        let Some(traj) = alg.trajectory() else { continue };
        *s = (*s + dt).min(traj.end_s());
        traj.eval(*s, &mut qd, &mut vd, &mut ad);
        if let Some((pq, pv)) = &prev {
            out.max_tick_position_step_rad = out.max_tick_position_step_rad.max(max_abs_diff(&qd, pq));
            out.max_tick_velocity_step_radps = out.max_tick_velocity_step_radps.max(max_abs_diff(&vd, pv));
        }
        prev = Some((qd.clone(), vd.clone()));
        q.clone_from(&qd);
    }
    if let Some((alg, _)) = &current {
        fold(&mut out, alg);
    }
    out.continuous = out.junction_jump.iter().all(|j| *j < 1e-9);
    out.replans = replan_us.len();
    out.replans_solved = solved_us.len();
    out.tmp_fails = out.blocked_goal + out.blocked_start + out.no_path;
    out.replan_us = Percentiles::of(&mut replan_us);
    out.replan_solved_us = Percentiles::of(&mut solved_us);
    out.map_us = Percentiles::of(&mut map_us);
    out
}
