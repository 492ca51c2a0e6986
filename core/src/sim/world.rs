//! The simulated cell behind [`World`]: the operator walks and works, the cameras ray-cast the
//! cell at the sensing rate, and their maps are fused by the safety layer's rules.

use std::collections::{BTreeMap, VecDeque};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::camera::{Camera, solid_cells};
use super::human::{Human, Place};
use super::rays::RayScene;
use super::scenario::Scenario;
use crate::bag::Problem;
use crate::replay::{Cell, World, WorldInput};
use crate::safety::{Capsule, SafetyError, fuse};

/// The simulated world of a scenario.
#[derive(Debug)]
pub struct SimulatedWorld {
    cameras: Vec<Camera>,
    solid: Vec<usize>,
    scene: RayScene,
    human: Human,
    task_places: BTreeMap<String, Place>,
    period_ns: i64,
    next_frame_ns: i64,
    sensor_maps: bool,
    rng: ChaCha8Rng,
    /// Maps acquired and not yet delivered, in stamp order.
    out: VecDeque<WorldInput>,
    finished: bool,
    rays_cast: u64,
}

/// The recording's clock starts here, ns: 1 s, not 0, because a zero header stamp reads as
/// "not stamped" (and falls back to the log time) in many tools, hrc's own reader among them.
pub const START_NS: i64 = 1_000_000_000;

impl SimulatedWorld {
    pub fn new(scenario: &Scenario, cell: &Cell) -> Self {
        let scene = RayScene::new(&cell.scene, &cell.base_in_cell, &scenario.static_boxes);
        let solid = solid_cells(&scene, &scenario.grid);
        Self {
            cameras: scenario.cameras.iter().map(|c| Camera::new(c.clone(), &scenario.grid, &scene)).collect(),
            solid,
            scene,
            human: Human::new(scenario.size, scenario.gait, scenario.rest.clone(), scenario.interventions.clone()),
            task_places: scenario.task_places.clone(),
            period_ns: (1e9 / scenario.rate_hz).round() as i64,
            next_frame_ns: START_NS,
            sensor_maps: scenario.sensor_maps,
            rng: ChaCha8Rng::seed_from_u64(scenario.seed),
            out: VecDeque::new(),
            finished: false,
            rays_cast: 0,
        }
    }

    /// Rays cast so far, over all cameras.
    pub fn rays_cast(&self) -> u64 {
        self.rays_cast
    }

    /// Every camera's map of the cell now, and their fusion.
    fn acquire(&mut self, now_ns: i64) -> Result<(), SafetyError> {
        self.scene.set_human(&self.human.capsules());
        let mut maps = Vec::with_capacity(self.cameras.len());
        for camera in &mut self.cameras {
            maps.push(camera.capture(&self.scene, &self.solid, now_ns, &mut self.rng)?);
            self.rays_cast += camera.ray_count() as u64;
        }
        self.out.push_back(WorldInput::Map(fuse(&maps, 0)?));
        if self.sensor_maps {
            self.out.extend(maps.into_iter().enumerate().map(|(sensor, map)| WorldInput::SensorMap { sensor, map }));
        }
        Ok(())
    }
}

impl World for SimulatedWorld {
    fn start_ns(&self) -> i64 {
        START_NS
    }

    fn wants_robot(&self, now_ns: i64) -> bool {
        now_ns >= self.next_frame_ns
    }

    fn see_robot(&mut self, _now_ns: i64, spheres: &[Capsule]) {
        self.scene.set_robot(spheres);
    }

    fn poll(&mut self, now_ns: i64, latency_ns: i64) -> Option<WorldInput> {
        // The scenario's times count from the start.
        if self.human.advance(now_ns - START_NS) {
            self.finished = true;
        }
        if now_ns >= self.next_frame_ns {
            self.next_frame_ns += self.period_ns;
            if let Err(e) = self.acquire(now_ns) {
                // Cannot happen with a checked grid; were it to, the map is lost and the
                // watchdog stops the robot.
                self.out.push_back(WorldInput::BadMap { stamp_ns: now_ns, reason: crate::error_chain(&e) });
            }
        }
        let due = |i: &WorldInput| i.stamp_ns() + latency_ns <= now_ns;
        if self.out.front().is_some_and(due) { self.out.pop_front() } else { None }
    }

    fn exhausted(&self) -> bool {
        false
    }

    /// A simulated cell has no damaged input.
    fn problems(&self) -> Vec<Problem> {
        Vec::new()
    }

    fn human_assigned(&mut self, _now_ns: i64, task: &str, work_s: f64) -> bool {
        // Scenario::check_job made sure every human task has a place; one added at run time
        // (a recovery) is done where the human stands.
        let place = self.task_places.get(task).cloned().unwrap_or_else(|| {
            let at = self.human.at_m();
            Place { xy_m: at, face_m: None, reach_m: None }
        });
        self.finished = false;
        self.human.assign(place, (work_s * 1e9).round() as i64);
        true
    }

    fn human_finished(&mut self, _now_ns: i64) -> bool {
        std::mem::take(&mut self.finished)
    }

    fn human_stopped(&mut self, _now_ns: i64) {
        self.human.stop_work();
        self.finished = false;
    }
}
