//! What a camera's ray hits first in the simulated cell: the human's capsules, the robot's
//! spheres, the static scene and the floor. Exact intersections in `f64`; each group has a
//! bounding box tested first, so a ray that passes a group costs one slab test.
//!
//! Cell frame, metres.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::query::{PointQuery, Ray, RayCast};

use crate::plan::Scene;
use crate::plan::scene::{Primitive, to_parry_point, to_parry_pose};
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
    human: Vec<Capsule>,
    human_bounds: Option<Bounds>,
    robot: Vec<Capsule>,
    robot_bounds: Option<Bounds>,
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
        self.human.clear();
        self.human.extend_from_slice(capsules);
        self.human_bounds = (!capsules.is_empty()).then(|| Bounds::of(capsules));
    }

    /// The robot's spheres now.
    pub fn set_robot(&mut self, capsules: &[Capsule]) {
        self.robot.clear();
        self.robot.extend_from_slice(capsules);
        self.robot_bounds = (!capsules.is_empty()).then(|| Bounds::of(capsules));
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

    /// The first surface along `o + t d` (`d` a unit vector) before `t_max`. The floor
    /// (`z = 0`) is static. Where the human and the robot touch at the same distance, the
    /// human is seen.
    pub fn first_hit(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64) -> Option<RayHit> {
        let inv_d = d.map(|v| 1.0 / v);
        let mut best: Option<RayHit> = None;
        let consider = |best: &mut Option<RayHit>, t: f64, label: Label| {
            if t >= 0.0 && t < best.map_or(t_max, |b| b.t_m) {
                *best = Some(RayHit { t_m: t, label });
            }
        };
        if d.z < 0.0 && o.z > 0.0 {
            consider(&mut best, -o.z / d.z, Label::Static);
        }
        for (group, bounds, label) in
            [(&self.human, self.human_bounds, Label::Human), (&self.robot, self.robot_bounds, Label::Robot)]
        {
            if bounds.and_then(|b| b.clip(o, &inv_d, t_max)).is_none() {
                continue;
            }
            for c in group {
                if let Some(t) = ray_capsule(o, d, c) {
                    consider(&mut best, t, label);
                }
            }
        }
        let mut limit = best.map_or(t_max, |b| b.t_m);
        for s in &self.solids {
            if s.bounds.clip(o, &inv_d, limit).is_none() {
                continue;
            }
            let ray = Ray::new(to_parry_point(o), parry3d::math::Vector::new(d.x as f32, d.y as f32, d.z as f32));
            let toi = match &s.primitive {
                Primitive::Box(b) => b.cast_ray(&s.pose, &ray, limit as f32, true),
                Primitive::Cylinder(c) => c.cast_ray(&s.pose, &ray, limit as f32, true),
                Primitive::Sphere(b) => b.cast_ray(&s.pose, &ray, limit as f32, true),
            };
            if let Some(t) = toi {
                consider(&mut best, f64::from(t), Label::Static);
                limit = best.map_or(t_max, |b| b.t_m);
            }
        }
        best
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
        let hit = scene.first_hit(&o, &Vector3::x(), 10.0).unwrap();
        assert_eq!(hit.label, Label::Static);
        assert!((hit.t_m - 3.0).abs() < 1e-5);
        scene.set_robot(&[Capsule::sphere(Point3::new(2.0, 0.0, 0.5), 0.25)]);
        scene.set_human(&[Capsule::sphere(Point3::new(1.0, 0.0, 0.5), 0.25)]);
        let hit = scene.first_hit(&o, &Vector3::x(), 10.0).unwrap();
        assert_eq!((hit.label, (hit.t_m * 1e9).round() / 1e9), (Label::Human, 0.75));
        let down = Vector3::new(1.0, 0.0, -1.0).normalize();
        let hit = scene.first_hit(&Point3::new(5.0, 0.0, 0.5), &down, 10.0).unwrap();
        assert_eq!(hit.label, Label::Static);
        assert!((hit.t_m - 0.5 * 2f64.sqrt()).abs() < 1e-12, "the floor");
        assert!(scene.in_solid(&Point3::new(3.5, 0.0, 0.5), 0.1));
        assert!(scene.in_solid(&Point3::new(2.96, 0.0, 0.5), 0.1), "a cell the box partly fills");
        assert!(!scene.in_solid(&Point3::new(2.9, 0.0, 0.5), 0.1));
        assert_eq!(scene.first_hit(&o, &Vector3::x(), 0.5), None, "out of range");
    }
}
