//! Trajectory scaling at the robot rate (paper Alg. 3, Eq. 17-20).
//!
//! The scaler follows a planned path as fast as the safety layer allows: each tick it reads
//! the newest safety state and the robot state, solves Eq. 17 for the scaling `alpha` of the
//! path velocity, commands `q_dot_cmd = q'(s) s_dot alpha` (Eq. 18) and advances the path
//! parameter `s += s_dot alpha T` (Eq. 19). The path itself never changes, so a collision-free
//! plan stays collision-free whatever the human does.

mod eq17;
mod filter;
mod rate_cap;
mod scaler;
mod trajectory;

pub use eq17::{Problem, Row, Solution, solve, solve_reference};
pub use filter::LowPass;
pub use rate_cap::RateCap;
pub use scaler::{Eq17Solver, SafetyInput, Scaler, ScalerConfig, ScalerStats, TickReport};
pub use trajectory::{JointTrajectory, Knot, PathVelocity, TrajectoryError};
