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
//! The cost is the rays' length in cells (a 3-D DDA walk per ray), never the grid's volume
//! beyond one pass to turn the per-cell marks into cell bytes.
//!
//! Cell frame, metres.

use nalgebra::{Point3, Vector3};
use rand::RngExt;

use super::rays::{Bounds, RayScene};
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

/// A camera ready to cast: its ray directions.
#[derive(Debug, Clone)]
pub struct Camera {
    pub model: CameraModel,
    dirs: Vec<Vector3<f64>>,
    /// Per-cell marks of the map being built (`MARK_*` bits).
    marks: Vec<u8>,
}

const SEEN_FREE: u8 = 1;
const HIT_HUMAN: u8 = 2;
const HIT_ROBOT: u8 = 4;
const HIT_STATIC: u8 = 8;
const BEHIND_ROBOT: u8 = 16;
const BEHIND_OTHER: u8 = 32;

impl Camera {
    pub fn new(model: CameraModel) -> Self {
        let forward = (model.look_at_m - model.origin_m).normalize();
        // Up is the cell's z; a camera looking straight down takes the cell's y as its up.
        let right = forward.cross(&Vector3::z()).try_normalize(1e-9).unwrap_or_else(Vector3::x);
        let up = right.cross(&forward);
        let [nx, ny] = model.rays;
        let tan_h = (model.fov_deg[0].to_radians() * 0.5).tan();
        let tan_v = (model.fov_deg[1].to_radians() * 0.5).tan();
        let mut dirs = Vec::with_capacity(nx as usize * ny as usize);
        for j in 0..ny {
            let v = (1.0 - 2.0 * (f64::from(j) + 0.5) / f64::from(ny)) * tan_v;
            for i in 0..nx {
                let u = (2.0 * (f64::from(i) + 0.5) / f64::from(nx) - 1.0) * tan_h;
                dirs.push((forward + right * u + up * v).normalize());
            }
        }
        Self { model, dirs, marks: Vec::new() }
    }

    pub fn ray_count(&self) -> usize {
        self.dirs.len()
    }

    /// The camera's map of `scene` at `stamp_ns`. `solid` holds the indices of the cells
    /// inside the static scene ([`solid_cells`]).
    pub fn capture(
        &mut self,
        scene: &RayScene,
        geometry: &GridGeometry,
        solid: &[usize],
        stamp_ns: i64,
        rng: &mut impl rand::Rng,
    ) -> Result<VoxelGrid, SafetyError> {
        self.marks.clear();
        self.marks.resize(geometry.cell_count(), 0);
        let o = self.model.origin_m;
        let grid = Bounds {
            min_m: geometry.origin_m,
            max_m: geometry.origin_m + Vector3::from(geometry.size.map(f64::from)) * geometry.resolution_m,
        };
        for k in 0..self.dirs.len() {
            let d = self.dirs[k];
            if self.model.dropout > 0.0 && rng.random::<f64>() < self.model.dropout {
                continue;
            }
            let (hit_t, hit_mark, behind) = match scene.first_hit(&o, &d, self.model.range_m) {
                Some(h) => {
                    let noise = if self.model.noise_m > 0.0 { self.model.noise_m * gaussian(rng) } else { 0.0 };
                    let (mark, behind) = match h.label {
                        Label::Human => (HIT_HUMAN, BEHIND_OTHER),
                        Label::Robot => (HIT_ROBOT, BEHIND_ROBOT),
                        _ => (HIT_STATIC, BEHIND_OTHER),
                    };
                    ((h.t_m + noise).clamp(0.0, self.model.range_m), mark, behind)
                }
                None => (self.model.range_m, 0, 0),
            };
            let inv_d = d.map(|v| 1.0 / v);
            let Some((t_in, t_out)) = grid.clip(&o, &inv_d, f64::INFINITY) else { continue };
            // Behind the hit the ray goes on, unseeing, to the grid's edge.
            let t_end = if hit_mark == 0 { t_out.min(self.model.range_m) } else { t_out };
            walk_cells(geometry, &o, &d, t_in, t_end, |index, t0, t1| {
                let m = if hit_mark == 0 || t1 <= hit_t {
                    SEEN_FREE
                } else if t0 <= hit_t {
                    hit_mark
                } else {
                    behind
                };
                self.marks[index] |= m;
            });
        }
        let mut cells: Vec<u8> = self.marks.iter().map(|&m| resolve(m).byte()).collect();
        let solid_cell = Cell::new(CellState::Occupied, Label::Static).byte();
        for &i in solid {
            cells[i] = solid_cell;
        }
        VoxelGrid::new(stamp_ns, "cell", *geometry, cells)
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

    fn camera(x: f64) -> Camera {
        Camera::new(CameraModel {
            name: "c".into(),
            origin_m: Point3::new(x, 0.0, 1.0),
            look_at_m: Point3::new(2.0, 0.0, 1.0),
            fov_deg: [60.0, 60.0],
            rays: [200, 200],
            range_m: 8.0,
            noise_m: 0.0,
            dropout: 0.0,
        })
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
        let mut cam = camera(0.0);
        let map = cam.capture(&scene, &g, &[], 0, &mut rng()).unwrap();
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
        let mut cam = camera(0.0);
        let map = cam.capture(&scene, &g, &[], 0, &mut rng()).unwrap();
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
        let mut cam = camera(0.0);
        let map = cam.capture(&scene, &g, &solid, 0, &mut rng()).unwrap();
        let behind = map.get(g.cell_of(&Point3::new(2.5, 0.0, 1.0)).unwrap()).unwrap();
        assert_eq!((behind.state(), behind.label()), (CellState::Occluded, Label::Robot));
        let inside = map.get(g.cell_of(&Point3::new(3.25, 0.0, 0.3)).unwrap()).unwrap();
        assert_eq!((inside.state(), inside.label()), (CellState::Occupied, Label::Static));
        let free = map.get(g.cell_of(&Point3::new(1.0, 0.5, 1.0)).unwrap()).unwrap();
        assert_eq!(free, Cell::FREE);
    }
}
