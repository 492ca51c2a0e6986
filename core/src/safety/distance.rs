//! The closest human/robot pair and the direction between them (paper Eq. 4).
//!
//! The query is exact over cell centres and fast enough for 500 Hz use on large maps. It works
//! in *cell units* (cell `(x, y, z)` sits at integer coordinates `(x, y, z)`), which makes
//! cell-to-cell distances exact in `f64`, and prunes with a branch-and-bound over blocks of
//! 8 x 8 x 8 cells: a pair of blocks (or a block and a capsule) whose bounding boxes are
//! farther apart than the best pair found so far cannot hold the answer and is never opened.
//! The scratch buffers live in [`DistanceQuery`], so a query allocates nothing once warm.

use nalgebra::{Point3, Vector3};

use super::{Cell, CellState, GridGeometry, HumanSide, Label, VoxelGrid};

/// A capsule: the segment `a_m`-`b_m` inflated by `radius_m`, a sphere when `a_m == b_m`.
/// Cell frame, metres. The robot model's collision and speed geometry is a set of these.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    pub a_m: Point3<f64>,
    pub b_m: Point3<f64>,
    pub radius_m: f64,
}

impl Capsule {
    pub fn new(a_m: Point3<f64>, b_m: Point3<f64>, radius_m: f64) -> Self {
        Self { a_m, b_m, radius_m }
    }

    pub fn sphere(centre_m: Point3<f64>, radius_m: f64) -> Self {
        Self { a_m: centre_m, b_m: centre_m, radius_m }
    }
}

/// Where the robot side of the distance comes from.
#[derive(Debug, Clone, Copy)]
pub enum RobotSide<'a> {
    /// The map's occupied, robot-labelled cells (what the RS4 computes).
    Cells,
    /// The robot model's geometry at the current configuration, in the cell frame.
    Geometry(&'a [Capsule]),
}

/// The closest human and robot points of one map (Eq. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPair {
    /// Separation, m, >= 0 (0 when a human cell lies inside the robot geometry).
    pub distance_m: f64,
    /// Centre of the closest human-side cell, cell frame, m.
    pub human_m: Point3<f64>,
    /// Closest robot point: a robot cell's centre, or the point of the capsule surface nearest
    /// to `human_m`. Cell frame, m.
    pub robot_m: Point3<f64>,
    /// `n_RH = (x_H - x_R) / |x_H - x_R|`, the unit vector from robot to human; zero when the
    /// two points coincide (then the distance is 0 and the bound stops the robot anyway).
    pub n_rh: Vector3<f64>,
    /// Cells on the human side of the map.
    pub human_cells: usize,
}

/// The outcome of a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Proximity {
    /// No human-side cell: no speed limit from SSM.
    NoHuman,
    /// Human cells but no robot to measure from (no robot cells, or no geometry).
    NoRobot {
        human_cells: usize,
    },
    Pair(ClosestPair),
}

/// Block side, cells. 8 keeps a block's points in a few cache lines and a 200 x 200 x 100 map
/// at 8,125 blocks.
const BLOCK: u32 = 8;

const HUMAN: u8 = 1;
const ROBOT: u8 = 2;

/// Reusable state for closest-pair queries.
#[derive(Debug, Default)]
pub struct DistanceQuery {
    human_idx: Vec<u32>,
    robot_idx: Vec<u32>,
    human: PointSet,
    robot: PointSet,
    block_of: Vec<u32>,
    counts: Vec<u32>,
    candidates: Vec<(f64, u32)>,
    capsules: Vec<CellCapsule>,
}

/// Points in cell units, sorted by block, with the blocks' tight bounding boxes.
#[derive(Debug, Default)]
struct PointSet {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    blocks: Vec<Block>,
}

#[derive(Debug, Clone, Copy)]
struct Block {
    lo: [f64; 3],
    hi: [f64; 3],
    start: u32,
    end: u32,
}

/// The best pair so far: a signed distance in cell units, the human point and the robot point.
#[derive(Debug, Clone, Copy)]
struct Best {
    dist: f64,
    human: u32,
    /// Robot point index (cells) or capsule index (geometry).
    robot: u32,
}

impl DistanceQuery {
    pub fn new() -> Self {
        Self::default()
    }

    /// The closest pair between the map's human side and the robot side.
    ///
    /// Geometry given in [`RobotSide::Geometry`] is in the map's cell frame.
    pub fn closest(&mut self, grid: &VoxelGrid, human_side: HumanSide, robot: RobotSide<'_>) -> Proximity {
        let g = *grid.geometry();
        let want_robot_cells = matches!(robot, RobotSide::Cells);
        scan(grid.bytes(), human_side, want_robot_cells, &mut self.human_idx, &mut self.robot_idx);
        let human_cells = self.human_idx.len();
        if human_cells == 0 {
            return Proximity::NoHuman;
        }
        cluster(&g, &self.human_idx, &mut self.block_of, &mut self.counts, &mut self.human);
        match robot {
            RobotSide::Cells => {
                if self.robot_idx.is_empty() {
                    return Proximity::NoRobot { human_cells };
                }
                cluster(&g, &self.robot_idx, &mut self.block_of, &mut self.counts, &mut self.robot);
                let best = closest_points(&self.human, &self.robot, &mut self.candidates);
                let h = self.human.point(best.human);
                let r = self.robot.point(best.robot);
                Proximity::Pair(pair_in_metres(&g, h, r, 0.0, best.dist, human_cells))
            }
            RobotSide::Geometry(capsules) => {
                if capsules.is_empty() {
                    return Proximity::NoRobot { human_cells };
                }
                self.capsules.clear();
                self.capsules.extend(capsules.iter().map(|c| CellCapsule::new(&g, c)));
                let best = closest_capsule(&self.human, &self.capsules, &mut self.candidates);
                let h = self.human.point(best.human);
                let cap = &self.capsules[best.robot as usize];
                let (q, _) = cap.nearest(h);
                Proximity::Pair(pair_in_metres(&g, h, q, cap.r, best.dist, human_cells))
            }
        }
    }
}

/// Converts a pair found in cell units: `q` is the robot point at the core of the geometry,
/// `r` the radius (cell units) around it, `dist` the signed distance in cell units.
fn pair_in_metres(g: &GridGeometry, h: [f64; 3], q: [f64; 3], r: f64, dist: f64, human_cells: usize) -> ClosestPair {
    let to_m = |p: [f64; 3]| {
        Point3::new(
            g.origin_m.x + (p[0] + 0.5) * g.resolution_m,
            g.origin_m.y + (p[1] + 0.5) * g.resolution_m,
            g.origin_m.z + (p[2] + 0.5) * g.resolution_m,
        )
    };
    let human_m = to_m(h);
    let core_m = to_m(q);
    let d = human_m - core_m;
    let norm = d.norm();
    let n_rh = if norm > 0.0 { d / norm } else { Vector3::zeros() };
    ClosestPair {
        distance_m: dist.max(0.0) * g.resolution_m,
        human_m,
        robot_m: core_m + n_rh * (r * g.resolution_m),
        n_rh,
        human_cells,
    }
}

/// The indices of the human-side cells of `grid`, in order, into `out`: the scan of
/// [`DistanceQuery::closest`], for the planner's human obstacles.
pub(crate) fn human_cells(grid: &VoxelGrid, side: HumanSide, out: &mut Vec<u32>) {
    scan(grid.bytes(), side, false, out, &mut Vec::new());
}

/// Collects the indices of human-side cells and, if asked, of occupied robot cells.
fn scan(bytes: &[u8], side: HumanSide, robot_cells: bool, human: &mut Vec<u32>, robot: &mut Vec<u32>) {
    human.clear();
    robot.clear();
    let mut class = [0u8; 256];
    for (b, c) in class.iter_mut().enumerate() {
        let Some(cell) = u8::try_from(b).ok().and_then(Cell::from_byte) else { continue };
        if side.contains(cell) {
            *c |= HUMAN;
        }
        if robot_cells && cell.state() == CellState::Occupied && cell.label() == Label::Robot {
            *c |= ROBOT;
        }
    }
    let mut push = |i: usize, b: u8| {
        let c = class[b as usize];
        if c & HUMAN != 0 {
            human.push(i as u32);
        }
        if c & ROBOT != 0 {
            robot.push(i as u32);
        }
    };
    let interesting = WordTest::new(side, robot_cells);
    // Most of a map is free space and most of the rest static scene: skip 64 free cells with
    // one vectorised test, then test eight cells at once, and visit single bytes only in words
    // that hold a cell of interest.
    let mut blocks = bytes.chunks_exact(64);
    for (n, block) in blocks.by_ref().enumerate() {
        if block.iter().fold(0u8, |acc, &b| acc | b) & 0b11 == 0 {
            continue;
        }
        for (w, chunk) in block.chunks_exact(8).enumerate() {
            let word =
                u64::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3], chunk[4], chunk[5], chunk[6], chunk[7]]);
            if word & STATE_BITS == 0 || !interesting.any(word) {
                continue;
            }
            let base = n * 64 + w * 8;
            for (k, &b) in chunk.iter().enumerate() {
                push(base + k, b);
            }
        }
    }
    let base = bytes.len() - blocks.remainder().len();
    for (k, &b) in blocks.remainder().iter().enumerate() {
        push(base + k, b);
    }
}

/// The state bits of eight cells; zero means eight free cells.
const STATE_BITS: u64 = 0x0303_0303_0303_0303;

/// A test of eight cell bytes at once (SWAR): does the word hold a human-side cell, or a robot
/// cell when those are wanted? Exact for "none" (it never skips a cell of interest).
#[derive(Debug, Clone, Copy)]
struct WordTest {
    occluded: bool,
    exact: [u64; 3],
    n_exact: usize,
}

const LOW: u64 = 0x0101_0101_0101_0101;
const HIGH: u64 = 0x8080_8080_8080_8080;

impl WordTest {
    fn new(side: HumanSide, robot_cells: bool) -> Self {
        let human_occupied = Cell::new(CellState::Occupied, Label::Human).byte();
        let human_occluded = Cell::new(CellState::Occluded, Label::Human).byte();
        let robot = Cell::new(CellState::Occupied, Label::Robot).byte();
        let mut exact = [0u64; 3];
        let mut n_exact = 0;
        let mut add = |b: u8| {
            exact[n_exact] = LOW * u64::from(b);
            n_exact += 1;
        };
        add(human_occupied);
        if !side.include_occluded {
            add(human_occluded);
        }
        if robot_cells {
            add(robot);
        }
        Self { occluded: side.include_occluded, exact, n_exact }
    }

    #[inline]
    fn any(&self, w: u64) -> bool {
        // State 2 (occluded) is bit 1 set, bit 0 clear, in some byte.
        if self.occluded && (w >> 1) & !w & LOW != 0 {
            return true;
        }
        self.exact[..self.n_exact].iter().any(|&splat| has_zero_byte(w ^ splat))
    }
}

/// Whether any byte of `x` is zero (the classic exact test for existence).
#[inline]
fn has_zero_byte(x: u64) -> bool {
    x.wrapping_sub(LOW) & !x & HIGH != 0
}

/// Sorts cell indices into blocks (a counting sort: linear, no allocation once warm).
fn cluster(g: &GridGeometry, idx: &[u32], block_of: &mut Vec<u32>, counts: &mut Vec<u32>, out: &mut PointSet) {
    let nb = g.size.map(|s| s.div_ceil(BLOCK) as usize);
    counts.clear();
    counts.resize(nb[0] * nb[1] * nb[2] + 1, 0);
    block_of.clear();
    for &i in idx {
        let [x, y, z] = g.coords(i as usize);
        let b = (x / BLOCK) as usize + nb[0] * ((y / BLOCK) as usize + nb[1] * (z / BLOCK) as usize);
        block_of.push(b as u32);
        counts[b + 1] += 1;
    }
    for b in 1..counts.len() {
        counts[b] += counts[b - 1];
    }
    let n = idx.len();
    for v in [&mut out.x, &mut out.y, &mut out.z] {
        v.clear();
        v.resize(n, 0.0);
    }
    // `counts[b]` is now the start of block b; advance it as points are placed.
    for (&i, &b) in idx.iter().zip(block_of.iter()) {
        let [x, y, z] = g.coords(i as usize);
        let slot = &mut counts[b as usize];
        let at = *slot as usize;
        *slot += 1;
        out.x[at] = f64::from(x);
        out.y[at] = f64::from(y);
        out.z[at] = f64::from(z);
    }
    // After placing, counts[b] is the end of block b; block b starts at counts[b - 1].
    out.blocks.clear();
    let mut start = 0u32;
    for &end in &counts[..counts.len() - 1] {
        if end > start {
            let (s, e) = (start as usize, end as usize);
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for (k, axis) in [&out.x, &out.y, &out.z].into_iter().enumerate() {
                for &v in &axis[s..e] {
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
            out.blocks.push(Block { lo, hi, start, end });
        }
        start = end;
    }
}

impl PointSet {
    fn point(&self, i: u32) -> [f64; 3] {
        let i = i as usize;
        [self.x[i], self.y[i], self.z[i]]
    }
}

/// Distance between two axis-aligned boxes (0 when they overlap).
#[inline]
fn box_distance(lo_a: &[f64; 3], hi_a: &[f64; 3], lo_b: &[f64; 3], hi_b: &[f64; 3]) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let gap = (lo_b[k] - hi_a[k]).max(lo_a[k] - hi_b[k]).max(0.0);
        d2 += gap * gap;
    }
    d2.sqrt()
}

/// Branch and bound over the human blocks: `bound` is each block's distance to the whole
/// robot side (a lower bound for every robot point), `open` measures a block exactly against
/// the robot side and improves `best`. The nearest block seeds the bound; then only blocks
/// nearer than the best pair are opened, nearest first.
fn branch_and_bound(
    h: &PointSet,
    candidates: &mut Vec<(f64, u32)>,
    bound: impl Fn(&Block) -> f64,
    mut open: impl FnMut(&Block, &mut Best),
) -> Best {
    let mut best = Best { dist: f64::INFINITY, human: 0, robot: 0 };
    candidates.clear();
    candidates.extend(h.blocks.iter().enumerate().map(|(i, b)| (bound(b), i as u32)));
    let Some(&(_, first)) = candidates.iter().min_by(|x, y| x.0.total_cmp(&y.0)) else { return best };
    open(&h.blocks[first as usize], &mut best);
    candidates.retain(|c| c.0 < best.dist && c.1 != first);
    candidates.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    for &(lb, i) in candidates.iter() {
        if lb >= best.dist {
            break;
        }
        open(&h.blocks[i as usize], &mut best);
    }
    best
}

/// The box around a set of boxes.
fn union_box(boxes: impl Iterator<Item = ([f64; 3], [f64; 3])>) -> ([f64; 3], [f64; 3]) {
    boxes.fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(lo, hi), (l, u)| {
        ([0, 1, 2].map(|k| lo[k].min(l[k])), [0, 1, 2].map(|k| hi[k].max(u[k])))
    })
}

/// Closest pair between two point sets (cells to cells).
fn closest_points(h: &PointSet, r: &PointSet, candidates: &mut Vec<(f64, u32)>) -> Best {
    let (rlo, rhi) = union_box(r.blocks.iter().map(|b| (b.lo, b.hi)));
    branch_and_bound(
        h,
        candidates,
        |b| box_distance(&b.lo, &b.hi, &rlo, &rhi),
        |bh, best| {
            for br in &r.blocks {
                if box_distance(&bh.lo, &bh.hi, &br.lo, &br.hi) >= best.dist {
                    continue;
                }
                let mut best_d2 = best.dist * best.dist;
                let mut improved = false;
                for p in bh.start..bh.end {
                    let (px, py, pz) = (h.x[p as usize], h.y[p as usize], h.z[p as usize]);
                    for q in br.start..br.end {
                        let q = q as usize;
                        let (dx, dy, dz) = (px - r.x[q], py - r.y[q], pz - r.z[q]);
                        let d2 = dx * dx + dy * dy + dz * dz;
                        if d2 < best_d2 {
                            best_d2 = d2;
                            best.human = p;
                            best.robot = q as u32;
                            improved = true;
                        }
                    }
                }
                if improved {
                    best.dist = best_d2.sqrt();
                }
            }
        },
    )
}

/// A capsule in cell units.
#[derive(Debug, Clone, Copy)]
struct CellCapsule {
    a: [f64; 3],
    ab: [f64; 3],
    inv_len2: f64,
    r: f64,
    lo: [f64; 3],
    hi: [f64; 3],
}

impl CellCapsule {
    fn new(g: &GridGeometry, c: &Capsule) -> Self {
        let to_cells = |p: &Point3<f64>| [0, 1, 2].map(|k| (p[k] - g.origin_m[k]) / g.resolution_m - 0.5);
        let a = to_cells(&c.a_m);
        let b = to_cells(&c.b_m);
        let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
        Self {
            a,
            ab,
            inv_len2: if len2 > 0.0 { 1.0 / len2 } else { 0.0 },
            r: c.radius_m / g.resolution_m,
            lo: [0, 1, 2].map(|k| a[k].min(b[k])),
            hi: [0, 1, 2].map(|k| a[k].max(b[k])),
        }
    }

    /// The point of the segment nearest to `p`, and the squared distance to it.
    #[inline]
    fn nearest(&self, p: [f64; 3]) -> ([f64; 3], f64) {
        let ap = [p[0] - self.a[0], p[1] - self.a[1], p[2] - self.a[2]];
        let t = ((ap[0] * self.ab[0] + ap[1] * self.ab[1] + ap[2] * self.ab[2]) * self.inv_len2).clamp(0.0, 1.0);
        let q = [self.a[0] + t * self.ab[0], self.a[1] + t * self.ab[1], self.a[2] + t * self.ab[2]];
        let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        (q, d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    }
}

/// Closest pair between a point set and capsules; distances are signed (negative inside).
fn closest_capsule(h: &PointSet, caps: &[CellCapsule], candidates: &mut Vec<(f64, u32)>) -> Best {
    let (lo, hi) = union_box(caps.iter().map(|c| (c.lo, c.hi)));
    let r_max = caps.iter().map(|c| c.r).fold(0.0, f64::max);
    // The segments' boxes lie inside the capsules, so these bounds never overestimate.
    branch_and_bound(
        h,
        candidates,
        |b| box_distance(&b.lo, &b.hi, &lo, &hi) - r_max,
        |b, best| {
            for (j, c) in caps.iter().enumerate() {
                if box_distance(&b.lo, &b.hi, &c.lo, &c.hi) - c.r >= best.dist {
                    continue;
                }
                // Compare squared distances to the segment against (best + r)^2: one sqrt per block.
                let reach = best.dist + c.r;
                let mut best_d2 = if reach > 0.0 { reach * reach } else { 0.0 };
                let mut found = None;
                for p in b.start..b.end {
                    let i = p as usize;
                    let (_, d2) = c.nearest([h.x[i], h.y[i], h.z[i]]);
                    if d2 < best_d2 {
                        best_d2 = d2;
                        found = Some(p);
                    }
                }
                if let Some(p) = found {
                    let d = best_d2.sqrt() - c.r;
                    if d < best.dist {
                        *best = Best { dist: d, human: p, robot: j as u32 };
                    }
                }
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::CellState;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const HUMAN_CELL: Cell = Cell::new(CellState::Occupied, Label::Human);
    const ROBOT_CELL: Cell = Cell::new(CellState::Occupied, Label::Robot);
    const BLIND: Cell = Cell::new(CellState::Occluded, Label::Unknown);

    fn grid(size: [u32; 3], res: f64) -> VoxelGrid {
        let g = GridGeometry { origin_m: Point3::new(-0.3, 0.2, -0.1), resolution_m: res, size };
        VoxelGrid::filled(0, "cell", g, Cell::FREE).unwrap()
    }

    fn pair(p: Proximity) -> ClosestPair {
        match p {
            Proximity::Pair(p) => p,
            other => panic!("expected a pair, got {other:?}"),
        }
    }

    #[test]
    fn two_cells_by_hand() {
        let mut g = grid([10, 10, 10], 0.1);
        g.set([1, 1, 1], ROBOT_CELL);
        g.set([4, 5, 1], HUMAN_CELL);
        let p = pair(DistanceQuery::new().closest(&g, HumanSide::default(), RobotSide::Cells));
        assert!((p.distance_m - 0.5).abs() < 1e-12);
        assert!((p.n_rh - Vector3::new(0.6, 0.8, 0.0)).norm() < 1e-12);
        assert!((p.human_m - g.geometry().centre_m([4, 5, 1])).norm() < 1e-12);
        assert!((p.robot_m - g.geometry().centre_m([1, 1, 1])).norm() < 1e-12);
        assert_eq!(p.human_cells, 1);
    }

    #[test]
    fn sphere_and_capsule_by_hand() {
        let mut g = grid([20, 20, 20], 0.05);
        g.set([10, 10, 10], HUMAN_CELL);
        let h = g.geometry().centre_m([10, 10, 10]);
        let s = [Capsule::sphere(h + Vector3::new(0.0, 0.0, -0.5), 0.1)];
        let p = pair(DistanceQuery::new().closest(&g, HumanSide::default(), RobotSide::Geometry(&s)));
        assert!((p.distance_m - 0.4).abs() < 1e-12);
        assert!((p.n_rh - Vector3::z()).norm() < 1e-12);
        assert!((p.robot_m - (h - Vector3::new(0.0, 0.0, 0.4))).norm() < 1e-12);
        // A capsule passing beside the cell: the nearest point is in its interior.
        let c = [Capsule::new(h + Vector3::new(-1.0, 0.3, 0.0), h + Vector3::new(1.0, 0.3, 0.0), 0.05)];
        let p = pair(DistanceQuery::new().closest(&g, HumanSide::default(), RobotSide::Geometry(&c)));
        assert!((p.distance_m - 0.25).abs() < 1e-12);
        assert!((p.n_rh + Vector3::y()).norm() < 1e-12);
        // Inside the geometry: distance 0.
        let inside = [Capsule::sphere(h + Vector3::new(0.01, 0.0, 0.0), 0.2)];
        let p = pair(DistanceQuery::new().closest(&g, HumanSide::default(), RobotSide::Geometry(&inside)));
        assert_eq!(p.distance_m, 0.0);
    }

    #[test]
    fn empty_sides() {
        let mut g = grid([6, 6, 6], 0.1);
        let mut q = DistanceQuery::new();
        g.set([0, 0, 0], ROBOT_CELL);
        assert_eq!(q.closest(&g, HumanSide::default(), RobotSide::Cells), Proximity::NoHuman);
        g.set([5, 5, 5], BLIND);
        assert_eq!(
            q.closest(&g, HumanSide { include_occluded: false, ..HumanSide::default() }, RobotSide::Cells),
            Proximity::NoHuman
        );
        assert!(matches!(q.closest(&g, HumanSide::default(), RobotSide::Cells), Proximity::Pair(_)));
        g.set([0, 0, 0], Cell::FREE);
        assert_eq!(q.closest(&g, HumanSide::default(), RobotSide::Cells), Proximity::NoRobot { human_cells: 1 });
        assert_eq!(
            q.closest(&g, HumanSide::default(), RobotSide::Geometry(&[])),
            Proximity::NoRobot { human_cells: 1 }
        );
    }

    /// Minimum over all pairs, the definition the fast query must meet.
    fn brute_cells(g: &VoxelGrid, side: HumanSide) -> Option<f64> {
        let geo = g.geometry();
        let humans: Vec<_> =
            g.non_free().filter(|(_, c)| side.contains(*c)).map(|(i, _)| geo.centre_m(geo.coords(i))).collect();
        let robots: Vec<_> = g
            .non_free()
            .filter(|(_, c)| c.state() == CellState::Occupied && c.label() == Label::Robot)
            .map(|(i, _)| geo.centre_m(geo.coords(i)))
            .collect();
        humans.iter().flat_map(|h| robots.iter().map(move |r| (h - r).norm())).min_by(f64::total_cmp)
    }

    fn point_segment_m(p: &Point3<f64>, c: &Capsule) -> f64 {
        let ab = c.b_m - c.a_m;
        let t = if ab.norm_squared() > 0.0 { ((p - c.a_m).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
        ((p - (c.a_m + ab * t)).norm() - c.radius_m).max(0.0)
    }

    fn random_grid(rng: &mut ChaCha8Rng) -> VoxelGrid {
        let size = [rng.random_range(1..40), rng.random_range(1..40), rng.random_range(1..25)];
        let mut g = grid(size, rng.random_range(0.01..0.2));
        let n = g.geometry().cell_count();
        let fill = rng.random_range(0.0..0.2);
        let cells = [
            HUMAN_CELL,
            ROBOT_CELL,
            BLIND,
            Cell::new(CellState::Occupied, Label::Static),
            Cell::new(CellState::Occluded, Label::Human),
        ];
        for i in 0..n {
            if rng.random_bool(fill) {
                let xyz = g.geometry().coords(i);
                g.set(xyz, cells[rng.random_range(0..cells.len())]);
            }
        }
        g
    }

    #[test]
    fn cells_match_brute_force_on_seeded_random_grids() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5afe);
        let mut q = DistanceQuery::new();
        for case in 0..300 {
            let g = random_grid(&mut rng);
            for side in [
                HumanSide::default(),
                HumanSide { include_occluded: false, ..HumanSide::default() },
                HumanSide { include_robot_shadow: false, ..HumanSide::default() },
            ] {
                let expected = brute_cells(&g, side);
                match q.closest(&g, side, RobotSide::Cells) {
                    Proximity::Pair(p) => {
                        let e = expected.expect("query found a pair, brute force none");
                        assert!((p.distance_m - e).abs() < 1e-9, "case {case}: {} vs {e}", p.distance_m);
                        assert!(((p.human_m - p.robot_m).norm() - p.distance_m).abs() < 1e-9);
                        let hc = g.get(g.geometry().cell_of(&p.human_m).unwrap()).unwrap();
                        assert!(side.contains(hc), "case {case}: returned a non-human cell");
                    }
                    other => assert!(expected.is_none(), "case {case}: {other:?} but brute force {expected:?}"),
                }
            }
        }
    }

    #[test]
    fn capsules_match_brute_force_on_seeded_random_grids() {
        let mut rng = ChaCha8Rng::seed_from_u64(0xcab5);
        let mut q = DistanceQuery::new();
        for case in 0..300 {
            let g = random_grid(&mut rng);
            let geo = *g.geometry();
            let extent = geo.size.map(|s| f64::from(s) * geo.resolution_m);
            let point = |rng: &mut ChaCha8Rng| {
                Point3::new(
                    geo.origin_m.x + rng.random_range(-0.5..1.5) * extent[0],
                    geo.origin_m.y + rng.random_range(-0.5..1.5) * extent[1],
                    geo.origin_m.z + rng.random_range(-0.5..1.5) * extent[2],
                )
            };
            let caps: Vec<_> = (0..rng.random_range(1..41))
                .map(|_| {
                    let a = point(&mut rng);
                    let b = if rng.random_bool(0.5) { a } else { point(&mut rng) };
                    Capsule::new(a, b, rng.random_range(0.0..0.3))
                })
                .collect();
            let side = HumanSide::default();
            let expected = g
                .non_free()
                .filter(|(_, c)| side.contains(*c))
                .flat_map(|(i, _)| caps.iter().map(move |c| point_segment_m(&geo.centre_m(geo.coords(i)), c)))
                .min_by(f64::total_cmp);
            match q.closest(&g, side, RobotSide::Geometry(&caps)) {
                Proximity::Pair(p) => {
                    let e = expected.unwrap();
                    assert!((p.distance_m - e).abs() < 1e-9, "case {case}: {} vs {e}", p.distance_m);
                    if p.distance_m > 0.0 {
                        assert!(((p.human_m - p.robot_m).norm() - p.distance_m).abs() < 1e-9);
                        assert!((p.n_rh.norm() - 1.0).abs() < 1e-12);
                    }
                }
                Proximity::NoHuman => assert!(expected.is_none()),
                Proximity::NoRobot { .. } => panic!("capsules given"),
            }
        }
    }
}
