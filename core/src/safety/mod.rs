//! The safety layer (paper Sec. V): from voxel maps of the cell to the speed bound the
//! execution layer must respect.
//!
//! The data flow of one map, as [`SafetyMonitor`] runs it:
//!
//! 1. [`VoxelGrid`]: one sensor's or the fused map (`hrc_msgs/msg/VoxelGrid`), validated on
//!    construction; several synchronized maps are merged by [`fuse`].
//! 2. [`DistanceQuery`]: the closest human and robot points and the direction `n_RH` (Eq. 4).
//!    Occluded cells count as human by default (the paper's conservative choice).
//! 3. [`SsmParams`]: the protective separation distance (Eq. 5, 12-14) and the speed bound
//!    `v_max` (Eq. 15).
//! 4. [`ForbiddenZone`]: an intrusion requests a safety-rated monitored stop (Sec. V-A3).
//! 5. [`SafetyState`]: what the execution layer receives (`hrc_msgs/msg/SafetyState`); the
//!    watchdog turns a stale, missing or malformed map into a stop, and a NaN or an overflow
//!    anywhere on the way (the robot's geometry, the closest pair, Eq. 15) is a stop too.

mod distance;
mod error;
mod fusion;
mod monitor;
mod ssm;
mod voxel;
mod zones;

pub(crate) use distance::human_cells;
pub use distance::{Capsule, ClosestPair, DistanceQuery, Proximity, RobotSide};
pub use error::SafetyError;
pub use fusion::fuse;
pub use monitor::{SafetyConfig, SafetyMonitor, SafetyState, StopCause};
pub use ssm::SsmParams;
pub use voxel::{Cell, CellState, GridGeometry, Label, VoxelGrid};
pub use zones::{ForbiddenZone, ZoneIntrusion, find_intrusion};

/// Which cells stand for the human in distance queries and zone checks.
///
/// Human-labelled occupied cells always count. Occluded cells (seen by no sensor) count too
/// unless `include_occluded` is false: a body part may hide there, so the paper treats them as
/// possible collision zones, and so does the default. Occluded cells labelled robot are the
/// shadow the robot casts on the sensors; they count unless `include_robot_shadow` is false,
/// which is right only when the robot side of the distance is a model of the robot (a replay
/// measures from the simulated robot, whose shadow in a logged map belongs to the recorded one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct HumanSide {
    /// Count occluded cells as human. Default: true.
    pub include_occluded: bool,
    /// With `include_occluded`, count the occluded cells labelled robot too. Default: true.
    pub include_robot_shadow: bool,
}

impl Default for HumanSide {
    fn default() -> Self {
        Self { include_occluded: true, include_robot_shadow: true }
    }
}

impl HumanSide {
    /// Whether a cell belongs to the human side.
    #[inline]
    pub fn contains(self, cell: Cell) -> bool {
        match cell.state() {
            CellState::Free => false,
            CellState::Occupied => cell.label() == Label::Human,
            CellState::Occluded => match cell.label() {
                Label::Human => true,
                Label::Robot => self.include_occluded && self.include_robot_shadow,
                _ => self.include_occluded,
            },
        }
    }
}
