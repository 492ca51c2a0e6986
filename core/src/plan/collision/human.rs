//! The dynamic part of the planning scene: the human (and occluded) cells of the latest voxel
//! map, which a configuration must keep at least `d_adm` away from (paper Eq. 1).
//!
//! Distances are from a robot sphere's surface to the cube of a cell (not its centre), so a
//! configuration that the planner accepts keeps `d_adm` from everything the map may hold in
//! that cell. The cells stay in the map's frame; when that is not the robot's base frame,
//! [`HumanObstacles::seen_from`] gives the base's pose in it and queries (in the base frame,
//! like every planner query) are moved into the map's frame, so that the cell cubes keep their
//! axes whatever the base's rotation.

use nalgebra::{Isometry3, Point3};
use parry3d::math::{Pose, Vector};

use crate::safety::{GridGeometry, HumanSide, VoxelGrid, human_cells};

use super::scene::{to_parry_point, to_parry_pose};

/// Cells are bucketed into blocks of `BLOCK^3` so that a sphere far from a block skips it with
/// one box test.
const BLOCK: u32 = 8;

#[derive(Debug, Clone, Copy)]
struct Block {
    mins: Vector,
    maxs: Vector,
    /// Range into `HumanObstacles::centres`.
    start: u32,
    end: u32,
}

/// Cell centres as a structure of arrays, so that a block's distances are computed several
/// cells per vector instruction.
#[derive(Debug, Clone, Default)]
struct Centres {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

impl Centres {
    fn at(&self, i: usize) -> Vector {
        Vector::new(self.x[i], self.y[i], self.z[i])
    }

    /// The squared distance from `p` to the cube of half side `half` about cell `i`.
    fn d2(&self, i: usize, p: Vector, half: f32) -> f32 {
        cube_d2([self.x[i], self.y[i], self.z[i]], p, half)
    }

    /// The least [`d2`](Self::d2) over the cells `range`, [`MIN_LANES`] cells at a time.
    #[inline(always)]
    fn min_d2(&self, range: std::ops::Range<usize>, p: Vector, half: f32) -> f32 {
        let (x, y, z) = (&self.x[range.clone()], &self.y[range.clone()], &self.z[range]);
        let mut lanes = [f32::INFINITY; MIN_LANES];
        let (xs, ys, zs) = (x.chunks_exact(MIN_LANES), y.chunks_exact(MIN_LANES), z.chunks_exact(MIN_LANES));
        let tail = (xs.remainder(), ys.remainder(), zs.remainder());
        for ((cx, cy), cz) in xs.zip(ys).zip(zs) {
            for k in 0..MIN_LANES {
                let d2 = cube_d2([cx[k], cy[k], cz[k]], p, half);
                lanes[k] = if d2 < lanes[k] { d2 } else { lanes[k] };
            }
        }
        let mut least = lanes.into_iter().fold(f32::INFINITY, f32::min);
        for ((&cx, &cy), &cz) in tail.0.iter().zip(tail.1).zip(tail.2) {
            least = least.min(cube_d2([cx, cy, cz], p, half));
        }
        least
    }
}

/// The squared distance from `p` to the cube of half side `half` about `c`: written as
/// `((c - p).abs() - half).max(0).length_squared()` of glam, operation for operation, so that
/// both give the same bits.
#[inline(always)]
fn cube_d2(c: [f32; 3], p: Vector, half: f32) -> f32 {
    let dx = ((c[0] - p.x).abs() - half).max(0.0);
    let dy = ((c[1] - p.y).abs() - half).max(0.0);
    let dz = ((c[2] - p.z).abs() - half).max(0.0);
    dx * dx + dy * dy + dz * dz
}

/// The squared distance between the boxes `mins`-`maxs` and `lo`-`hi` (0 when they meet); a
/// point is the box `lo = hi`.
#[inline(always)]
fn gap2(mins: Vector, maxs: Vector, lo: Vector, hi: Vector) -> f32 {
    (mins - hi).max(lo - maxs).max(Vector::ZERO).length_squared()
}

/// The margin of [`HumanObstacles::keeps_box_away`], m: far above the rounding of `f32`
/// coordinates of a few metres (about 1e-7 m), far below what a sphere moves between probes.
const BOX_MARGIN_M: f32 = 1e-4;

/// Cells per pass of [`Centres::min_d2`]: two SSE vectors of `f32`.
const MIN_LANES: usize = 8;

/// The cells to keep out of, as cube centres grouped by block, in the map's frame, `f32`.
#[derive(Debug, Clone, Default)]
pub struct HumanObstacles {
    /// The map's frame from the base frame; `None` when they are the same.
    map_from_base: Option<Pose>,
    centres: Centres,
    blocks: Vec<Block>,
    half_cell_m: f32,
    d_adm_m: f32,
    mins: Vector,
    maxs: Vector,
    /// All the cells, when only the surface ones are in `centres` ([`from_grid`](Self::from_grid)).
    inside: Option<Inside>,
}

/// Which cells of a grid are on the human side, one bit each in the grid's order, for telling
/// whether a point lies in one of them.
#[derive(Debug, Clone)]
struct Inside {
    geometry: GridGeometry,
    bits: Vec<u64>,
}

impl Inside {
    /// The cells `cells` (indices) of a grid of `geometry`.
    fn new(geometry: GridGeometry, cells: &[u32]) -> Self {
        let mut bits = vec![0u64; geometry.cell_count().div_ceil(64)];
        for &index in cells {
            bits[index as usize / 64] |= 1 << (index % 64);
        }
        Self { geometry, bits }
    }

    fn has(&self, index: usize) -> bool {
        self.bits[index / 64] & (1 << (index % 64)) != 0
    }

    /// Whether cell `index` has a face towards a cell not on the human side or towards the
    /// grid's edge.
    fn on_surface(&self, index: usize) -> bool {
        let [x, y, z] = self.geometry.coords(index);
        let [sx, sy, sz] = self.geometry.size;
        let (row, layer) = (sx as usize, sx as usize * sy as usize);
        x == 0
            || y == 0
            || z == 0
            || x + 1 == sx
            || y + 1 == sy
            || z + 1 == sz
            || ![index - 1, index + 1, index - row, index + row, index - layer, index + layer]
                .iter()
                .all(|&i| self.has(i))
    }

    /// The centre of the cell on the human side that holds `p` (the map's frame), if one does.
    fn cell_at(&self, p: Vector) -> Option<Vector> {
        let g = &self.geometry;
        let coords = g.cell_of(&Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)))?;
        self.has(g.index(coords)?).then(|| to_parry_point(&g.centre_m(coords)))
    }
}

impl HumanObstacles {
    /// Nothing to keep out of.
    pub fn empty() -> Self {
        Self::default()
    }

    /// The cells of `grid` that `side` counts as human, kept `d_adm_m` away from.
    ///
    /// Only the cells on the surface of that set (with a face towards a cell outside it, or
    /// towards the grid's edge) are measured: from a point `p` outside every cell, the nearest
    /// cell is at the distance of a surface cell. (Let `x` be the point of the set nearest to
    /// `p`. The grid cubes that contain `x` are face-connected; some are in the set, and the
    /// one that the segment from `x` to `p` enters is not. So one in the set has a face towards
    /// one out of it, and it is `|p - x|` from `p`.) A point inside a cell of the set is found
    /// by its index in the grid ([`Inside`]). On the maps of `hrc bench replan` (seed 6), 37 %
    /// of the human side's cells are on its surface.
    pub fn from_grid(grid: &VoxelGrid, side: HumanSide, d_adm_m: f64) -> Self {
        let g = grid.geometry();
        let mut cells = Vec::new();
        human_cells(grid, side, &mut cells);
        let inside = Inside::new(*g, &cells);
        let mut keyed: Vec<(u64, Vector)> = cells
            .into_iter()
            .map(|index| index as usize)
            .filter(|&index| inside.on_surface(index))
            .map(|index| {
                let c = g.coords(index);
                let key = (u64::from(c[0] / BLOCK) << 42) | (u64::from(c[1] / BLOCK) << 21) | u64::from(c[2] / BLOCK);
                (key, to_parry_point(&g.centre_m(c)))
            })
            .collect();
        Self { inside: Some(inside), ..Self::from_keyed(&mut keyed, g.resolution_m, d_adm_m) }
    }

    /// Cubes of side `resolution_m` at the given centres (base frame), kept `d_adm_m` away from.
    pub fn from_centres(centres: &[Point3<f64>], resolution_m: f64, d_adm_m: f64) -> Self {
        let block_m = resolution_m * f64::from(BLOCK);
        let mut keyed: Vec<(u64, Vector)> = centres
            .iter()
            .map(|p| {
                let k = |v: f64| ((v / block_m).floor() as i64 + (1 << 20)) as u64 & ((1 << 21) - 1);
                ((k(p.x) << 42) | (k(p.y) << 21) | k(p.z), to_parry_point(p))
            })
            .collect();
        Self::from_keyed(&mut keyed, resolution_m, d_adm_m)
    }

    fn from_keyed(keyed: &mut [(u64, Vector)], resolution_m: f64, d_adm_m: f64) -> Self {
        keyed.sort_unstable_by_key(|&(k, _)| k);
        let half = resolution_m as f32 / 2.0;
        let mut out = Self {
            half_cell_m: half,
            d_adm_m: d_adm_m as f32,
            mins: Vector::splat(f32::INFINITY),
            maxs: Vector::splat(f32::NEG_INFINITY),
            ..Self::default()
        };
        out.centres = Centres {
            x: keyed.iter().map(|&(_, c)| c.x).collect(),
            y: keyed.iter().map(|&(_, c)| c.y).collect(),
            z: keyed.iter().map(|&(_, c)| c.z).collect(),
        };
        let mut start = 0;
        while start < keyed.len() {
            let key = keyed[start].0;
            let end = start + keyed[start..].iter().take_while(|&&(k, _)| k == key).count();
            let (mut mins, mut maxs) = (Vector::splat(f32::INFINITY), Vector::splat(f32::NEG_INFINITY));
            for &(_, c) in &keyed[start..end] {
                mins = mins.min(c - half);
                maxs = maxs.max(c + half);
            }
            out.mins = out.mins.min(mins);
            out.maxs = out.maxs.max(maxs);
            out.blocks.push(Block { mins, maxs, start: start as u32, end: end as u32 });
            start = end;
        }
        out
    }

    /// The same cells for a robot whose base frame has the pose `base_in_map` in the map's
    /// frame: sphere centres given to [`sphere_clearance`](Self::sphere_clearance) are then in
    /// the base frame.
    pub fn seen_from(mut self, base_in_map: &Isometry3<f64>) -> Self {
        self.map_from_base = (*base_in_map != Isometry3::identity()).then(|| to_parry_pose(base_in_map));
        self
    }

    pub fn is_empty(&self) -> bool {
        self.centres.x.is_empty()
    }

    /// The cells measured: from a grid, those on the surface of the human side.
    pub fn cell_count(&self) -> usize {
        self.centres.x.len()
    }

    /// Whether every sphere inside the box `lo`-`hi` (base frame, m) keeps more than `d_adm`
    /// from every cell, by a margin, [`BOX_MARGIN_M`], that no rounding of the centres or of the
    /// box reaches: then [`sphere_clearance`](Self::sphere_clearance) finds each of them far
    /// at its first test and returns the cap, for a cap up to the margin by which the sphere
    /// lies inside the box (a box of spheres grown by the cap), and a caller may skip them.
    /// (A ball inside the box is farther from the cells' bounding box than the box is, by its
    /// radius.)
    #[inline(always)]
    pub fn keeps_box_away(&self, lo: [f32; 3], hi: [f32; 3]) -> bool {
        let (mut lo, mut hi) = (Vector::from(lo), Vector::from(hi));
        if let Some(pose) = self.map_from_base {
            let corners = (0..8).map(|k: u32| {
                let pick = |bit: u32, a: f32, b: f32| if k & bit == 0 { a } else { b };
                pose.transform_point(Vector::new(pick(1, lo.x, hi.x), pick(2, lo.y, hi.y), pick(4, lo.z, hi.z)))
            });
            (lo, hi) = corners.fold((Vector::splat(f32::INFINITY), Vector::splat(f32::NEG_INFINITY)), |(l, h), c| {
                (l.min(c), h.max(c))
            });
        }
        let keep = self.d_adm_m + BOX_MARGIN_M;
        self.is_empty() || gap2(self.mins, self.maxs, lo, hi) >= keep * keep
    }

    /// The clearance of a sphere: the distance from its surface to the nearest cell cube
    /// minus `d_adm`, capped at `cap_m`, or the centre of a cell closer than `d_adm` (the
    /// sphere violates Eq. 1). A cell exactly at `d_adm` is admissible. `centre` is in the base
    /// frame; a cell centre returned is in the map's frame.
    #[inline(always)]
    pub fn sphere_clearance(&self, centre: Vector, radius_m: f32, cap_m: f32) -> Result<f32, Vector> {
        let centre = self.map_from_base.map_or(centre, |pose| pose.transform_point(centre));
        let reach = radius_m + self.d_adm_m + cap_m;
        let far = |mins: Vector, maxs: Vector| gap2(mins, maxs, centre, centre) >= reach * reach;
        if self.is_empty() || far(self.mins, self.maxs) {
            return Ok(cap_m);
        }
        if let Some(cell) = self.inside.as_ref().and_then(|inside| inside.cell_at(centre)) {
            return Err(cell);
        }
        let (half, keep) = (self.half_cell_m, radius_m + self.d_adm_m);
        let mut best2 = reach * reach;
        for b in &self.blocks {
            if far(b.mins, b.maxs) {
                continue;
            }
            let cells = b.start as usize..b.end as usize;
            // The block's least distance first, many cells per instruction; only a block
            // with a cell within `d_adm` is walked cell by cell, to name the first one.
            let least = self.centres.min_d2(cells.clone(), centre, half);
            if least >= best2 {
                continue;
            }
            if least.sqrt() >= keep {
                best2 = least;
                continue;
            }
            for i in cells {
                let d2 = self.centres.d2(i, centre, half);
                if d2 < best2 {
                    best2 = d2;
                    if best2.sqrt() < keep {
                        return Err(self.centres.at(i));
                    }
                }
            }
        }
        Ok((best2.sqrt() - radius_m - self.d_adm_m).min(cap_m))
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::safety::{Cell, CellState, Label};

    #[test]
    fn clearance_is_measured_to_the_cell_cube() {
        // One human cell of 0.1 m centred at (0.05, 0.05, 0.05): its face is at x = 0.1.
        let geometry = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.1, size: [4, 4, 4] };
        let mut grid = VoxelGrid::filled(0, "base", geometry, Cell::FREE).unwrap();
        grid.set([0, 0, 0], Cell::new(CellState::Occupied, Label::Human));
        grid.set([3, 3, 3], Cell::new(CellState::Occupied, Label::Robot));
        let h = HumanObstacles::from_grid(&grid, HumanSide::default(), 0.2);
        assert_eq!(h.cell_count(), 1);
        // Sphere of 0.05 at x = 0.1 + 0.05 + 0.2 = 0.35: exactly at the clearance, admissible.
        assert!(h.sphere_clearance(Vector::new(0.35, 0.05, 0.05), 0.05, 0.0).is_ok());
        assert!(h.sphere_clearance(Vector::new(0.349, 0.05, 0.05), 0.05, 0.0).is_err());
        assert!(h.sphere_clearance(Vector::new(0.36, 0.05, 0.05), 0.05, 0.0).is_ok());
        // The robot's own cell is not an obstacle.
        assert!(h.sphere_clearance(Vector::new(0.35, 0.35, 0.35), 0.01, 0.0).is_ok());
    }

    #[test]
    fn agrees_with_brute_force_on_random_cells() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let cells: Vec<Point3<f64>> = (0..rng.random_range(1..300))
                .map(|_| {
                    Point3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.0..2.0))
                })
                .collect();
            let h = HumanObstacles::from_centres(&cells, 0.05, 0.1);
            for _ in 0..200 {
                let p =
                    Point3::new(rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5), rng.random_range(-0.5..2.5));
                let r = rng.random_range(0.01..0.2);
                let nearest = cells
                    .iter()
                    .map(|c| (c - p).map(|v| (v.abs() - 0.025).max(0.0)).norm())
                    .fold(f64::INFINITY, f64::min);
                match h.sphere_clearance(to_parry_point(&p), r as f32, 0.3) {
                    Err(_) => assert!(nearest < r + 0.1),
                    Ok(c) => assert!((f64::from(c) - (nearest - r - 0.1).min(0.3)).abs() < 1e-5, "{c} vs {nearest}"),
                }
            }
        }
    }

    /// Solid random boxes of human, occluded and robot-shadow cells, measured by their surface
    /// only, against every cell of the human side one by one: the same decisions (away from
    /// ties within 1e-5 m of `d_adm`) and the same clearances, for spheres all over the grid,
    /// deep inside the boxes too.
    #[test]
    fn the_surface_decides_as_every_cell() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let (mut inside, mut near, mut measured, mut interior) = (0, 0, 0, 0);
        for case in 0..30 {
            let geometry =
                GridGeometry { origin_m: Point3::new(-0.4, 0.3, -0.2), resolution_m: 0.05, size: [24, 20, 28] };
            let mut grid = VoxelGrid::filled(0, "cell", geometry, Cell::FREE).unwrap();
            let kinds = [
                Cell::new(CellState::Occupied, Label::Human),
                Cell::new(CellState::Occluded, Label::Unknown),
                Cell::new(CellState::Occluded, Label::Robot),
                Cell::new(CellState::Occupied, Label::Robot),
            ];
            for _ in 0..rng.random_range(1..6) {
                let lo =
                    Point3::new(rng.random_range(-0.6..0.8), rng.random_range(0.1..1.3), rng.random_range(-0.4..1.2));
                let size =
                    Vector3::new(rng.random_range(0.0..0.9), rng.random_range(0.0..0.9), rng.random_range(0.0..0.9));
                grid.fill_box(&lo, &(lo + size), kinds[rng.random_range(0..kinds.len())]);
            }
            let side = HumanSide::default();
            let g = *grid.geometry();
            let all: Vec<Point3<f64>> =
                grid.non_free().filter(|&(_, c)| side.contains(c)).map(|(i, _)| g.centre_m(g.coords(i))).collect();
            let h = HumanObstacles::from_grid(&grid, side, 0.1);
            interior += all.len() - h.cell_count();
            for _ in 0..2000 {
                let p =
                    Point3::new(rng.random_range(-0.5..0.9), rng.random_range(0.2..1.4), rng.random_range(-0.3..1.3));
                let r = rng.random_range(0.01..0.1);
                let nearest = all
                    .iter()
                    .map(|c| (c - p).map(|v| (v.abs() - 0.025).max(0.0)).norm())
                    .fold(f64::INFINITY, f64::min);
                let keep = r + 0.1;
                if (nearest - keep).abs() < 1e-5 {
                    continue;
                }
                match h.sphere_clearance(to_parry_point(&p), r as f32, 0.2) {
                    Err(_) => {
                        assert!(nearest < keep, "case {case}: {p} refused at {nearest}");
                        if nearest == 0.0 {
                            inside += 1;
                        } else {
                            near += 1;
                        }
                    }
                    Ok(c) => {
                        assert!(nearest > keep, "case {case}: {p} admitted at {nearest}");
                        assert!(
                            (f64::from(c) - (nearest - keep).min(0.2)).abs() < 1e-5,
                            "case {case}: {c} vs {nearest}"
                        );
                        measured += 1;
                    }
                }
            }
        }
        assert!(interior > 3000, "{interior} cells left out");
        assert!(inside > 300 && near > 1000 && measured > 1000, "{inside} inside, {near} near, {measured} measured");
    }

    #[test]
    fn queries_from_a_rotated_base_are_moved_into_the_map_frame() {
        use nalgebra::{Translation3, UnitQuaternion};
        let cells = [Point3::new(1.0, 0.5, 0.8), Point3::new(1.05, 0.5, 0.8)];
        let base_in_map = Isometry3::from_parts(
            Translation3::new(0.4, -0.3, 0.75),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 1.3),
        );
        let h = HumanObstacles::from_centres(&cells, 0.05, 0.1).seen_from(&base_in_map);
        let in_map = HumanObstacles::from_centres(&cells, 0.05, 0.1);
        for p_base in [Point3::new(0.5, 0.2, 0.1), Point3::new(0.1, 0.7, -0.2), Point3::new(-0.4, 0.0, 0.3)] {
            let p_map = base_in_map * p_base;
            let a = h.sphere_clearance(to_parry_point(&p_base), 0.05, 2.0).unwrap();
            let b = in_map.sphere_clearance(to_parry_point(&p_map), 0.05, 2.0).unwrap();
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    /// A box that [`HumanObstacles::keeps_box_away`] passes holds no sphere that comes within
    /// `d_adm` of a cell, whether the map's frame is the base's or not: seeded random
    /// clusters of cells, boxes and spheres inside them, spheres and caps as big as the box
    /// allows; both answers occur, and every sphere of a box passed has the cap as its
    /// clearance.
    #[test]
    fn a_box_kept_away_holds_no_sphere_near_a_cell() {
        use nalgebra::{Translation3, UnitQuaternion};
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xb0c);
        let (mut kept, mut near) = (0, 0);
        for case in 0..300 {
            let at = Point3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.0..1.5));
            let cells: Vec<Point3<f64>> = (0..20)
                .map(|_| {
                    at + Vector3::new(
                        rng.random_range(-0.2..0.2),
                        rng.random_range(-0.2..0.2),
                        rng.random_range(-0.2..0.2),
                    )
                })
                .collect();
            let mut human = HumanObstacles::from_centres(&cells, 0.05, rng.random_range(0.0..0.3));
            if case % 2 == 1 {
                let axis = nalgebra::Unit::new_normalize(Vector3::new(rng.random_range(-1.0..1.0), 0.3, 1.0));
                human = human.seen_from(&Isometry3::from_parts(
                    Translation3::new(0.2, -0.1, 0.05),
                    UnitQuaternion::from_axis_angle(&axis, rng.random_range(-3.0..3.0)),
                ));
            }
            let lo: [f32; 3] = std::array::from_fn(|k| at[k] as f32 + rng.random_range(-1.0..0.5f32));
            let hi = lo.map(|l| l + rng.random_range(0.01..0.6f32));
            if !human.keeps_box_away(lo, hi) {
                near += 1;
                continue;
            }
            kept += 1;
            for _ in 0..20 {
                let c: [f32; 3] = std::array::from_fn(|k| rng.random_range(lo[k]..=hi[k]));
                let room = (0..3).map(|k| (c[k] - lo[k]).min(hi[k] - c[k])).fold(f32::INFINITY, f32::min);
                let radius_m = room * rng.random_range(0.0..=1.0f32);
                let cap_m = (room - radius_m) * rng.random_range(0.0..=1.0f32);
                let clearance = human.sphere_clearance(Vector::from(c), radius_m, cap_m);
                assert_eq!(clearance, Ok(cap_m), "case {case}: {c:?} r {radius_m} cap {cap_m}");
            }
        }
        assert!(kept > 50 && near > 50, "{kept} kept away, {near} near");
    }
}
