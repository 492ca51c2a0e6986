//! A depth camera ray-cast through the simulated cell into a voxel map of its own.
//!
//! Each ray marks the cells it crosses as free up to its first hit, and the hit cell with the
//! hit's label; cells behind a hit, and cells no ray reaches, are occluded for this camera.
//! Behind the robot they are occluded *robot*: the robot's shadow, which the safety layer
//! masks with the robot's model (`HumanSide::include_robot_shadow`), as such systems do;
//! behind anything else they are occluded *unknown*, where a person may hide. Cells inside the
//! static scene's solids are the known scene (occupied, static). Per cell of one camera:
//! a human hit wins over any other hit, a hit over free, free over occluded, and a cell that is
//! behind the robot for one ray and behind something else for another is unknown.
//!
//! The camera, the grid and the static scene never move, so each ray is walked once through
//! the grid (a 3-D DDA), when the camera is made, and what it crosses and marks in the empty
//! cell is kept: 16 bytes per cell crossed, as many crossings as the rays' lengths in cells
//! add up to (1.2 million for the five cameras of `datasets/sessions/ima`). A capture costs,
//! per ray, the hit test against the bodies and the noise draw; only where its marks differ
//! from the empty cell's (a body cuts it, it drops out, or its noise moves the hit into
//! another cell) does it touch the cells, and then only those that differ. Beyond that, one
//! pass over the grid turns the marks into cell bytes. The result is the very map a walk of
//! every ray gives (tested).
//!
//! Cell frame, metres.

use nalgebra::{Point3, Vector3};
use rand::RngExt;

use super::rays::{Bounds, FixedRay, RayScene};
use crate::safety::{Cell, CellState, GridGeometry, Label, SafetyError, VoxelGrid};

/// A depth camera's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    pub name: String,
    /// Optical centre, cell frame, m.
    pub origin_m: Point3<f64>,
    /// The point the optical axis goes through, cell frame, m.
    pub look_at_m: Point3<f64>,
    /// Horizontal and vertical field of view, degrees.
    pub fov_deg: [f64; 2],
    /// Rays along the horizontal and the vertical.
    pub rays: [u32; 2],
    /// Farthest depth measured, m.
    pub range_m: f64,
    /// Standard deviation of the depth noise, m (Gaussian, from the world's seeded generator).
    pub noise_m: f64,
    /// Probability that a ray returns nothing (a pixel without depth).
    pub dropout: f64,
}

/// A camera fixed in a cell, ready to cast. It never moves, and neither do the grid and the
/// static scene, so what each ray crosses, and what it marks when it meets only the static
/// scene, are worked out once, when the camera is made. A capture then asks where the bodies
/// cut each ray and where the noise puts its hit, and walks again only the rays whose marks
/// differ from that empty cell's: those the bodies cut, those that drop out, and those whose
/// noise moves the hit into another cell.
#[derive(Debug, Clone)]
pub struct Camera {
    pub model: CameraModel,
    geometry: GridGeometry,
    rays: Vec<FixedRay>,
    /// Ray `k` crosses the cells `crossings[span[k]..span[k + 1]]`, in order, out to the
    /// grid's edge, entering the first at `t_in_m[k]`.
    span: Vec<usize>,
    crossings: Vec<Crossing>,
    t_in_m: Vec<f64>,
    /// What each ray marks in the empty cell, with no noise...
    empty: Vec<Stroke>,
    /// ... and the stretch `[lo, hi)` of distances to the static scene that give the same marks.
    empty_keeps_m: Vec<[f64; 2]>,
    /// Per cell, how many rays of the empty cell mark it with each of [`EMPTY_MARKS`].
    empty_counts: Vec<[u32; 3]>,
    /// The capture being built: the empty cell's counts less the rays walked again...
    counts: Vec<[u32; 3]>,
    /// ... and the marks of the rays walked again (`SEEN_FREE` and the other bits).
    marks: Vec<u8>,
}

const SEEN_FREE: u8 = 1;
const HIT_HUMAN: u8 = 2;
const HIT_ROBOT: u8 = 4;
const HIT_STATIC: u8 = 8;
const BEHIND_ROBOT: u8 = 16;
const BEHIND_OTHER: u8 = 32;
/// The marks a ray leaves in the empty cell.
const EMPTY_MARKS: [u8; 3] = [SEEN_FREE, HIT_STATIC, BEHIND_OTHER];

/// What one ray marks along its cells: `SEEN_FREE` the first `free`, then `at` the next, then
/// `behind` the rest (a zero mark leaves a cell alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Stroke {
    free: usize,
    at: u8,
    behind: u8,
}

impl Stroke {
    const NONE: Stroke = Stroke { free: 0, at: 0, behind: 0 };

    /// The mark of the ray's `i`-th cell.
    fn mark(&self, i: usize) -> u8 {
        match i.cmp(&self.free) {
            std::cmp::Ordering::Less => SEEN_FREE,
            std::cmp::Ordering::Equal => self.at,
            std::cmp::Ordering::Greater => self.behind,
        }
    }

    /// The ray's cells, of `n`, where this stroke and `other` may mark differently: both
    /// mark the cells before the nearer hit free, and the same past the farther if their
    /// marks behind agree.
    fn differs_from(&self, other: &Stroke, n: usize) -> std::ops::Range<usize> {
        let lo = self.free.min(other.free).min(n);
        let hi = if self.behind == other.behind { (self.free.max(other.free) + 1).min(n) } else { n };
        lo..hi
    }

    /// Calls `mark(cell, mark)` for the cells `cells[range]` this stroke marks.
    fn paint(&self, cells: &[Crossing], range: std::ops::Range<usize>, mut mark: impl FnMut(usize, u8)) {
        for i in range {
            let m = self.mark(i);
            if m != 0 {
                mark(cells[i].cell as usize, m);
            }
        }
    }
}

/// A cell a ray crosses, and where the ray leaves it (m along the ray). One record for both,
/// so that looking at a ray's hit costs one cache line, not two.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    t_out_m: f64,
    cell: u32,
}

/// Where `counts` keeps a mark of [`EMPTY_MARKS`].
fn slot(mark: u8) -> usize {
    EMPTY_MARKS.iter().position(|&m| m == mark).expect("a mark of the empty cell")
}

/// A ray's hit as the map sees it: where, the hit cell's mark and the mark behind it.
#[derive(Debug, Clone, Copy)]
struct Seen {
    t_m: f64,
    at: u8,
    behind: u8,
}

impl Camera {
    /// The camera `model` over `geometry`, in a cell whose static scene is `scene`'s.
    pub fn new(model: CameraModel, geometry: &GridGeometry, scene: &RayScene) -> Self {
        let o = model.origin_m;
        let forward = (model.look_at_m - o).normalize();
        // Up is the cell's z; a camera looking straight down takes the cell's y as its up.
        let right = forward.cross(&Vector3::z()).try_normalize(1e-9).unwrap_or_else(Vector3::x);
        let up = right.cross(&forward);
        let [nx, ny] = model.rays;
        let tan_h = (model.fov_deg[0].to_radians() * 0.5).tan();
        let tan_v = (model.fov_deg[1].to_radians() * 0.5).tan();
        let grid = grid_bounds(geometry);
        let n = nx as usize * ny as usize;
        let mut camera = Self {
            geometry: *geometry,
            rays: Vec::with_capacity(n),
            span: Vec::with_capacity(n + 1),
            crossings: Vec::new(),
            t_in_m: Vec::with_capacity(n),
            empty: Vec::with_capacity(n),
            empty_keeps_m: Vec::with_capacity(n),
            empty_counts: vec![[0; 3]; geometry.cell_count()],
            counts: Vec::new(),
            marks: Vec::new(),
            model,
        };
        camera.span.push(0);
        for j in 0..ny {
            let v = (1.0 - 2.0 * (f64::from(j) + 0.5) / f64::from(ny)) * tan_v;
            for i in 0..nx {
                let u = (2.0 * (f64::from(i) + 0.5) / f64::from(nx) - 1.0) * tan_h;
                let d = (forward + right * u + up * v).normalize();
                camera.rays.push(scene.fixed_ray(o, d, camera.model.range_m));
                let inv_d = d.map(|v| 1.0 / v);
                let t_in = match grid.clip(&o, &inv_d, f64::INFINITY) {
                    Some((t_in, t_out)) => {
                        walk_cells(geometry, &o, &d, t_in, t_out, |index, _, t1| {
                            camera.crossings.push(Crossing { t_out_m: t1, cell: index as u32 });
                        });
                        t_in
                    }
                    None => f64::INFINITY,
                };
                camera.t_in_m.push(t_in);
                camera.span.push(camera.crossings.len());
            }
        }
        for k in 0..camera.rays.len() {
            let hit = camera.rays[k].static_hit_m().map(|t_m| Seen { t_m, at: HIT_STATIC, behind: BEHIND_OTHER });
            let stroke = camera.stroke(k, hit, 0);
            let (counts, cells) = (&mut camera.empty_counts, &camera.crossings[camera.span[k]..camera.span[k + 1]]);
            stroke.paint(cells, 0..cells.len(), |c, mark| counts[c][slot(mark)] += 1);
            camera.empty_keeps_m.push(camera.keeps(k, &stroke));
            camera.empty.push(stroke);
        }
        camera
    }

    /// The most memory the camera `model` over `geometry` keeps, bytes, known before it is
    /// made: per ray, its static hits, where it enters the grid and what it marks there, and
    /// the cells it crosses to the grid's edge (a walk steps one cell along one axis at a
    /// time, so it crosses fewer cells than the grid's sizes add up to); per cell, the empty
    /// cell's counts and a capture's counts and marks.
    pub fn worst_bytes(model: &CameraModel, geometry: &GridGeometry) -> f64 {
        let per_ray = size_of::<FixedRay>() + size_of::<usize>() + size_of::<f64>() + size_of::<Stroke>();
        let per_ray = (per_ray + size_of::<[f64; 2]>()) as f64;
        let crossed: f64 = geometry.size.iter().map(|&s| f64::from(s)).sum();
        let per_cell = (2 * size_of::<[u32; 3]>() + size_of::<u8>()) as f64;
        let rays = f64::from(model.rays[0]) * f64::from(model.rays[1]);
        rays * (per_ray + crossed * size_of::<Crossing>() as f64) + geometry.cell_count() as f64 * per_cell
    }

    /// The stretch `[lo, hi)` of distances at which a hit on the static scene gives ray `k`
    /// the marks `stroke` (a stroke of such a hit): the hit stays in the same cell, and on the
    /// same side of the grid's edge.
    fn keeps(&self, k: usize, stroke: &Stroke) -> [f64; 2] {
        let t_out = |i: usize| self.crossings_of(k)[i].t_out_m;
        let t_in = self.t_in_m[k];
        let free = stroke.free;
        let lo = match free {
            0 if stroke.at == HIT_STATIC => t_in,
            0 => f64::NEG_INFINITY,
            _ => t_out(free - 1),
        };
        let hi = if free == 0 && stroke.at == BEHIND_OTHER {
            t_in
        } else if free < self.crossings_of(k).len() {
            t_out(free)
        } else {
            f64::INFINITY
        };
        [lo, hi]
    }

    pub fn ray_count(&self) -> usize {
        self.rays.len()
    }

    fn crossings_of(&self, k: usize) -> &[Crossing] {
        &self.crossings[self.span[k]..self.span[k + 1]]
    }

    /// What ray `k` marks when it sees `hit` (or nothing within range): free up to the hit,
    /// the hit's cell, and behind it, unseeing, to the grid's edge. The search for the hit's
    /// cell starts at the ray's `near`-th cell: a noisy hit is near the noiseless one.
    fn stroke(&self, k: usize, hit: Option<Seen>, near: usize) -> Stroke {
        let cells = self.crossings_of(k);
        let t_in = self.t_in_m[k];
        let range_m = self.model.range_m;
        // The number of cells the ray leaves at or before `t_m`, and the first cells are left
        // first.
        let left_by = |t_m: f64, strict: bool| {
            let before = |c: &Crossing| if strict { c.t_out_m < t_m } else { c.t_out_m <= t_m };
            let mut i = near.min(cells.len());
            while i > 0 && !before(&cells[i - 1]) {
                i -= 1;
            }
            while i < cells.len() && before(&cells[i]) {
                i += 1;
            }
            i
        };
        let Some(hit) = hit else {
            // Seen free as far as the camera reaches: the cells entered within range (cell
            // `i` is entered where cell `i - 1` is left).
            let free =
                if cells.is_empty() || t_in >= range_m { 0 } else { (left_by(range_m, true) + 1).min(cells.len()) };
            return Stroke { free, ..Stroke::NONE };
        };
        let free = left_by(hit.t_m, false);
        if free == cells.len() {
            return Stroke { free, ..Stroke::NONE };
        }
        let entered_m = if free == 0 { t_in } else { cells[free - 1].t_out_m };
        let at = if entered_m <= hit.t_m { hit.at } else { hit.behind };
        Stroke { free, at, behind: hit.behind }
    }

    /// The camera's map at `stamp_ns` of the bodies in `scene` (whose static scene must be
    /// the one the camera was made in). `solid` holds the indices of the cells inside the
    /// static scene ([`solid_cells`]).
    pub fn capture(
        &mut self,
        scene: &RayScene,
        solid: &[usize],
        stamp_ns: i64,
        rng: &mut impl rand::Rng,
    ) -> Result<VoxelGrid, SafetyError> {
        self.counts.clone_from(&self.empty_counts);
        self.marks.clear();
        self.marks.resize(self.geometry.cell_count(), 0);
        for k in 0..self.rays.len() {
            let stroke = if self.model.dropout > 0.0 && rng.random::<f64>() < self.model.dropout {
                Stroke::NONE
            } else {
                let hit = scene.first_hit(&self.rays[k]).map(|h| {
                    let noise = if self.model.noise_m > 0.0 { self.model.noise_m * gaussian(rng) } else { 0.0 };
                    let (at, behind) = match h.label {
                        Label::Human => (HIT_HUMAN, BEHIND_OTHER),
                        Label::Robot => (HIT_ROBOT, BEHIND_ROBOT),
                        _ => (HIT_STATIC, BEHIND_OTHER),
                    };
                    Seen { t_m: (h.t_m + noise).clamp(0.0, self.model.range_m), at, behind }
                });
                let [lo, hi] = self.empty_keeps_m[k];
                match hit {
                    Some(h) if h.at == HIT_STATIC && lo <= h.t_m && h.t_m < hi => continue,
                    None => continue,
                    _ => self.stroke(k, hit, self.empty[k].free),
                }
            };
            if stroke == self.empty[k] {
                continue;
            }
            let cells = &self.crossings[self.span[k]..self.span[k + 1]];
            let differ = stroke.differs_from(&self.empty[k], cells.len());
            let counts = &mut self.counts;
            self.empty[k].paint(cells, differ.clone(), |c, mark| counts[c][slot(mark)] -= 1);
            let marks = &mut self.marks;
            stroke.paint(cells, differ, |c, mark| marks[c] |= mark);
        }
        let solid_cell = Cell::new(CellState::Occupied, Label::Static).byte();
        let mut cells: Vec<u8> = self
            .marks
            .iter()
            .zip(&self.counts)
            .map(|(&m, n)| {
                let m = EMPTY_MARKS.iter().zip(n).fold(m, |m, (&mark, &n)| if n > 0 { m | mark } else { m });
                resolve(m).byte()
            })
            .collect();
        for &i in solid {
            cells[i] = solid_cell;
        }
        VoxelGrid::new(stamp_ns, "cell", self.geometry, cells)
    }
}

/// The cell one camera's marks make.
fn resolve(m: u8) -> Cell {
    if m & HIT_HUMAN != 0 {
        Cell::new(CellState::Occupied, Label::Human)
    } else if m & HIT_ROBOT != 0 {
        Cell::new(CellState::Occupied, Label::Robot)
    } else if m & HIT_STATIC != 0 {
        Cell::new(CellState::Occupied, Label::Static)
    } else if m & SEEN_FREE != 0 {
        Cell::FREE
    } else if m & BEHIND_ROBOT != 0 && m & BEHIND_OTHER == 0 {
        Cell::new(CellState::Occluded, Label::Robot)
    } else {
        Cell::new(CellState::Occluded, Label::Unknown)
    }
}

/// The box the grid covers, cell frame.
fn grid_bounds(g: &GridGeometry) -> Bounds {
    Bounds { min_m: g.origin_m, max_m: g.origin_m + Vector3::from(g.size.map(f64::from)) * g.resolution_m }
}

/// The cells that the scene's static solids fill ([`RayScene::in_solid`]), by index.
pub fn solid_cells(scene: &RayScene, geometry: &GridGeometry) -> Vec<usize> {
    let r = geometry.resolution_m;
    (0..geometry.cell_count()).filter(|&i| scene.in_solid(&geometry.centre_m(geometry.coords(i)), r)).collect()
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Visits the cells the ray `o + t d` crosses for `t` in `[t_in, t_out]`, in order, with the
/// stretch `[t0, t1]` of the ray inside each (Amanatides and Woo's traversal). The walk keeps
/// the cell's linear index and the cells left to the grid's edge along each axis, so a step is
/// one comparison chain and three additions.
fn walk_cells(
    g: &GridGeometry,
    o: &Point3<f64>,
    d: &Vector3<f64>,
    t_in: f64,
    t_out: f64,
    mut visit: impl FnMut(usize, f64, f64),
) {
    let res = g.resolution_m;
    let start = o + d * t_in;
    let size = g.size.map(i64::from);
    let stride = [1, size[0], size[0] * size[1]];
    let mut index = 0i64;
    let mut left = [i64::MAX; 3];
    let mut step = [0i64; 3];
    let mut t_next = [f64::INFINITY; 3];
    let mut t_delta = [f64::INFINITY; 3];
    for k in 0..3 {
        let u = (start[k] - g.origin_m[k]) / res;
        let cell = (u.floor() as i64).clamp(0, size[k] - 1);
        index += cell * stride[k];
        if d[k] > 0.0 {
            step[k] = stride[k];
            left[k] = size[k] - 1 - cell;
            t_delta[k] = res / d[k];
            t_next[k] = t_in + ((cell + 1) as f64 - u) * res / d[k];
        } else if d[k] < 0.0 {
            step[k] = -stride[k];
            left[k] = cell;
            t_delta[k] = -res / d[k];
            t_next[k] = t_in + (cell as f64 - u) * res / d[k];
        }
    }
    let mut t0 = t_in;
    while t0 < t_out {
        let k = if t_next[0] <= t_next[1] && t_next[0] <= t_next[2] {
            0
        } else if t_next[1] <= t_next[2] {
            1
        } else {
            2
        };
        let t1 = t_next[k].min(t_out);
        visit(index as usize, t0, t1);
        if left[k] == 0 {
            break;
        }
        left[k] -= 1;
        t0 = t1;
        index += step[k];
        t_next[k] += t_delta[k];
    }
}

/// The most memory a simulated world of `cameras` over `grid` keeps, bytes, known before any
/// of it is allocated: each camera's ([`Camera::worst_bytes`]), the cells the static scene
/// fills, and a frame's maps (each camera's and their fusion).
pub fn world_worst_bytes(grid: &GridGeometry, cameras: &[CameraModel]) -> f64 {
    let cells = grid.cell_count() as f64;
    let solid = cells * size_of::<usize>() as f64;
    let frame = cells * (cameras.len() + 1) as f64;
    cameras.iter().map(|c| Camera::worst_bytes(c, grid)).sum::<f64>() + solid + frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Scene;
    use crate::safety::Capsule;
    use nalgebra::Isometry3;
    use rand::SeedableRng;

    fn geometry() -> GridGeometry {
        GridGeometry { origin_m: Point3::new(0.0, -1.0, 0.0), resolution_m: 0.1, size: [40, 20, 20] }
    }

    fn camera(x: f64, scene: &RayScene) -> Camera {
        let model = CameraModel {
            name: "c".into(),
            origin_m: Point3::new(x, 0.0, 1.0),
            look_at_m: Point3::new(2.0, 0.0, 1.0),
            fov_deg: [60.0, 60.0],
            rays: [200, 200],
            range_m: 8.0,
            noise_m: 0.0,
            dropout: 0.0,
        };
        Camera::new(model, &geometry(), scene)
    }

    /// The capture as a plain walk of every ray: what [`Camera::capture`] must equal.
    fn walked_capture(cam: &Camera, scene: &RayScene, rng: &mut impl rand::Rng) -> Vec<u8> {
        let (g, model) = (&cam.geometry, &cam.model);
        let mut marks = vec![0u8; g.cell_count()];
        for ray in &cam.rays {
            if model.dropout > 0.0 && rng.random::<f64>() < model.dropout {
                continue;
            }
            let (hit_t, hit_mark, behind) = match scene.first_hit(ray) {
                Some(h) => {
                    let noise = if model.noise_m > 0.0 { model.noise_m * gaussian(rng) } else { 0.0 };
                    let (mark, behind) = match h.label {
                        Label::Human => (HIT_HUMAN, BEHIND_OTHER),
                        Label::Robot => (HIT_ROBOT, BEHIND_ROBOT),
                        _ => (HIT_STATIC, BEHIND_OTHER),
                    };
                    ((h.t_m + noise).clamp(0.0, model.range_m), mark, behind)
                }
                None => (model.range_m, 0, 0),
            };
            let (o, d) = (ray.origin_m, ray.dir);
            let Some((t_in, t_out)) = grid_bounds(g).clip(&o, &d.map(|v| 1.0 / v), f64::INFINITY) else { continue };
            let t_end = if hit_mark == 0 { t_out.min(model.range_m) } else { t_out };
            walk_cells(g, &o, &d, t_in, t_end, |index, t0, t1| {
                marks[index] |= if hit_mark == 0 || t1 <= hit_t {
                    SEEN_FREE
                } else if t0 <= hit_t {
                    hit_mark
                } else {
                    behind
                };
            });
        }
        marks.iter().map(|&m| resolve(m).byte()).collect()
    }

    /// Seeded random cells, cameras and bodies: the capture, which walks again only the rays
    /// that differ from the empty cell's, gives the very bytes of walking every ray.
    #[test]
    fn a_capture_equals_walking_every_ray_in_random_cells() {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut p = |lo: f64, hi: f64| lo + (hi - lo) * r.random::<f64>();
        let mut cells_compared = 0;
        for case in 0..120 {
            let res = p(0.05, 0.3);
            let size = [p(4.0, 30.0) as u32, p(4.0, 30.0) as u32, p(3.0, 16.0) as u32];
            let g = GridGeometry { origin_m: Point3::new(p(-2.0, 0.0), p(-2.0, 0.0), 0.0), resolution_m: res, size };
            let extent = grid_bounds(&g);
            let mut inside = |m: f64| {
                Point3::new(
                    p(extent.min_m.x - m, extent.max_m.x + m),
                    p(extent.min_m.y - m, extent.max_m.y + m),
                    p(0.0, extent.max_m.z + m),
                )
            };
            let boxes: Vec<Bounds> = (0..(case % 4))
                .map(|_| {
                    let (a, b) = (inside(0.0), inside(0.0));
                    Bounds { min_m: a.inf(&b), max_m: a.sup(&b) }
                })
                .collect();
            let origin = inside(1.0);
            let look = inside(0.0);
            let human: Vec<Capsule> = (0..1 + case % 8)
                .map(|_| Capsule::new(inside(0.0), inside(0.0), 0.05 + 0.1 * f64::from(case % 3)))
                .collect();
            let robot: Vec<Capsule> =
                (0..case % 20).map(|_| Capsule::sphere(inside(0.0), 0.02 + 0.01 * f64::from(case % 7))).collect();
            let model = CameraModel {
                name: "c".into(),
                origin_m: origin,
                look_at_m: if (look - origin).norm() > 1e-3 { look } else { origin + Vector3::x() },
                fov_deg: [p(20.0, 120.0), p(20.0, 90.0)],
                rays: [p(8.0, 60.0) as u32, p(8.0, 60.0) as u32],
                range_m: p(0.5, 8.0),
                noise_m: if case % 5 == 0 { 0.0 } else { p(0.0, 0.05) },
                dropout: if case % 3 == 0 { 0.0 } else { p(0.0, 0.2) },
            };
            let mut scene = RayScene::new(&Scene::default(), &Isometry3::identity(), &boxes);
            let mut cam = Camera::new(model, &g, &scene);
            // Twice: a capture starts afresh from the empty cell.
            for bodies in [(&human[..], &robot[..]), (&human[..human.len() / 2], &[][..])] {
                scene.set_human(bodies.0);
                scene.set_robot(bodies.1);
                let seed = p(0.0, 1e9) as u64;
                let walked = walked_capture(&cam, &scene, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
                let map = cam.capture(&scene, &[], 0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed)).unwrap();
                let captured: Vec<u8> = (0..g.cell_count()).map(|i| map.get(g.coords(i)).unwrap().byte()).collect();
                assert_eq!(captured, walked, "case {case}");
                cells_compared += walked.len();
            }
        }
        assert!(cells_compared > 100_000, "{cells_compared} cells");
    }

    /// The memory a camera holds after a capture, bytes, counted from its vectors.
    fn held_bytes(cam: &Camera) -> usize {
        size_of_val(&cam.rays[..])
            + size_of_val(&cam.span[..])
            + size_of_val(&cam.t_in_m[..])
            + size_of_val(&cam.empty[..])
            + size_of_val(&cam.empty_keeps_m[..])
            + size_of_val(&cam.crossings[..])
            + size_of_val(&cam.empty_counts[..])
            + size_of_val(&cam.counts[..])
            + size_of_val(&cam.marks[..])
    }

    #[test]
    fn a_camera_holds_no_more_than_its_worst_bytes() {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut p = |lo: f64, hi: f64| lo + (hi - lo) * r.random::<f64>();
        let scene = RayScene::new(&Scene::default(), &Isometry3::identity(), &[]);
        let mut longest = 0.0f64;
        for case in 0..60 {
            let size = [p(1.0, 30.0) as u32, p(1.0, 30.0) as u32, p(1.0, 16.0) as u32];
            let g = GridGeometry { origin_m: Point3::new(-1.0, -1.0, 0.0), resolution_m: p(0.05, 0.2), size };
            // Inside the grid or beside it, looking anywhere.
            let origin = Point3::new(p(-2.0, 3.0), p(-2.0, 3.0), p(0.1, 3.0));
            let model = CameraModel {
                name: "c".into(),
                origin_m: origin,
                look_at_m: origin + Vector3::new(p(-1.0, 1.0), p(-1.0, 1.0), p(-1.0, 0.2)),
                fov_deg: [p(20.0, 170.0), p(20.0, 170.0)],
                rays: [p(1.0, 40.0) as u32, p(1.0, 40.0) as u32],
                range_m: 8.0,
                noise_m: 0.0,
                dropout: 0.0,
            };
            let worst = Camera::worst_bytes(&model, &g);
            let mut cam = Camera::new(model, &g, &scene);
            cam.capture(&scene, &[], 0, &mut rng()).unwrap();
            let crossed = (0..cam.ray_count()).map(|k| cam.crossings_of(k).len()).max().unwrap_or(0);
            let sizes: u32 = size.iter().sum();
            assert!(crossed as u32 + 2 <= sizes, "case {case}: a ray crosses {crossed} cells of {size:?}");
            longest = longest.max(crossed as f64 / f64::from(sizes));
            assert!(
                held_bytes(&cam) as f64 <= worst,
                "case {case}: {} bytes held, {worst} estimated",
                held_bytes(&cam)
            );
        }
        // Diagonal rays come near the bound.
        assert!(longest > 0.6, "{longest}");
    }

    fn rng() -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(0)
    }

    #[test]
    fn the_walk_visits_the_cells_of_a_diagonal_in_order_and_covers_the_stretch() {
        let g = geometry();
        let o = Point3::new(0.05, -0.95, 0.05);
        let d = Vector3::new(1.0, 1.0, 1.0).normalize();
        let mut seen = Vec::new();
        let mut last_t1 = 0.0;
        walk_cells(&g, &o, &d, 0.0, 1.0, |i, t0, t1| {
            assert!((t0 - last_t1).abs() < 1e-12 && t1 >= t0);
            last_t1 = t1;
            seen.push(g.coords(i));
        });
        assert_eq!(seen.first(), Some(&[0, 0, 0]));
        assert!((last_t1 - 1.0).abs() < 1e-12);
        for w in seen.windows(2) {
            let diff: u32 = (0..3).map(|k| w[1][k].abs_diff(w[0][k])).sum();
            assert_eq!(diff, 1, "one face at a time: {w:?}");
        }
    }

    /// A human between the camera and the robot: occluded cells only in the human's shadow.
    #[test]
    fn a_human_in_front_of_the_robot_hides_what_is_behind_and_nothing_else() {
        let g = geometry();
        let mut scene = RayScene::new(&Scene::default(), &Isometry3::identity(), &[]);
        let human = Capsule::new(Point3::new(1.5, 0.0, 0.5), Point3::new(1.5, 0.0, 1.5), 0.2);
        scene.set_human(&[human]);
        scene.set_robot(&[Capsule::sphere(Point3::new(2.5, 0.0, 1.0), 0.2)]);
        let mut cam = camera(0.0, &scene);
        let map = cam.capture(&scene, &[], 0, &mut rng()).unwrap();
        let eye = Point3::new(0.0, 0.0, 1.0);
        // Hidden by the human: the sight line to some point of the cell passes through the
        // body; within a cell's half diagonal of the centre's sight line, then.
        let hidden = |c: &Point3<f64>| {
            let reach = human.radius_m + 0.1 * 3f64.sqrt() / 2.0;
            (0..=1000).any(|k| {
                capsule_distance(&human, &(eye + (c - eye) * (f64::from(k) / 1000.0))) < reach - human.radius_m
            })
        };
        let mut occluded = 0;
        for i in 0..g.cell_count() {
            let xyz = g.coords(i);
            let cell = map.get(xyz).unwrap();
            let c = g.centre_m(xyz);
            let v = c - eye;
            // Wholly inside the camera's view cone (60 x 60 degrees): a cell at its edge may
            // fall between the rays.
            let in_view =
                v.x > 0.2 && (v.y.abs() + 0.1) / (v.x - 0.1) < 0.577 && (v.z.abs() + 0.1) / (v.x - 0.1) < 0.577;
            if cell.state() == CellState::Occluded && in_view {
                occluded += 1;
                assert!(hidden(&c), "occluded cell {xyz:?} at {c} is not behind the human");
                assert_eq!(cell.label(), Label::Unknown);
            }
        }
        assert!(occluded > 50, "the human casts a shadow: {occluded} cells");
        let robot_cell = g.cell_of(&Point3::new(2.35, 0.0, 1.0)).unwrap();
        assert_ne!(map.get(robot_cell).unwrap().label(), Label::Robot, "the robot is hidden behind the human");
    }

    #[test]
    fn a_body_gives_human_cells_within_one_cell_of_its_surface() {
        let g = geometry();
        let mut scene = RayScene::new(&Scene::default(), &Isometry3::identity(), &[]);
        let body = super::super::body::BodySize::default().capsules(&super::super::body::Posture {
            at_m: [2.0, 0.0],
            yaw_rad: 3.0,
            walked_m: 0.0,
            walking: false,
            reach_m: None,
        });
        scene.set_human(&body);
        let mut cam = camera(0.0, &scene);
        let map = cam.capture(&scene, &[], 0, &mut rng()).unwrap();
        let surface = |p: &Point3<f64>| body.iter().map(|c| capsule_distance(c, p)).fold(f64::INFINITY, f64::min);
        let mut human = 0;
        for (i, cell) in map.non_free() {
            if cell.state() == CellState::Occupied && cell.label() == Label::Human {
                human += 1;
                let c = g.centre_m(g.coords(i));
                let d = surface(&c);
                assert!(d.abs() <= 0.1, "human cell {c} is {d} m from the body, more than a cell");
            }
        }
        assert!(human > 30, "the body is seen: {human} cells");
    }

    fn capsule_distance(c: &Capsule, p: &Point3<f64>) -> f64 {
        let ab = c.b_m - c.a_m;
        let t = if ab.norm_squared() > 0.0 { ((p - c.a_m).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
        (p - (c.a_m + ab * t)).norm() - c.radius_m
    }

    #[test]
    fn the_robot_shadow_is_labelled_robot_and_solids_are_static() {
        let g = geometry();
        let boxes = [Bounds { min_m: Point3::new(3.0, -0.3, 0.0), max_m: Point3::new(3.5, 0.3, 0.6) }];
        let mut scene = RayScene::new(&Scene::default(), &Isometry3::identity(), &boxes);
        scene.set_robot(&[Capsule::sphere(Point3::new(1.5, 0.0, 1.0), 0.2)]);
        let solid = solid_cells(&scene, &g);
        assert_eq!(solid.len(), 5 * 6 * 6, "the box's cells, none beside it");
        let mut cam = camera(0.0, &scene);
        let map = cam.capture(&scene, &solid, 0, &mut rng()).unwrap();
        let behind = map.get(g.cell_of(&Point3::new(2.5, 0.0, 1.0)).unwrap()).unwrap();
        assert_eq!((behind.state(), behind.label()), (CellState::Occluded, Label::Robot));
        let inside = map.get(g.cell_of(&Point3::new(3.25, 0.0, 0.3)).unwrap()).unwrap();
        assert_eq!((inside.state(), inside.label()), (CellState::Occupied, Label::Static));
        let free = map.get(g.cell_of(&Point3::new(1.0, 0.5, 1.0)).unwrap()).unwrap();
        assert_eq!(free, Cell::FREE);
    }
}
