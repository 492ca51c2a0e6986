//! Fusion of synchronized per-sensor maps over one grid (paper Sec. V-A1).

use super::{Cell, CellState, Label, SafetyError, VoxelGrid};

/// Fuses the maps of several synchronized sensors that share one grid into one map.
///
/// Per cell, conservatively:
///
/// | sensors                                | fused state |
/// |----------------------------------------|-------------|
/// | any sees it occupied                   | occupied    |
/// | none occupied, at least one sees free  | free        |
/// | every sensor is blind there (occluded) | occluded    |
///
/// Label: `human` if any sensor labels the cell human, whatever its state there (a missed
/// human is the costly error). Otherwise the label of the sensors that decided the state
/// (`robot` before `static` before `unknown` where they disagree); a free cell keeps no other
/// label. A free cell labelled human stays free: a sensor that sees through the cell is right
/// that nothing is there, and free cells never count as human.
///
/// The fused stamp is the oldest of the inputs, so that the watchdog judges the map by its
/// stalest part. Maps whose stamps differ by more than `tolerance_ns` are refused: mixing
/// scenes from different instants could place a moving human where he no longer is.
pub fn fuse(maps: &[VoxelGrid], tolerance_ns: i64) -> Result<VoxelGrid, SafetyError> {
    let first = maps.first().ok_or(SafetyError::NoMaps)?;
    for (index, map) in maps.iter().enumerate().skip(1) {
        check_same_grid(first, map, index)?;
        let skew_ns = map.stamp_ns().abs_diff(first.stamp_ns());
        if skew_ns > tolerance_ns.unsigned_abs() {
            return Err(SafetyError::Unsynchronized {
                index,
                stamp_ns: map.stamp_ns(),
                skew_ns: i64::try_from(skew_ns).unwrap_or(i64::MAX),
                tolerance_ns,
            });
        }
    }
    let mut fused = first.clone();
    if maps.len() > 1 {
        let cells: Vec<u8> =
            (0..first.bytes().len()).map(|i| fuse_cell(maps.iter().map(|m| m.bytes()[i])).byte()).collect();
        let stamp_ns = maps.iter().map(VoxelGrid::stamp_ns).min().unwrap_or(first.stamp_ns());
        fused = VoxelGrid::new(stamp_ns, first.frame_id(), *first.geometry(), cells)?;
    }
    Ok(fused)
}

fn check_same_grid(first: &VoxelGrid, map: &VoxelGrid, index: usize) -> Result<(), SafetyError> {
    let (a, b) = (first.geometry(), map.geometry());
    let mismatch = |field, detail: String| Err(SafetyError::FusionMismatch { index, field, detail });
    if a.size != b.size {
        return mismatch("size", format!("{:?} vs {:?}", b.size, a.size));
    }
    if a.resolution_m != b.resolution_m {
        return mismatch("resolution", format!("{} m vs {} m", b.resolution_m, a.resolution_m));
    }
    if a.origin_m != b.origin_m {
        return mismatch("origin", format!("{} vs {}", b.origin_m, a.origin_m));
    }
    if first.frame_id() != map.frame_id() {
        return mismatch("frame_id", format!("{:?} vs {:?}", map.frame_id(), first.frame_id()));
    }
    Ok(())
}

/// The truth table of [`fuse`] for one cell, over valid cell bytes.
fn fuse_cell(bytes: impl Iterator<Item = u8>) -> Cell {
    let (mut occupied, mut free, mut human) = (false, false, false);
    let mut occupied_label = Label::Unknown;
    let mut occluded_label = Label::Unknown;
    for b in bytes {
        let cell = Cell::from_byte(b).unwrap_or(Cell::new(CellState::Occluded, Label::Unknown));
        human |= cell.label() == Label::Human;
        match cell.state() {
            CellState::Occupied => {
                occupied = true;
                occupied_label = stronger(occupied_label, cell.label());
            }
            CellState::Free => free = true,
            CellState::Occluded => occluded_label = stronger(occluded_label, cell.label()),
        }
    }
    let state = if occupied {
        CellState::Occupied
    } else if free {
        CellState::Free
    } else {
        CellState::Occluded
    };
    let label = match state {
        _ if human => Label::Human,
        CellState::Occupied => occupied_label,
        CellState::Occluded => occluded_label,
        CellState::Free => Label::Unknown,
    };
    Cell::new(state, label)
}

/// Human before robot before static before unknown.
fn stronger(a: Label, b: Label) -> Label {
    let rank = |l| match l {
        Label::Human => 3,
        Label::Robot => 2,
        Label::Static => 1,
        Label::Unknown => 0,
    };
    if rank(b) > rank(a) { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::GridGeometry;
    use nalgebra::Point3;

    const FREE: Cell = Cell::new(CellState::Free, Label::Unknown);
    const OCC: Cell = Cell::new(CellState::Occupied, Label::Unknown);
    const OCC_ROBOT: Cell = Cell::new(CellState::Occupied, Label::Robot);
    const OCC_HUMAN: Cell = Cell::new(CellState::Occupied, Label::Human);
    const BLIND: Cell = Cell::new(CellState::Occluded, Label::Unknown);
    const BLIND_HUMAN: Cell = Cell::new(CellState::Occluded, Label::Human);

    fn one_cell(stamp_ns: i64, c: Cell) -> VoxelGrid {
        let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.05, size: [1, 1, 1] };
        VoxelGrid::new(stamp_ns, "cell", g, vec![c.byte()]).unwrap()
    }

    fn fused(cells: &[Cell]) -> Cell {
        let maps: Vec<_> = cells.iter().map(|&c| one_cell(0, c)).collect();
        fuse(&maps, 0).unwrap().get([0, 0, 0]).unwrap()
    }

    #[test]
    fn truth_table() {
        let table: &[(&[Cell], Cell)] = &[
            (&[FREE], FREE),
            (&[FREE, FREE], FREE),
            (&[FREE, BLIND], FREE),
            (&[BLIND, BLIND, BLIND], BLIND),
            (&[BLIND, OCC], OCC),
            (&[FREE, OCC], OCC),
            (&[FREE, BLIND, OCC_ROBOT], OCC_ROBOT),
            (&[OCC, OCC_ROBOT], OCC_ROBOT),
            (&[OCC_ROBOT, OCC_HUMAN], OCC_HUMAN),
            (&[OCC_HUMAN, FREE], OCC_HUMAN),
            (&[BLIND_HUMAN, FREE], Cell::new(CellState::Free, Label::Human)),
            (&[FREE, Cell::new(CellState::Free, Label::Static)], FREE),
            (&[BLIND_HUMAN, BLIND], BLIND_HUMAN),
            (&[BLIND_HUMAN, OCC_ROBOT], OCC_HUMAN),
        ];
        for (inputs, expected) in table {
            assert_eq!(fused(inputs), *expected, "inputs {inputs:?}");
        }
    }

    #[test]
    fn unsynchronized_maps_are_refused() {
        let maps = [one_cell(1_000, FREE), one_cell(1_000 + 5_000_001, FREE)];
        let err = fuse(&maps, 5_000_000).unwrap_err();
        assert!(matches!(err, SafetyError::Unsynchronized { index: 1, skew_ns: 5_000_001, .. }));
        let ok = fuse(&[one_cell(2_000, FREE), one_cell(1_000, OCC)], 5_000).unwrap();
        assert_eq!(ok.stamp_ns(), 1_000, "the fused map is as old as its oldest part");
    }

    #[test]
    fn different_grids_are_refused() {
        let a = one_cell(0, FREE);
        let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.1, size: [1, 1, 1] };
        let b = VoxelGrid::new(0, "cell", g, vec![0]).unwrap();
        assert!(matches!(fuse(&[a, b], 0), Err(SafetyError::FusionMismatch { field: "resolution", .. })));
        assert_eq!(fuse(&[], 0), Err(SafetyError::NoMaps));
    }
}
