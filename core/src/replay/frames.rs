//! The one place where the cell frame and the robot's base frame meet.
//!
//! Voxel maps, distances and `n_RH` from the safety layer are in the cell frame; robot
//! configurations, kinematics, the planning scene and the scaler's Jacobians are in the base
//! frame. [`CellFrame`] holds the base's pose in the cell and does every conversion between
//! them, so that a cell with a rotated, offset base gives the same figures as the same cell
//! expressed with the base at the origin.

use nalgebra::{Isometry3, Vector3};

use crate::plan::HumanObstacles;
use crate::robot::{Kinematics, RobotModel};
use crate::safety::{Capsule, HumanSide, SafetyState, VoxelGrid};
use crate::scale::SafetyInput;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellFrame {
    base_in_cell: Isometry3<f64>,
}

impl CellFrame {
    /// The robot's base frame has the pose `base_in_cell` in the cell frame.
    pub fn new(base_in_cell: Isometry3<f64>) -> Self {
        Self { base_in_cell }
    }

    pub fn base_in_cell(&self) -> &Isometry3<f64> {
        &self.base_in_cell
    }

    /// A direction of the cell frame (`n_RH`) in the base frame.
    pub fn direction_in_base(&self, n_cell: &Vector3<f64>) -> Vector3<f64> {
        self.base_in_cell.rotation.inverse_transform_vector(n_cell)
    }

    /// What the scaler receives from a safety state: `n_RH` in the base frame.
    pub fn safety_input(&self, state: &SafetyState) -> SafetyInput {
        SafetyInput { v_max_mps: state.v_max_mps, n_rh: self.direction_in_base(&state.n_rh), stop: state.stop }
    }

    /// The robot's spheres at the configuration `kin` was last updated at, in the cell frame:
    /// the robot side of the safety layer's distance.
    pub fn robot_spheres(&self, model: &RobotModel, kin: &Kinematics, out: &mut Vec<Capsule>) {
        out.clear();
        out.extend(
            model
                .spheres()
                .map(|(link, s)| Capsule::sphere(self.base_in_cell * (kin.pose(link) * s.centre_m), s.radius_m)),
        );
    }

    /// The human side of a map (cell frame) as obstacles for the planner, which queries them
    /// in the base frame.
    pub fn human_obstacles(&self, map: &VoxelGrid, side: HumanSide, d_adm_m: f64) -> HumanObstacles {
        HumanObstacles::from_grid(map, side, d_adm_m).seen_from(&self.base_in_cell)
    }
}
