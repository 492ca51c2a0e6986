//! One planning query end to end: endpoint checks, RRT-Connect, shortcutting, with the time of
//! each phase.

use std::time::Instant;

use super::simplify::{Shortcut, ShortcutConfig};
use super::timing::{self, Blended};
use super::{CollisionChecker, EdgeChecker, PlanError, RrtConfig, RrtConnect, RrtOutcome, Timing};
use crate::scale::JointTrajectory;

#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    pub rrt: RrtConfig,
    /// Random shortcut attempts after planning.
    pub shortcut_attempts: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self { rrt: RrtConfig::default(), shortcut_attempts: 20 }
    }
}

/// The result of a query that had valid endpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The shortcut path, or `None` when none was found within the limits.
    pub path: Option<Vec<Vec<f64>>>,
    /// Waypoints RRT-Connect returned, before shortcutting.
    pub raw_waypoints: usize,
    pub samples: usize,
    pub timed_out: bool,
    /// What it took to certify the path, with sampled checks.
    pub fallback: Fallback,
    /// RRT-Connect, wall clock, us; when the certification of a path found with sampled checks
    /// failed, from the start of the query to the end of the certified run that replaced it.
    pub planning_us: f64,
    /// Shortcutting the path kept and certifying what is not certified of the result (see
    /// [`Planner::plan`]), wall clock, us.
    pub simplify_us: f64,
}

/// What a query with sampled checks ([`RrtConfig::sampled_m`]) did when what they kept failed
/// certification.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// Nothing: what was kept passed, or every check was certified.
    #[default]
    Unneeded,
    /// The path found was shortcut again by certified checks.
    Reshortcut,
    /// And since what that kept of the trees failed too, planned again by certified checks.
    Replanned,
}

/// A checker, an edge checker and the RRT-Connect buffers for one robot and scene.
///
/// # Example
///
/// The UR10e around a crate: a seeded query is planned, the path goes from the start to the
/// goal and is free when re-checked every millimetre; a goal inside the crate is refused,
/// named.
///
/// ```
/// use hrc_core::plan::{CollisionChecker, PlanError, Planner, PlannerConfig, RrtConfig, Scene};
/// use hrc_core::robot::UrModel;
///
/// // A 0.3 m crate around the UR10e's flange at q = 0.
/// let scene = Scene::parse(
///     "world:\n  collision_objects:\n    - id: crate\n      primitives: [{type: box, dimensions: [0.3, 0.3, 0.3]}]\n      primitive_poses: [{position: [-1.184, -0.291, 0.061], orientation: [0, 0, 0, 1]}]\n",
///     "crate.yaml",
/// )?;
/// let checker = CollisionChecker::new(UrModel::Ur10e.model(), scene, None);
/// let config = PlannerConfig { rrt: RrtConfig { seed: 7, ..RrtConfig::default() }, ..PlannerConfig::default() };
/// let mut planner = Planner::new(checker, config);
///
/// let start = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0];
/// let goal = [1.5, -1.2, 1.2, -1.57, -1.57, 0.0];
/// let planned = planner.plan(&start, &goal, false)?;
/// let path = planned.path.expect("solved");
/// assert_eq!((path[0].as_slice(), path[path.len() - 1].as_slice()), (&start[..], &goal[..]));
/// assert!(planner.path_is_free(&path, 1e-3, false));
///
/// let refused = planner.plan(&start, &[0.0; 6], false).unwrap_err();
/// assert!(matches!(refused, PlanError::InCollision { which: "goal", .. }), "{refused}");
/// assert!(refused.to_string().contains("\"crate\""), "{refused}");
/// # Ok::<(), PlanError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Planner {
    pub checker: CollisionChecker,
    pub edges: EdgeChecker,
    pub config: PlannerConfig,
    rrt: RrtConnect,
}

impl Planner {
    pub fn new(checker: CollisionChecker, config: PlannerConfig) -> Self {
        let edges = EdgeChecker::new(checker.model());
        Self { checker, edges, config, rrt: RrtConnect::new() }
    }

    /// Refuses a configuration outside the joint limits or in collision, naming what it hits.
    pub fn check_endpoint(&mut self, which: &'static str, q: &[f64], dynamic: bool) -> Result<(), PlanError> {
        self.checker.model().check_q(q).map_err(|source| PlanError::BadConfiguration { which, source })?;
        match self.checker.contact(q, dynamic) {
            Some(contact) => Err(PlanError::InCollision { which, contact: contact.to_string() }),
            None => Ok(()),
        }
    }

    /// Plans from `start` to `goal` on the static scene, or with the human too (`dynamic`).
    ///
    /// With sampled checks ([`RrtConfig::sampled_m`], the default), the path found is shortcut
    /// by the same checks and then only the edges kept are certified; when one fails, it is
    /// shortcut again by certified checks, and when what that keeps of the trees fails too, the
    /// query is run again with certified checks throughout, on what is left of the budget
    /// ([`Planned::fallback`]). So a returned path is certified either way.
    pub fn plan(&mut self, start: &[f64], goal: &[f64], dynamic: bool) -> Result<Planned, PlanError> {
        self.check_endpoint("goal", goal, dynamic)?;
        self.check_endpoint("start", start, dynamic)?;
        let began = Instant::now();
        let config = self.config.rrt.clone();
        let mut outcome = self.rrt.plan(&config, &mut self.checker, &mut self.edges, start, goal, dynamic);
        let mut certified = config.sampled_m.is_none();
        let mut fallback = Fallback::Unneeded;
        loop {
            let planning_us = began.elapsed().as_secs_f64() * 1e6;
            let (path, samples) = match outcome {
                RrtOutcome::Solved { path, samples } => (path, samples),
                RrtOutcome::Failed { samples, timed_out } => {
                    return Ok(Planned {
                        path: None,
                        raw_waypoints: 0,
                        samples,
                        timed_out,
                        fallback,
                        planning_us,
                        simplify_us: 0.0,
                    });
                }
            };
            let shortened = Instant::now();
            // By the growth's own checks first, then by certified ones, and only when what
            // that keeps of the trees fails too, planning again. Certified input and shortcuts
            // leave nothing to certify, so the replanning below runs at most once.
            let lazily = config.sampled_m.filter(|_| !certified).and_then(|m| self.shortcut_lazily(&path, m, dynamic));
            if lazily.is_none() && !certified {
                fallback = Fallback::Reshortcut;
            }
            let mut short = lazily.unwrap_or_else(|| self.shortcut(&path, certified, dynamic));
            if short.certify(&mut self.checker, &mut self.edges, dynamic).is_ok() {
                return Ok(Planned {
                    path: Some(short.path),
                    raw_waypoints: path.len(),
                    samples,
                    timed_out: false,
                    fallback,
                    planning_us,
                    simplify_us: shortened.elapsed().as_secs_f64() * 1e6,
                });
            }
            fallback = Fallback::Replanned;
            let everywhere_certified = RrtConfig {
                time_limit_s: config.time_limit_s - began.elapsed().as_secs_f64(),
                max_samples: config.max_samples.saturating_sub(samples),
                sampled_m: None,
                ..config.clone()
            };
            outcome =
                match self.rrt.plan(&everywhere_certified, &mut self.checker, &mut self.edges, start, goal, dynamic) {
                    RrtOutcome::Solved { path, samples: more } => RrtOutcome::Solved { path, samples: samples + more },
                    RrtOutcome::Failed { samples: more, timed_out } => {
                        RrtOutcome::Failed { samples: samples + more, timed_out }
                    }
                };
            certified = true;
        }
    }

    fn shortcut_config(&self, sampled_m: Option<f64>) -> ShortcutConfig {
        ShortcutConfig { attempts: self.config.shortcut_attempts, seed: self.config.rrt.seed, sampled_m }
    }

    fn shortcut(&mut self, path: &[Vec<f64>], certified: bool, dynamic: bool) -> Shortcut {
        let config = self.shortcut_config(None);
        super::shortcut(path, certified, &config, &mut self.checker, &mut self.edges, dynamic)
    }

    fn shortcut_lazily(&mut self, path: &[Vec<f64>], sampled_m: f64, dynamic: bool) -> Option<Shortcut> {
        let config = self.shortcut_config(Some(sampled_m));
        super::shortcut_lazily(path, &config, &mut self.checker, &mut self.edges, dynamic)
    }

    /// `q_des(t)` along a planned `path` from `t = 0`, timed as `how` says (blends are
    /// certified on the static scene, or with the human too if `dynamic`); `None` when the
    /// path does not move.
    pub fn time(&mut self, path: &[Vec<f64>], how: Timing, dynamic: bool) -> Option<JointTrajectory> {
        match how {
            Timing::RestToRest => timing::time_parametrize(self.checker.model(), path),
            Timing::Blended => self.time_blended(path, dynamic).map(|b| b.trajectory),
        }
    }

    /// `path` timed through its waypoints without stopping ([`timing::blended`]): arcs at the
    /// corners certified against the static scene, or with the human too if `dynamic`, and
    /// TOPP-RA at the model's limits; `None` when the path does not move. The one entry point
    /// to blended timing, for `hrc plan`, `hrc bench planner` and Alg. 2 alike.
    pub fn time_blended(&mut self, path: &[Vec<f64>], dynamic: bool) -> Option<Blended> {
        timing::blended(&mut self.checker, &mut self.edges, path, dynamic)
    }

    /// Whether every edge of `path` is free when sampled at `resolution_m`, without
    /// certification: an independent re-check of a planned path.
    pub fn path_is_free(&mut self, path: &[Vec<f64>], resolution_m: f64, dynamic: bool) -> bool {
        path.first().is_some_and(|q| self.checker.is_free(q, dynamic))
            && path.windows(2).all(|w| self.edges.samples_free(&mut self.checker, &w[0], &w[1], dynamic, resolution_m))
    }

    /// Whether `trajectory` is free at configurations about `resolution_m` of sphere travel
    /// apart (at most that plus the travel of one evaluation step, a quarter of a knot
    /// interval) and at its ends, without certification: an independent re-check of a timed
    /// trajectory.
    pub fn trajectory_is_free(&mut self, trajectory: &JointTrajectory, resolution_m: f64, dynamic: bool) -> bool {
        let dof = trajectory.dof();
        let (mut q, mut prev) = (vec![0.0; dof], vec![0.0; dof]);
        trajectory.eval(trajectory.start_s(), &mut prev, &mut [], &mut []);
        if !self.checker.is_free(&prev, dynamic) {
            return false;
        }
        let n = ((trajectory.duration_s() * timing::KNOT_RATE_HZ * 4.0).ceil() as usize).max(1);
        let mut since = 0.0;
        for i in 1..=n {
            trajectory.eval(
                trajectory.start_s() + trajectory.duration_s() * i as f64 / n as f64,
                &mut q,
                &mut [],
                &mut [],
            );
            since += self.edges.travel_m(&prev, &q);
            std::mem::swap(&mut prev, &mut q);
            if (since >= resolution_m || i == n) && !self.checker.is_free(&prev, dynamic) {
                return false;
            }
            if since >= resolution_m {
                since = 0.0;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Translation3};
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::plan::Scene;
    use crate::robot::UrModel;

    #[test]
    fn planned_paths_are_free_when_sampled_at_one_millimetre() {
        let model = UrModel::Ur10e.model();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let mut solved = 0;
        for case in 0..12 {
            let mut scene = Scene::default();
            for k in 0..6 {
                // Thin plates around the robot, none through its fixed base.
                let (r, phi) = (rng.random_range(0.5..1.1), rng.random_range(-3.1..3.1f64));
                let at = Translation3::new(r * phi.cos(), r * phi.sin(), rng.random_range(-0.2..1.2));
                let rot = crate::plan::test_rng::rotation(&mut rng);
                scene.push_box(
                    format!("b{k}"),
                    [rng.random_range(0.05..0.5), rng.random_range(0.05..0.5), 0.01],
                    &Isometry3::from_parts(at, rot),
                );
            }
            let mut planner = Planner::new(
                CollisionChecker::new(model.clone(), scene, None),
                PlannerConfig {
                    rrt: RrtConfig { seed: case, max_samples: 3000, time_limit_s: 10.0, ..RrtConfig::default() },
                    ..PlannerConfig::default()
                },
            );
            let free_q = |rng: &mut rand_chacha::ChaCha8Rng, planner: &mut Planner| {
                (0..10_000)
                    .map(|_| (0..6).map(|_| rng.random_range(-3.0..3.0)).collect::<Vec<f64>>())
                    .find(|q| planner.checker.is_free(q, false))
                    .expect("a free configuration")
            };
            let (a, b) = (free_q(&mut rng, &mut planner), free_q(&mut rng, &mut planner));
            let planned = planner.plan(&a, &b, false).unwrap();
            if let Some(path) = planned.path {
                solved += 1;
                assert_eq!(path.first(), Some(&a));
                assert_eq!(path.last(), Some(&b));
                assert!(planner.path_is_free(&path, 0.001, false), "case {case}");
            }
        }
        assert!(solved >= 8, "{solved} of 12 solved");
    }

    /// Over many seeded random problems on the MotionBenchMaker UR5 (its model and SRDF,
    /// random boxes, cylinders and balls, some plates 2 mm thin), the planner with sampled
    /// checks while growing (at 0.1 m, as `hrc bench planner` runs it) returns only paths
    /// whose every edge the certified check accepts and which are free sampled every
    /// millimetre: certification of the found path, not the sampled pre-filter, is what makes
    /// a path valid. The pre-filter alone would not do: on the same scenes it accepts edges
    /// that collide when sampled every millimetre.
    #[test]
    fn sampled_planning_returns_only_paths_the_certified_check_accepts() {
        use parry3d::math::Vector;
        use parry3d::shape::{Ball, Cuboid, Cylinder};

        use crate::plan::collision::primitive::Primitive;

        let (_, model, allowed) = crate::plan::mbm::bundled();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x13);
        let (mut solved, mut prefilter_misses) = (0, 0);
        let problems = 40;
        for case in 0..problems {
            let mut scene = Scene::default();
            for k in 0..rng.random_range(3..8) {
                // Around the shoulder, which stands 1 m above the base frame's origin.
                let (r, phi) = (rng.random_range(0.5..0.9), rng.random_range(-3.1..3.1f64));
                let at = Translation3::new(r * phi.cos(), r * phi.sin(), rng.random_range(0.5..1.6));
                let rot = crate::plan::test_rng::rotation(&mut rng);
                let mut size = || rng.random_range(0.03..0.25f32);
                let primitive = match k % 4 {
                    0 => Primitive::Box(Cuboid::new(Vector::new(size(), size(), 0.001))),
                    1 => Primitive::Box(Cuboid::new(Vector::new(size(), size(), size()))),
                    2 => Primitive::Cylinder(Cylinder::new(size(), size() / 2.0)),
                    _ => Primitive::Sphere(Ball::new(size() / 2.0)),
                };
                scene.push(format!("o{k}"), primitive, &Isometry3::from_parts(at, rot));
            }
            let mut planner = Planner::new(
                CollisionChecker::new(model.clone(), scene, Some(&allowed)),
                PlannerConfig {
                    rrt: RrtConfig {
                        seed: case,
                        max_samples: 1500,
                        time_limit_s: f64::INFINITY,
                        sampled_m: Some(0.1),
                        ..RrtConfig::default()
                    },
                    ..PlannerConfig::default()
                },
            );
            let limits: Vec<(f64, f64)> = model.joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect();
            let mut free_q = |planner: &mut Planner| {
                (0..10_000)
                    .map(|_| limits.iter().map(|&(lo, hi)| rng.random_range(lo..hi)).collect::<Vec<f64>>())
                    .find(|q| planner.checker.is_free(q, false))
                    .expect("a free configuration")
            };
            let (a, b) = (free_q(&mut planner), free_q(&mut planner));
            for _ in 0..100 {
                let c: Vec<f64> = a.iter().map(|x| x + rng.random_range(-1.5..1.5)).collect();
                let sampled = planner.edges.samples_free(&mut planner.checker, &a, &c, false, 0.1);
                prefilter_misses +=
                    usize::from(sampled && !planner.edges.samples_free(&mut planner.checker, &a, &c, false, 0.001));
            }
            if let Some(path) = planner.plan(&a, &b, false).unwrap().path {
                solved += 1;
                assert_eq!((path.first(), path.last()), (Some(&a), Some(&b)));
                for w in path.windows(2) {
                    assert!(planner.edges.is_free(&mut planner.checker, &w[0], &w[1], false), "case {case}");
                }
                assert!(planner.path_is_free(&path, 0.001, false), "case {case}");
            }
        }
        assert!(solved >= problems * 3 / 4, "{solved} of {problems} solved");
        assert!(prefilter_misses > 0, "the scenes should defeat the sampled pre-filter on some edge");
    }
}
