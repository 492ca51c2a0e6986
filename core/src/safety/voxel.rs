//! The voxel map of the cell, `hrc_msgs/msg/VoxelGrid`.
//!
//! Conventions (from the message definition): cells are stored densely, x fastest, then y, then
//! z: `index = x + size_x * (y + size_y * z)`. Cell `(0, 0, 0)` has its min corner at `origin`;
//! cell `(x, y, z)` is centred at `origin + (x + 0.5, y + 0.5, z + 0.5) * resolution`. Each byte
//! is `state | (label << 2)`.

use nalgebra::Point3;

use super::SafetyError;

/// Occupancy of a cell (bits 0-1 of the cell byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CellState {
    Free = 0,
    Occupied = 1,
    /// Seen by no sensor: possibly occupied.
    Occluded = 2,
}

/// What occupies a cell (bits 2-3 of the cell byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Label {
    Unknown = 0,
    Human = 1,
    Robot = 2,
    /// Part of the fixed scene.
    Static = 3,
}

/// One cell byte, `state | (label << 2)`, known to be well formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Cell(u8);

impl Cell {
    /// A free cell with no label, the byte 0.
    pub const FREE: Cell = Cell(0);

    pub const fn new(state: CellState, label: Label) -> Self {
        Cell(state as u8 | ((label as u8) << 2))
    }

    /// Parses a byte; `None` for state 3 or any of bits 4-7 set.
    pub const fn from_byte(byte: u8) -> Option<Self> {
        if byte & 0b11 == 3 || byte >> 4 != 0 { None } else { Some(Cell(byte)) }
    }

    pub const fn byte(self) -> u8 {
        self.0
    }

    pub const fn state(self) -> CellState {
        match self.0 & 0b11 {
            0 => CellState::Free,
            1 => CellState::Occupied,
            _ => CellState::Occluded,
        }
    }

    pub const fn label(self) -> Label {
        match (self.0 >> 2) & 0b11 {
            0 => Label::Unknown,
            1 => Label::Human,
            2 => Label::Robot,
            _ => Label::Static,
        }
    }
}

/// Where the grid lies in the cell frame and how many cells it has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    /// Min corner of cell (0, 0, 0), metres, cell frame.
    pub origin_m: Point3<f64>,
    /// Cell side length, metres.
    pub resolution_m: f64,
    /// Cells along x, y, z.
    pub size: [u32; 3],
}

impl GridGeometry {
    /// Checks that the geometry describes a usable, indexable grid.
    pub fn validate(&self) -> Result<(), SafetyError> {
        if !(self.resolution_m.is_finite() && self.resolution_m > 0.0) {
            return Err(SafetyError::Geometry {
                field: "resolution",
                expected: "a finite length > 0 m",
                value: self.resolution_m,
            });
        }
        for (axis, v) in ["origin.x", "origin.y", "origin.z"].into_iter().zip(self.origin_m.iter()) {
            if !v.is_finite() {
                return Err(SafetyError::Geometry { field: axis, expected: "a finite coordinate", value: *v });
            }
        }
        if self.size.contains(&0) {
            return Err(SafetyError::Size(format!("every size must be > 0, got {:?}", self.size)));
        }
        // Indices are u32 in the hot loops; 4 Gi cells would be 4 GiB per map anyway.
        if self.size.iter().map(|&s| s as u64).product::<u64>() > u64::from(u32::MAX) {
            return Err(SafetyError::Size(format!("{:?} cells exceed the 2^32 supported", self.size)));
        }
        Ok(())
    }

    /// `size_x * size_y * size_z`.
    pub fn cell_count(&self) -> usize {
        self.size.iter().map(|&s| s as usize).product()
    }

    /// Linear index of cell `(x, y, z)`, or `None` outside the grid.
    #[inline]
    pub fn index(&self, [x, y, z]: [u32; 3]) -> Option<usize> {
        let [sx, sy, sz] = self.size;
        (x < sx && y < sy && z < sz).then(|| x as usize + sx as usize * (y as usize + sy as usize * z as usize))
    }

    /// Cell coordinates of a linear index (no bounds check beyond debug builds).
    #[inline]
    pub fn coords(&self, index: usize) -> [u32; 3] {
        debug_assert!(index < self.cell_count());
        let sx = self.size[0] as usize;
        let sy = self.size[1] as usize;
        [(index % sx) as u32, ((index / sx) % sy) as u32, (index / (sx * sy)) as u32]
    }

    /// Centre of cell `(x, y, z)`, metres, cell frame.
    #[inline]
    pub fn centre_m(&self, [x, y, z]: [u32; 3]) -> Point3<f64> {
        let r = self.resolution_m;
        Point3::new(
            self.origin_m.x + (f64::from(x) + 0.5) * r,
            self.origin_m.y + (f64::from(y) + 0.5) * r,
            self.origin_m.z + (f64::from(z) + 0.5) * r,
        )
    }

    /// The cell that contains `p` (min faces inclusive), or `None` outside the grid.
    pub fn cell_of(&self, p: &Point3<f64>) -> Option<[u32; 3]> {
        let mut out = [0u32; 3];
        for k in 0..3 {
            let f = ((p[k] - self.origin_m[k]) / self.resolution_m).floor();
            if !(f >= 0.0 && f < f64::from(self.size[k])) {
                return None;
            }
            out[k] = f as u32;
        }
        Some(out)
    }
}

/// A voxel map with its acquisition stamp, as `hrc_msgs/msg/VoxelGrid` carries it.
///
/// A value of this type is always well formed: the cell count matches the size and every byte
/// is a valid [`Cell`].
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGrid {
    stamp_ns: i64,
    frame_id: String,
    geometry: GridGeometry,
    cells: Vec<u8>,
}

/// The index of the first byte that is not a cell code. Eight bytes at a time: a byte is
/// invalid when its high nibble is set or its state bits are both set (`Cell::from_byte`).
fn first_invalid(cells: &[u8]) -> Option<usize> {
    const HIGH_NIBBLES: u64 = 0xF0F0_F0F0_F0F0_F0F0;
    const LOW_BITS: u64 = 0x0101_0101_0101_0101;
    let mut words = cells.chunks_exact(8);
    for (k, chunk) in words.by_ref().enumerate() {
        let w = u64::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3], chunk[4], chunk[5], chunk[6], chunk[7]]);
        if w & HIGH_NIBBLES != 0 || (w & (w >> 1)) & LOW_BITS != 0 {
            return chunk.iter().position(|&b| Cell::from_byte(b).is_none()).map(|i| k * 8 + i);
        }
    }
    let tail = cells.len() - words.remainder().len();
    words.remainder().iter().position(|&b| Cell::from_byte(b).is_none()).map(|i| tail + i)
}

impl VoxelGrid {
    /// Validates and wraps a map as it arrives from a sensor or a log.
    pub fn new(
        stamp_ns: i64,
        frame_id: impl Into<String>,
        geometry: GridGeometry,
        cells: Vec<u8>,
    ) -> Result<Self, SafetyError> {
        geometry.validate()?;
        let expected = geometry.cell_count();
        if cells.len() != expected {
            return Err(SafetyError::CellCount { expected, actual: cells.len() });
        }
        if let Some(index) = first_invalid(&cells) {
            return Err(SafetyError::CellByte { index, byte: cells[index] });
        }
        Ok(Self { stamp_ns, frame_id: frame_id.into(), geometry, cells })
    }

    /// A map with every cell set to `cell`.
    pub fn filled(
        stamp_ns: i64,
        frame_id: impl Into<String>,
        geometry: GridGeometry,
        cell: Cell,
    ) -> Result<Self, SafetyError> {
        geometry.validate()?;
        Ok(Self { stamp_ns, frame_id: frame_id.into(), geometry, cells: vec![cell.byte(); geometry.cell_count()] })
    }

    /// The grid that holds cells given by their centres (the `/rs4/points` form of a map):
    /// the resolution is the smallest spacing between distinct centres along an axis (one
    /// point alone gets `fallback_resolution_m`), the origin half a cell below the lowest
    /// centres. Centres that do not lie on one lattice, or a lattice of more than `max_cells`
    /// cells, are an error: the map cannot be rebuilt faithfully.
    pub fn from_cell_centres(
        stamp_ns: i64,
        frame_id: impl Into<String>,
        cells: &[(Point3<f64>, Cell)],
        fallback_resolution_m: f64,
        max_cells: usize,
    ) -> Result<Self, SafetyError> {
        if cells.is_empty() {
            return Err(SafetyError::Size("no points".into()));
        }
        let mut res = f64::INFINITY;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for k in 0..3 {
            let mut v: Vec<f64> = cells.iter().map(|(p, _)| p[k]).collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(SafetyError::Geometry { field: "points", expected: "finite coordinates", value: f64::NAN });
            }
            v.sort_by(f64::total_cmp);
            lo[k] = v[0];
            hi[k] = v[v.len() - 1];
            for w in v.windows(2) {
                let gap = w[1] - w[0];
                if gap > 1e-6 {
                    res = res.min(gap);
                }
            }
        }
        if !res.is_finite() {
            res = fallback_resolution_m;
        }
        let size = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / res).round() as u64 + 1);
        if size.iter().product::<u64>() > max_cells as u64 {
            return Err(SafetyError::Size(format!("the points span {size:?} cells of {res} m, more than {max_cells}")));
        }
        let geometry = GridGeometry {
            origin_m: Point3::new(lo[0] - res / 2.0, lo[1] - res / 2.0, lo[2] - res / 2.0),
            resolution_m: res,
            size: size.map(|s| s as u32),
        };
        let mut grid = VoxelGrid::filled(stamp_ns, frame_id, geometry, Cell::FREE)?;
        for (p, c) in cells {
            let idx = [0, 1, 2].map(|k| (p[k] - lo[k]) / res);
            if idx.iter().any(|i| (i - i.round()).abs() > 0.05) {
                return Err(SafetyError::Geometry {
                    field: "points",
                    expected: "cell centres on one lattice",
                    value: idx[0],
                });
            }
            grid.set(idx.map(|i| i.round() as u32), *c);
        }
        Ok(grid)
    }

    /// Acquisition time, nanoseconds (the header stamp).
    pub fn stamp_ns(&self) -> i64 {
        self.stamp_ns
    }

    pub fn frame_id(&self) -> &str {
        &self.frame_id
    }

    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// The raw cell bytes in storage order; each is a valid [`Cell`] byte.
    pub fn bytes(&self) -> &[u8] {
        &self.cells
    }

    pub fn get(&self, xyz: [u32; 3]) -> Option<Cell> {
        self.geometry.index(xyz).map(|i| Cell(self.cells[i]))
    }

    /// Sets one cell; `false` (and no change) outside the grid.
    pub fn set(&mut self, xyz: [u32; 3], cell: Cell) -> bool {
        match self.geometry.index(xyz) {
            Some(i) => {
                self.cells[i] = cell.byte();
                true
            }
            None => false,
        }
    }

    /// Sets every cell whose centre lies in the axis-aligned box `[min_m, max_m]`.
    pub fn fill_box(&mut self, min_m: &Point3<f64>, max_m: &Point3<f64>, cell: Cell) {
        let Some((lo, hi)) = self.index_range(min_m, max_m) else { return };
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    self.set([x, y, z], cell);
                }
            }
        }
    }

    /// The inclusive index range of cells whose centres lie in `[min_m, max_m]`, or `None`
    /// when no centre does.
    pub fn index_range(&self, min_m: &Point3<f64>, max_m: &Point3<f64>) -> Option<([u32; 3], [u32; 3])> {
        let g = &self.geometry;
        let mut lo = [0u32; 3];
        let mut hi = [0u32; 3];
        for k in 0..3 {
            // Centre k-th coordinate: origin + (i + 0.5) r; solve min <= centre <= max for i.
            let a = ((min_m[k] - g.origin_m[k]) / g.resolution_m - 0.5).ceil().max(0.0);
            let b = ((max_m[k] - g.origin_m[k]) / g.resolution_m - 0.5).floor().min(f64::from(g.size[k]) - 1.0);
            if a.is_nan() || b.is_nan() || a > b {
                return None;
            }
            lo[k] = a as u32;
            hi[k] = b as u32;
        }
        Some((lo, hi))
    }

    /// Iterates `(index, cell)` over cells that are not free, in index order.
    pub fn non_free(&self) -> impl Iterator<Item = (usize, Cell)> + '_ {
        // Most of a map is free: 64 free cells are skipped with one vectorised test, as
        // `safety::distance` scans a map. The recorder and the simulated camera walk every
        // map this way.
        const RUN: usize = 64;
        self.cells.chunks(RUN).enumerate().filter(|(_, c)| c.iter().fold(0, |a, b| a | b) & 0b11 != 0).flat_map(
            |(k, c)| c.iter().enumerate().filter(|(_, b)| **b & 0b11 != 0).map(move |(i, &b)| (k * RUN + i, Cell(b))),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry(size: [u32; 3]) -> GridGeometry {
        GridGeometry { origin_m: Point3::new(-1.0, 0.5, 0.0), resolution_m: 0.1, size }
    }

    #[test]
    fn the_word_test_finds_every_invalid_byte() {
        for b in 0..=255u8 {
            for at in [0, 5, 8, 13, 16] {
                let mut cells = vec![Cell::FREE.byte(); 17];
                cells[at] = b;
                let expected = Cell::from_byte(b).is_none().then_some(at);
                assert_eq!(first_invalid(&cells), expected, "byte {b:#04x} at {at}");
            }
        }
    }

    #[test]
    fn cell_byte_round_trip() {
        for state in [CellState::Free, CellState::Occupied, CellState::Occluded] {
            for label in [Label::Unknown, Label::Human, Label::Robot, Label::Static] {
                let c = Cell::new(state, label);
                assert_eq!(Cell::from_byte(c.byte()), Some(c));
                assert_eq!((c.state(), c.label()), (state, label));
            }
        }
        assert_eq!(Cell::from_byte(3), None);
        assert_eq!(Cell::from_byte(0x10), None);
        assert_eq!(Cell::new(CellState::Occupied, Label::Human).byte(), 5);
    }

    #[test]
    fn index_and_coords_invert() {
        let g = geometry([3, 4, 5]);
        for i in 0..g.cell_count() {
            assert_eq!(g.index(g.coords(i)), Some(i));
        }
        assert_eq!(g.index([1, 2, 3]), Some(1 + 3 * (2 + 4 * 3)));
        assert_eq!(g.index([3, 0, 0]), None);
    }

    #[test]
    fn centre_and_cell_of_invert() {
        let g = geometry([3, 4, 5]);
        let c = g.centre_m([2, 1, 4]);
        assert!((c - Point3::new(-0.75, 0.65, 0.45)).norm() < 1e-12);
        assert_eq!(g.cell_of(&c), Some([2, 1, 4]));
        assert_eq!(g.cell_of(&Point3::new(-1.01, 0.6, 0.1)), None);
        assert_eq!(g.cell_of(&Point3::new(-1.0, 0.5, 0.0)), Some([0, 0, 0]));
    }

    #[test]
    fn wrong_cell_count_names_both_numbers() {
        let err = VoxelGrid::new(0, "cell", geometry([2, 2, 2]), vec![0; 7]).unwrap_err();
        assert_eq!(err, SafetyError::CellCount { expected: 8, actual: 7 });
        assert!(err.to_string().contains('8') && err.to_string().contains('7'));
    }

    #[test]
    fn bad_bytes_and_geometry_are_refused() {
        let mut cells = vec![0; 8];
        cells[5] = 0x03;
        assert_eq!(
            VoxelGrid::new(0, "cell", geometry([2, 2, 2]), cells).unwrap_err(),
            SafetyError::CellByte { index: 5, byte: 3 }
        );
        let mut g = geometry([2, 2, 2]);
        g.resolution_m = 0.0;
        assert!(matches!(VoxelGrid::new(0, "", g, vec![0; 8]), Err(SafetyError::Geometry { field: "resolution", .. })));
        assert!(matches!(VoxelGrid::new(0, "", geometry([0, 2, 2]), vec![]), Err(SafetyError::Size(_))));
    }

    #[test]
    fn grids_are_rebuilt_from_cell_centres() {
        let h = Cell::new(CellState::Occupied, Label::Human);
        let r = Cell::new(CellState::Occupied, Label::Robot);
        let pts = [
            (Point3::new(0.05, 0.05, 0.05), r),
            (Point3::new(0.55, 0.15, 0.05), h),
            (Point3::new(0.15, 0.05, 0.05), r),
        ];
        let g = VoxelGrid::from_cell_centres(7, "cell", &pts, 0.05, 1_000_000).unwrap();
        assert!((g.geometry().resolution_m - 0.1).abs() < 1e-12);
        assert_eq!(g.geometry().size, [6, 2, 1]);
        assert_eq!(g.get([5, 1, 0]), Some(h));
        assert_eq!(g.get([1, 0, 0]), Some(r));
        assert!((g.geometry().centre_m([5, 1, 0]) - Point3::new(0.55, 0.15, 0.05)).norm() < 1e-12);
        let off = [(Point3::new(0.0, 0.0, 0.0), h), (Point3::new(0.1, 0.0, 0.0), h), (Point3::new(0.25, 0.0, 0.0), h)];
        assert!(VoxelGrid::from_cell_centres(0, "", &off, 0.05, 1_000_000).is_err(), "0.25 is not on the 0.1 lattice");
        assert!(VoxelGrid::from_cell_centres(0, "", &pts, 0.05, 5).is_err());
        assert!(VoxelGrid::from_cell_centres(0, "", &[], 0.05, 5).is_err());
    }

    /// On seeded random grids of odd sizes (a partial last run), sparse and dense: every cell
    /// not free, in index order, as a plain filter gives them.
    #[test]
    fn non_free_gives_every_cell_not_free_in_order() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for case in 0..200 {
            let size = [rng.random_range(1..20), rng.random_range(1..20), rng.random_range(1..9)];
            let mut grid = VoxelGrid::filled(0, "cell", geometry(size), Cell::FREE).unwrap();
            let density = [0.001, 0.05, 0.5][case % 3];
            for z in 0..size[2] {
                for y in 0..size[1] {
                    for x in 0..size[0] {
                        if rng.random_bool(density) {
                            let state = [CellState::Occupied, CellState::Occluded][rng.random_range(0..2)];
                            grid.set([x, y, z], Cell::new(state, Label::Human));
                        } else if rng.random_bool(0.1) {
                            grid.set([x, y, z], Cell::new(CellState::Free, Label::Robot));
                        }
                    }
                }
            }
            let plain: Vec<(usize, Cell)> = (0..grid.geometry().cell_count())
                .map(|i| (i, grid.get(grid.geometry().coords(i)).unwrap()))
                .filter(|(_, c)| c.state() != CellState::Free)
                .collect();
            assert_eq!(grid.non_free().collect::<Vec<_>>(), plain, "case {case}");
        }
    }

    #[test]
    fn fill_box_sets_cells_whose_centres_are_inside() {
        let mut grid = VoxelGrid::filled(0, "cell", geometry([10, 10, 10]), Cell::FREE).unwrap();
        let human = Cell::new(CellState::Occupied, Label::Human);
        // Centres along x are -0.95, -0.85, ...; [-0.9, -0.7] holds -0.85 and -0.75.
        grid.fill_box(&Point3::new(-0.9, 0.5, 0.0), &Point3::new(-0.7, 0.56, 0.06), human);
        let set: Vec<_> = grid.non_free().map(|(i, _)| grid.geometry().coords(i)).collect();
        assert_eq!(set, vec![[1, 0, 0], [2, 0, 0]]);
    }
}
