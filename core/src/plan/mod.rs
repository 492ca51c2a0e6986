//! The trajectory planner of the flexible execution layer (paper Sec. VI-B1, Alg. 2).
//!
//! - [`srdf`]: the link pairs a SRDF declares unable to collide.
//! - [`collision`]: collision checking, in a one-way order: [`collision::primitive`] (the solid
//!   shapes of a scene) and [`collision::distance`] (sphere-to-primitive distances for many
//!   spheres at once, vectorised); `body_frames` (the joint frames of up to
//!   [`collision::LANES`] configurations at once, fixed links folded in); the checks:
//!   [`collision::scene`] (static obstacles from a MoveIt planning-scene YAML file),
//!   `self_collision` (the sphere pairs of links that may not touch) and [`collision::human`]
//!   (the human and occluded cells of the latest voxel map, kept out by the admissible
//!   distance `d_adm` of Eq. 1); and the checker, [`CollisionChecker::all_free`], one
//!   configuration per vector lane, as VAMP checks a motion.
//! - [`motion`]: certified edge checks: an accepted edge is collision-free along its whole
//!   length, not only at samples.
//! - [`planner`]: one query end to end (endpoint checks, planning, shortcutting, timings).
//! - `joint_space`: distances and interpolation of configurations, shared by the parts below.
//! - [`rrt`]: RRT-Connect in joint space; [`simplify`]: shortcutting; [`timing`]: the time
//!   parametrization that gives the `q_des(t)` the scaler consumes, rest-to-rest or blended
//!   through the waypoints ([`blend`]: the path with certified arcs at its corners;
//!   [`topp`]: TOPP-RA along it).
//! - [`alg2`]: Alg. 2 itself — plan on the static map, check a horizon of the trajectory
//!   against the dynamic map at each map update, replan and merge, tmpFail and Fail.
//! - [`mbm`]: the MotionBenchMaker problem files, for `hrc bench planner`.
//!
//! Conventions: configurations are joint vectors in the model's joint order (rad, m);
//! positions are in the model's base frame, which is the frame of the scene and of the voxel
//! map (the caller places them in one frame).
//!
//! `parry3d` works in `f32` with `glam` types while the robot models are `nalgebra` `f64`:
//! the conversion happens in one place, [`collision::scene::to_parry_pose`],
//! [`collision::scene::to_parry_point`]
//! and its structure-of-arrays form `to_parry_points`, when a scene is loaded (poses) and once
//! per sphere per configuration (centres). `f32` keeps about 0.1 um at 1 m, far below any
//! clearance that matters here.

pub mod alg2;
pub mod blend;
pub mod collision;
mod error;
pub(crate) mod joint_space;
pub mod mbm;
pub mod motion;
pub mod planner;
pub mod rrt;
pub mod simplify;
mod sin_cos;
pub mod srdf;
#[cfg(test)]
mod test_rng;
pub mod timing;
pub mod topp;

pub use alg2::{Alg2Config, Alg2Event, Blocked, MotionOutcome, Phase, TrajectoryPlanner};
pub use collision::human::HumanObstacles;
pub use collision::scene::Scene;
pub use collision::{CollisionChecker, Contact};
pub use error::PlanError;
pub use motion::{EdgeChecker, EdgeEnd, MIN_STEP_M};
pub use planner::{Fallback, Planned, Planner, PlannerConfig};
pub use rrt::{Budget, DynamicDomain, RrtConfig, RrtConnect, RrtOutcome, SAMPLED_M};
pub use simplify::{EdgeStatus, Shortcut, ShortcutConfig, shortcut, shortcut_lazily};
pub use srdf::AllowedPairs;
pub use timing::{Timing, time_parametrize};
