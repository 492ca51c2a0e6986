//! Forbidden zones (paper Sec. V-A3): volumes where any intrusion requests a safety-rated
//! monitored stop.

use serde::{Deserialize, Serialize};

use super::{Cell, HumanSide, SafetyError, VoxelGrid};

/// An axis-aligned box in the cell frame, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForbiddenZone {
    pub name: String,
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

impl ForbiddenZone {
    pub fn validate(&self) -> Result<(), SafetyError> {
        let ordered =
            (0..3).all(|k| self.min_m[k].is_finite() && self.max_m[k].is_finite() && self.min_m[k] <= self.max_m[k]);
        if ordered { Ok(()) } else { Err(SafetyError::ZoneCorners { name: self.name.clone() }) }
    }
}

/// A human-side cell found inside a zone.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneIntrusion {
    /// Index of the zone in the list given.
    pub zone: usize,
    /// The first intruding cell found (storage order).
    pub cell: [u32; 3],
}

/// The first zone that a human-side cell intrudes, if any.
///
/// A cell intrudes when its cube overlaps the zone with a non-zero volume, not merely when its
/// centre lies inside: a body part anywhere in the cell may be in the zone. Only the cells
/// under each zone are visited.
pub fn find_intrusion(grid: &VoxelGrid, zones: &[ForbiddenZone], side: HumanSide) -> Option<ZoneIntrusion> {
    let g = grid.geometry();
    for (zone, z) in zones.iter().enumerate() {
        let mut lo = [0u32; 3];
        let mut hi = [0u32; 3];
        let mut empty = false;
        for k in 0..3 {
            // Cell i spans [o + i r, o + (i + 1) r]; it overlaps [min, max] iff
            // i > (min - o) / r - 1 and i < (max - o) / r.
            let a = ((z.min_m[k] - g.origin_m[k]) / g.resolution_m).floor().max(0.0);
            let b = (((z.max_m[k] - g.origin_m[k]) / g.resolution_m).ceil() - 1.0).min(f64::from(g.size[k]) - 1.0);
            if a.is_nan() || b.is_nan() || a > b {
                empty = true;
                break;
            }
            lo[k] = a as u32;
            hi[k] = b as u32;
        }
        if empty {
            continue;
        }
        for cz in lo[2]..=hi[2] {
            for cy in lo[1]..=hi[1] {
                for cx in lo[0]..=hi[0] {
                    let cell = grid.get([cx, cy, cz]).unwrap_or(Cell::FREE);
                    if side.contains(cell) {
                        return Some(ZoneIntrusion { zone, cell: [cx, cy, cz] });
                    }
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::{CellState, GridGeometry, Label};
    use nalgebra::Point3;

    fn grid() -> VoxelGrid {
        let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.1, size: [10, 10, 10] };
        VoxelGrid::filled(0, "cell", g, Cell::FREE).unwrap()
    }

    fn zone(min_m: [f64; 3], max_m: [f64; 3]) -> ForbiddenZone {
        ForbiddenZone { name: "press".into(), min_m, max_m }
    }

    #[test]
    fn human_and_occluded_cells_intrude_others_do_not() {
        let zones = [zone([0.0, 0.0, 0.0], [0.3, 0.3, 0.3]), zone([0.6, 0.6, 0.6], [1.0, 1.0, 1.0])];
        let side = HumanSide::default();
        let mut g = grid();
        g.set([1, 1, 1], Cell::new(CellState::Occupied, Label::Robot));
        g.set([4, 4, 4], Cell::new(CellState::Occupied, Label::Human));
        assert_eq!(find_intrusion(&g, &zones, side), None, "robot inside, human outside");
        g.set([9, 8, 7], Cell::new(CellState::Occluded, Label::Unknown));
        assert_eq!(find_intrusion(&g, &zones, side), Some(ZoneIntrusion { zone: 1, cell: [9, 8, 7] }));
        assert_eq!(find_intrusion(&g, &zones, HumanSide { include_occluded: false, ..HumanSide::default() }), None);
        g.set([2, 0, 2], Cell::new(CellState::Occupied, Label::Human));
        assert_eq!(find_intrusion(&g, &zones, side).map(|i| i.zone), Some(0));
    }

    #[test]
    fn overlap_not_touch() {
        let mut g = grid();
        g.set([3, 0, 0], Cell::new(CellState::Occupied, Label::Human));
        // Cell 3 spans [0.3, 0.4]: a zone ending at 0.3 only touches it.
        assert_eq!(find_intrusion(&g, &[zone([0.0; 3], [0.3, 0.05, 0.05])], HumanSide::default()), None);
        assert!(find_intrusion(&g, &[zone([0.0; 3], [0.31, 0.05, 0.05])], HumanSide::default()).is_some());
        // Zones outside the grid are ignored, not an error.
        assert_eq!(find_intrusion(&g, &[zone([5.0; 3], [6.0; 3])], HumanSide::default()), None);
    }

    #[test]
    fn corners_must_be_ordered() {
        assert!(zone([0.0; 3], [1.0; 3]).validate().is_ok());
        assert!(zone([0.0, 2.0, 0.0], [1.0; 3]).validate().is_err());
        assert!(zone([f64::NAN, 0.0, 0.0], [1.0; 3]).validate().is_err());
    }
}
