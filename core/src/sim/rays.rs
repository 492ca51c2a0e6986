//! What a camera's ray hits first in the simulated cell: the human's capsules, the robot's
//! spheres, the static scene and the floor. Exact intersections in `f64`; each group has a
//! bounding box tested first, so a ray that passes a group costs one slab test.
//!
//! Cell frame, metres.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::query::{PointQuery, Ray, RayCast};

use crate::plan::Scene;
use crate::plan::collision::primitive::Primitive;
use crate::plan::collision::scene::{to_parry_point, to_parry_pose};
use crate::safety::{Capsule, Label};

/// An axis-aligned box, cell frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min_m: Point3<f64>,
    pub max_m: Point3<f64>,
}

impl Bounds {
    const EMPTY: Bounds = Bounds {
        min_m: Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        max_m: Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
    };

    fn of(capsules: &[Capsule]) -> Bounds {
        let mut b = Bounds::EMPTY;
        for c in capsules {
            for p in [c.a_m, c.b_m] {
                let r = Vector3::repeat(c.radius_m);
                b.min_m = b.min_m.inf(&(p - r));
                b.max_m = b.max_m.sup(&(p + r));
            }
        }
        b
    }

    /// The stretch `[t_in, t_out]` of the ray `o + t d` inside the box, if it meets it.
    pub fn clip(&self, o: &Point3<f64>, inv_d: &Vector3<f64>, t_max: f64) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (0.0_f64, t_max);
        for k in 0..3 {
            let a = (self.min_m[k] - o[k]) * inv_d[k];
            let b = (self.max_m[k] - o[k]) * inv_d[k];
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            // NaN (a zero direction component on the slab's plane) keeps the other bound.
            t0 = t0.max(lo);
            t1 = t1.min(hi);
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

/// A static solid: one primitive of the cell's scene, moved into the cell frame.
#[derive(Debug, Clone)]
struct Solid {
    primitive: Primitive,
    /// The primitive's pose in the cell frame (parry, `f32`).
    pose: parry3d::math::Pose,
    bounds: Bounds,
}

/// The cell as the cameras see it.
#[derive(Debug, Clone, Default)]
pub struct RayScene {
    solids: Vec<Solid>,
    human: Body,
    robot: Body,
}

/// A moving body's capsules, with a box around them all and one around each run of
/// [`Body::CHUNK`] consecutive capsules: neighbours in a robot's sphere list or a body's
/// capsule list are neighbours in space, so a ray that passes the body's box mostly passes
/// most chunks' boxes too.
#[derive(Debug, Clone, Default)]
struct Body {
    capsules: Vec<Capsule>,
    bounds: Option<Bounds>,
    chunks: Vec<Bounds>,
}

impl Body {
    const CHUNK: usize = 4;

    fn set(&mut self, capsules: &[Capsule]) {
        self.capsules.clear();
        self.capsules.extend_from_slice(capsules);
        self.bounds = (!capsules.is_empty()).then(|| Bounds::of(capsules));
        self.chunks.clear();
        self.chunks.extend(capsules.chunks(Self::CHUNK).map(Bounds::of));
    }

    /// The nearest entry into the body along `ray` before `t_max_m`.
    fn first_hit(&self, ray: &FixedRay, t_max_m: f64) -> Option<f64> {
        let (o, inv_d) = (&ray.origin_m, &ray.inv_dir);
        self.bounds.and_then(|b| b.clip(o, inv_d, t_max_m))?;
        let mut best: Option<f64> = None;
        for (chunk, bounds) in self.capsules.chunks(Self::CHUNK).zip(&self.chunks) {
            if bounds.clip(o, inv_d, best.unwrap_or(t_max_m)).is_none() {
                continue;
            }
            for c in chunk {
                if let Some(t) = ray_capsule(o, &ray.dir, c).filter(|t| *t < best.unwrap_or(t_max_m)) {
                    best = Some(t);
                }
            }
        }
        best
    }
}

/// The first surface on a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) ray, m.
    pub t_m: f64,
    pub label: Label,
}

impl RayScene {
    /// The static scene: the cell's planning scene (robot base frame, `base_in_cell` puts it in
    /// the cell) and the scenario's extra boxes (cell frame).
    pub fn new(scene: &Scene, base_in_cell: &Isometry3<f64>, boxes: &[Bounds]) -> Self {
        let base = to_parry_pose(base_in_cell);
        let mut solids: Vec<Solid> = scene
            .obstacles()
            .iter()
            .map(|o| {
                let pose = base * o.pose;
                Solid { primitive: o.primitive, pose, bounds: parry_bounds(&o.primitive, &pose) }
            })
            .collect();
        for b in boxes {
            let half = (b.max_m - b.min_m) * 0.5;
            let centre = b.min_m + half;
            let pose = to_parry_pose(&Isometry3::translation(centre.x, centre.y, centre.z));
            let cuboid = parry3d::shape::Cuboid::new(to_parry_point(&Point3::from(half)));
            solids.push(Solid { primitive: Primitive::Box(cuboid), pose, bounds: *b });
        }
        Self { solids, ..Self::default() }
    }

    /// The human's body now.
    pub fn set_human(&mut self, capsules: &[Capsule]) {
        self.human.set(capsules);
    }

    /// The robot's spheres now.
    pub fn set_robot(&mut self, capsules: &[Capsule]) {
        self.robot.set(capsules);
    }

    /// Whether a cell of side `cell_m` centred at `p` overlaps a static solid, to within the
    /// ball inscribed in the cell: the known scene, which the cameras cannot see into. A cell
    /// that the solid only partly fills is taken whole, so that no sliver between a solid's
    /// face and its cell's boundary, which no ray can reach, is left occluded.
    pub fn in_solid(&self, p: &Point3<f64>, cell_m: f64) -> bool {
        let q = to_parry_point(p);
        // A solid that only touches the ball (a face on the cell's boundary) leaves it out: the
        // 0.1 mm keeps `f32` rounding from deciding.
        let half = (cell_m * 0.5) as f32 - 1e-4;
        let near = |b: &Bounds| (0..3).all(|k| p[k] >= b.min_m[k] - cell_m && p[k] <= b.max_m[k] + cell_m);
        self.solids.iter().any(|s| {
            near(&s.bounds)
                && match &s.primitive {
                    Primitive::Box(b) => b.distance_to_point(&s.pose, q, true) < half,
                    Primitive::Cylinder(c) => c.distance_to_point(&s.pose, q, true) < half,
                    Primitive::Sphere(b) => b.distance_to_point(&s.pose, q, true) < half,
                }
        })
    }

    /// What the ray `o + t d` (`d` a unit vector) meets of the static scene before `t_max`.
    /// The static scene never moves, so a fixed camera asks this once per ray.
    pub fn fixed_ray(&self, o: Point3<f64>, d: Vector3<f64>, t_max_m: f64) -> FixedRay {
        let inv_d = d.map(|v| 1.0 / v);
        let floor_m = (d.z < 0.0 && o.z > 0.0).then(|| -o.z / d.z).filter(|t| *t < t_max_m);
        let ray = Ray::new(to_parry_point(&o), parry3d::math::Vector::new(d.x as f32, d.y as f32, d.z as f32));
        let mut solid_m: Option<f64> = None;
        for s in &self.solids {
            let limit = solid_m.unwrap_or(t_max_m);
            if s.bounds.clip(&o, &inv_d, limit).is_none() {
                continue;
            }
            let toi = match &s.primitive {
                Primitive::Box(b) => b.cast_ray(&s.pose, &ray, limit as f32, true),
                Primitive::Cylinder(c) => c.cast_ray(&s.pose, &ray, limit as f32, true),
                Primitive::Sphere(b) => b.cast_ray(&s.pose, &ray, limit as f32, true),
            };
            if let Some(t) = toi.map(f64::from).filter(|t| *t >= 0.0 && *t < limit) {
                solid_m = Some(t);
            }
        }
        FixedRay { origin_m: o, dir: d, inv_dir: inv_d, t_max_m, floor_m, solid_m }
    }

    /// The first surface along `ray` before its `t_max_m`: the human's and the robot's bodies
    /// now, against the static hits the ray carries. On a tie the floor is seen before a body,
    /// the human before the robot, and a body before a solid.
    pub fn first_hit(&self, ray: &FixedRay) -> Option<RayHit> {
        let mut best = ray.floor_m.map(|t_m| RayHit { t_m, label: Label::Static });
        for (body, label) in [(&self.human, Label::Human), (&self.robot, Label::Robot)] {
            if let Some(t_m) = body.first_hit(ray, best.map_or(ray.t_max_m, |b| b.t_m)) {
                best = Some(RayHit { t_m, label });
            }
        }
        match ray.solid_m {
            Some(t_m) if t_m < best.map_or(ray.t_max_m, |b| b.t_m) => Some(RayHit { t_m, label: Label::Static }),
            _ => best,
        }
    }
}

/// A ray from a fixed point with what it meets of the static scene ([`RayScene::fixed_ray`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedRay {
    /// Cell frame, m.
    pub origin_m: Point3<f64>,
    /// Unit direction, cell frame.
    pub dir: Vector3<f64>,
    inv_dir: Vector3<f64>,
    /// Farthest distance seen, m.
    pub t_max_m: f64,
    /// Distance to the floor (`z = 0`), m, if within reach.
    floor_m: Option<f64>,
    /// Distance to the nearest static solid, m, if within reach.
    solid_m: Option<f64>,
}

impl FixedRay {
    /// The distance to the static scene along the ray, if within reach: what
    /// [`RayScene::first_hit`] returns when no body is in the way.
    pub fn static_hit_m(&self) -> Option<f64> {
        match (self.floor_m, self.solid_m) {
            (Some(floor), Some(solid)) if solid < floor => Some(solid),
            (Some(floor), _) => Some(floor),
            (None, solid) => solid,
        }
    }
}

fn parry_bounds(primitive: &Primitive, pose: &parry3d::math::Pose) -> Bounds {
    use parry3d::bounding_volume::BoundingVolume;
    let aabb = match primitive {
        Primitive::Box(b) => b.aabb(pose),
        Primitive::Cylinder(c) => c.aabb(pose),
        Primitive::Sphere(b) => b.aabb(pose),
    }
    .loosened(1e-4);
    let p = |v: parry3d::math::Vector| Point3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z));
    Bounds { min_m: p(aabb.mins), max_m: p(aabb.maxs) }
}

/// The first `t >= 0` where the ray `o + t d` (unit `d`) enters the capsule.
fn ray_capsule(o: &Point3<f64>, d: &Vector3<f64>, c: &Capsule) -> Option<f64> {
    let sphere = |centre: &Point3<f64>| -> Option<f64> {
        let oc = o - centre;
        let b = d.dot(&oc);
        let h = b * b - (oc.norm_squared() - c.radius_m * c.radius_m);
        (h >= 0.0).then(|| -b - h.sqrt()).filter(|t| *t >= 0.0)
    };
    let ba = c.b_m - c.a_m;
    let baba = ba.norm_squared();
    if baba < 1e-18 {
        return sphere(&c.a_m);
    }
    let oa = o - c.a_m;
    let (bard, baoa, rdoa) = (ba.dot(d), ba.dot(&oa), d.dot(&oa));
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let cc = baba * oa.norm_squared() - baoa * baoa - c.radius_m * c.radius_m * baba;
    let h = b * b - a * cc;
    if h < 0.0 {
        return None;
    }
    if a > 1e-12 {
        let t = (-b - h.sqrt()) / a;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba {
            return (t >= 0.0).then_some(t);
        }
    }
    // The ray meets the cylinder's side outside the segment, or runs along the axis: a cap.
    [sphere(&c.a_m), sphere(&c.b_m)].into_iter().flatten().reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_meets_a_capsule_on_its_side_and_on_its_caps() {
        let c = Capsule::new(Point3::new(0.0, 0.0, 0.0), Point3::new(0.0, 0.0, 1.0), 0.2);
        let o = Point3::new(-2.0, 0.0, 0.5);
        assert!((ray_capsule(&o, &Vector3::x(), &c).unwrap() - 1.8).abs() < 1e-12);
        let above = Point3::new(0.0, 0.0, 3.0);
        assert!((ray_capsule(&above, &-Vector3::z(), &c).unwrap() - 1.8).abs() < 1e-12);
        let beside = Point3::new(-2.0, 0.0, 1.15);
        let t = ray_capsule(&beside, &Vector3::x(), &c).unwrap();
        let expect = 2.0 - (0.04_f64 - 0.15 * 0.15).sqrt();
        assert!((t - expect).abs() < 1e-12, "{t} vs {expect}");
        assert_eq!(ray_capsule(&o, &Vector3::y(), &c), None);
        let sphere = Capsule::sphere(Point3::new(1.0, 0.0, 0.0), 0.5);
        assert!((ray_capsule(&Point3::origin(), &Vector3::x(), &sphere).unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_nearest_of_human_robot_scene_and_floor_is_hit() {
        let boxes = [Bounds { min_m: Point3::new(3.0, -1.0, 0.0), max_m: Point3::new(4.0, 1.0, 1.0) }];
        let mut scene = RayScene::new(&Scene::default(), &Isometry3::identity(), &boxes);
        let o = Point3::new(0.0, 0.0, 0.5);
        let first_hit = |scene: &RayScene, o: Point3<f64>, d: Vector3<f64>, t_max: f64| {
            scene.first_hit(&scene.fixed_ray(o, d, t_max))
        };
        let hit = first_hit(&scene, o, Vector3::x(), 10.0).unwrap();
        assert_eq!(hit.label, Label::Static);
        assert!((hit.t_m - 3.0).abs() < 1e-5);
        scene.set_robot(&[Capsule::sphere(Point3::new(2.0, 0.0, 0.5), 0.25)]);
        scene.set_human(&[Capsule::sphere(Point3::new(1.0, 0.0, 0.5), 0.25)]);
        let hit = first_hit(&scene, o, Vector3::x(), 10.0).unwrap();
        assert_eq!((hit.label, (hit.t_m * 1e9).round() / 1e9), (Label::Human, 0.75));
        let down = Vector3::new(1.0, 0.0, -1.0).normalize();
        let hit = first_hit(&scene, Point3::new(5.0, 0.0, 0.5), down, 10.0).unwrap();
        assert_eq!(hit.label, Label::Static);
        assert!((hit.t_m - 0.5 * 2f64.sqrt()).abs() < 1e-12, "the floor");
        assert!(scene.in_solid(&Point3::new(3.5, 0.0, 0.5), 0.1));
        assert!(scene.in_solid(&Point3::new(2.96, 0.0, 0.5), 0.1), "a cell the box partly fills");
        assert!(!scene.in_solid(&Point3::new(2.9, 0.0, 0.5), 0.1));
        assert_eq!(first_hit(&scene, o, Vector3::x(), 0.5), None, "out of range");
    }
}
