//! Synthetic sessions with known geometry: a UR arm waving between two poses while a human
//! walks towards it and back, recorded as a log of the bag format (`/rs4/voxels` with human,
//! robot and static cells at the map rate, `/joint_states` at the robot rate).
//!
//! Deterministic: the same settings give the same bytes.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};

use super::record::grid_message;
use crate::bag::msg::{Header, JointState, Time};
use crate::bag::{BagError, BagWriter, WriteSettings, topics};
use crate::robot::{Kinematics, RobotModel};
use crate::safety::{Cell, CellState, GridGeometry, Label, SafetyError, VoxelGrid};

/// What to synthesise.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    pub duration_s: f64,
    pub joint_rate_hz: f64,
    pub map_rate_hz: f64,
    /// The monitored volume: min corner, cells, cell side.
    pub origin_m: [f64; 3],
    pub size: [u32; 3],
    pub resolution_m: f64,
    /// The arm's base in the cell frame.
    pub base_m: [f64; 3],
    /// The human walks along x between these distances from the base, m.
    pub human_far_m: f64,
    pub human_near_m: f64,
    /// Amplitude of the arm's waving, rad.
    pub amplitude_rad: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            duration_s: 20.0,
            joint_rate_hz: 500.0,
            map_rate_hz: 15.0,
            origin_m: [-2.0, -2.0, 0.0],
            size: [80, 80, 40],
            resolution_m: 0.05,
            base_m: [0.0, 0.0, 0.0],
            human_far_m: 3.5,
            human_near_m: 1.2,
            amplitude_rad: 0.6,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SynthReport {
    pub maps: u64,
    pub joint_states: u64,
}

const Q0: [f64; 6] = [0.0, -1.3, 1.2, -1.4, -1.57, 0.0];

/// The arm's configuration and joint speeds at `t` s: a slow wave of every joint.
pub fn arm_at(config: &SynthConfig, dof: usize, t: f64) -> (Vec<f64>, Vec<f64>) {
    let w = 2.0 * std::f64::consts::PI / 6.0;
    let q =
        (0..dof).map(|j| Q0.get(j).copied().unwrap_or(0.0) + config.amplitude_rad * (w * t + j as f64).sin()).collect();
    let qd = (0..dof).map(|j| config.amplitude_rad * w * (w * t + j as f64).cos()).collect();
    (q, qd)
}

/// The human's distance from the base along x at `t` s: walking in and out over 10 s.
pub fn human_x_at(config: &SynthConfig, t: f64) -> f64 {
    let phase = (t / 10.0).fract();
    let tri = if phase < 0.5 { 2.0 * phase } else { 2.0 - 2.0 * phase };
    config.human_far_m + (config.human_near_m - config.human_far_m) * tri
}

/// What stops a synthetic session from being written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The monitored volume of the settings is not a valid grid.
    #[error("{path}: writing failed")]
    Grid {
        path: String,
        #[source]
        source: SafetyError,
    },
}

impl crate::Kind for SynthError {
    fn kind(&self) -> crate::ErrorKind {
        match self {
            Self::Bag(e) => crate::Kind::kind(e),
            Self::Grid { .. } => crate::ErrorKind::Input,
        }
    }
}

/// Writes a synthetic session to `path`.
pub fn write_session(path: &Path, model: &RobotModel, config: &SynthConfig) -> Result<SynthReport, SynthError> {
    let mut w = BagWriter::create(path, WriteSettings::default())?;
    let geometry =
        GridGeometry { origin_m: Point3::from(config.origin_m), resolution_m: config.resolution_m, size: config.size };
    let base = Isometry3::translation(config.base_m[0], config.base_m[1], config.base_m[2]);
    let mut kin = Kinematics::new(model);
    let names: Vec<String> = model.joint_names().map(str::to_owned).collect();
    let (mut maps, mut joints) = (0u64, 0u64);
    let n_joint = (config.duration_s * config.joint_rate_hz).round() as u64;
    let map_every = (config.joint_rate_hz / config.map_rate_hz).round().max(1.0) as u64;
    let static_cell = Cell::new(CellState::Occupied, Label::Static);
    let human_cell = Cell::new(CellState::Occupied, Label::Human);
    let robot_cell = Cell::new(CellState::Occupied, Label::Robot);
    for k in 0..n_joint {
        let t = k as f64 / config.joint_rate_hz;
        let t_ns = (t * 1e9).round() as i64;
        let (q, qd) = arm_at(config, model.dof(), t);
        if k % map_every == 0 {
            let mut grid = VoxelGrid::filled(t_ns, "cell", geometry, Cell::FREE)
                .map_err(|source| SynthError::Grid { path: path.display().to_string(), source })?;
            // The floor.
            grid.fill_box(&Point3::new(-10.0, -10.0, -1.0), &Point3::new(10.0, 10.0, 0.05), static_cell);
            let hx = config.base_m[0] + human_x_at(config, t);
            grid.fill_box(&Point3::new(hx - 0.15, -0.25, 0.05), &Point3::new(hx + 0.15, 0.25, 1.8), human_cell);
            kin.update(model, &q);
            for (link, s) in model.spheres() {
                let c = base * (kin.pose(link) * s.centre_m);
                let r = Vector3::repeat(s.radius_m);
                if let Some((lo, hi)) = grid.index_range(&(c - r), &(c + r)) {
                    for z in lo[2]..=hi[2] {
                        for y in lo[1]..=hi[1] {
                            for x in lo[0]..=hi[0] {
                                if (geometry.centre_m([x, y, z]) - c).norm() <= s.radius_m {
                                    grid.set([x, y, z], robot_cell);
                                }
                            }
                        }
                    }
                }
            }
            w.write(topics::FUSED_MAP, t_ns as u64, &grid_message(&grid))?;
            maps += 1;
        }
        let js = JointState {
            header: Header { stamp: Time::from_ns(t_ns), frame_id: String::new() },
            name: names.clone(),
            position: q,
            velocity: qd,
            effort: Vec::new(),
        };
        w.write("/joint_states", t_ns as u64, &js)?;
        joints += 1;
    }
    w.finish()?;
    Ok(SynthReport { maps, joint_states: joints })
}
