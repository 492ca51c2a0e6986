//! Static obstacles: a MoveIt planning scene (`moveit_msgs/PlanningScene` as YAML, the format of
//! MotionBenchMaker), as `parry3d` shapes.
//!
//! What is read: `world.collision_objects[]`, each with an optional object `pose` and its
//! `primitives[]` with `primitive_poses[]` (relative to the object pose when it is given, as
//! MoveIt does since Noetic). Primitive dimensions follow `shape_msgs/SolidPrimitive`: a `box`
//! has full side lengths `[x, y, z]`, a `cylinder` `[height, radius]` about its local z axis, a
//! `sphere` `[radius]`, metres. Meshes, planes and cones are refused by name. Everything else in
//! the file (robot state, allowed collision matrix, ...) is ignored.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use parry3d::math::{Pose, Rot3, Vector};
use parry3d::shape::{Ball, Cuboid, Cylinder};
use serde::Deserialize;

use super::body_frames::Points;
use super::distance::{Boxes, FAST_ERROR_M, Placed, SphereSoa, Spheres};
use super::primitive::Primitive;
use crate::plan::PlanError;

/// The one place where `nalgebra` poses become `parry3d` (glam, `f32`) poses.
pub fn to_parry_pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    let t = iso.translation.vector;
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// The one place where `nalgebra` points become `parry3d` vectors.
pub fn to_parry_point(p: &Point3<f64>) -> Vector {
    Vector::new(p.x as f32, p.y as f32, p.z as f32)
}

/// [`to_parry_point`] for many points at once, into a structure of arrays.
#[inline(always)]
pub(crate) fn to_parry_points(points: &Points, out: &mut Spheres) {
    for (to, from) in [(&mut out.x, &points.x_m), (&mut out.y, &points.y_m), (&mut out.z, &points.z_m)] {
        for (to, &from) in to.iter_mut().zip(from) {
            *to = from as f32;
        }
    }
}

/// One primitive placed in the scene.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// The collision object's id; `id[k]` for the k-th primitive of an object with several.
    pub id: String,
    pub primitive: Primitive,
    pub pose: Pose,
}

/// The static scene: a flat list of primitives, base frame, with their bounding boxes kept
/// apart in one compact array for the first, cheap test, and each primitive in the form of
/// [`distance`](super::distance) for the many sphere tests.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    obstacles: Vec<Obstacle>,
    boxes: Boxes,
    placed: Vec<Placed>,
}

#[derive(Deserialize)]
struct SceneFile {
    #[serde(default)]
    world: Option<World>,
}

#[derive(Deserialize)]
struct World {
    #[serde(default)]
    collision_objects: Vec<ObjectMsg>,
}

#[derive(Deserialize)]
struct ObjectMsg {
    #[serde(default)]
    id: String,
    #[serde(default)]
    pose: Option<PoseMsg>,
    #[serde(default)]
    primitives: Vec<PrimitiveMsg>,
    #[serde(default)]
    primitive_poses: Vec<PoseMsg>,
    #[serde(default)]
    meshes: Vec<serde_norway::Value>,
    #[serde(default)]
    planes: Vec<serde_norway::Value>,
}

#[derive(Deserialize)]
struct PrimitiveMsg {
    #[serde(rename = "type")]
    kind: String,
    dimensions: Vec<f64>,
}

#[derive(Deserialize)]
struct PoseMsg {
    position: [f64; 3],
    orientation: [f64; 4],
}

impl PoseMsg {
    fn isometry(&self) -> Option<Isometry3<f64>> {
        let [x, y, z, w] = self.orientation;
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !n.is_finite() || n <= 1e-9 || self.position.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let [px, py, pz] = self.position;
        Some(Isometry3::from_parts(Translation3::new(px, py, pz), UnitQuaternion::from_quaternion(q)))
    }
}

impl Scene {
    /// Reads a MoveIt planning-scene YAML file.
    pub fn load(path: &Path) -> Result<Self, PlanError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io { file: file.clone(), source })?;
        Self::parse(&text, &file)
    }

    /// Parses the text of a planning-scene YAML file; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, PlanError> {
        let err = |message: String| PlanError::Scene { file: file.to_owned(), message };
        let parsed: SceneFile = serde_norway::from_str(text).map_err(|e| err(format!("not a planning scene: {e}")))?;
        let mut scene = Scene::default();
        for (index, object) in parsed.world.map(|w| w.collision_objects).unwrap_or_default().into_iter().enumerate() {
            let name = if object.id.is_empty() {
                format!("collision object {index}")
            } else {
                format!("object {:?}", object.id)
            };
            if !object.meshes.is_empty() || !object.planes.is_empty() {
                return Err(err(format!("{name}: meshes and planes are not supported (box, cylinder, sphere)")));
            }
            if object.primitives.len() != object.primitive_poses.len() {
                return Err(err(format!(
                    "{name}: {} primitives but {} primitive_poses",
                    object.primitives.len(),
                    object.primitive_poses.len()
                )));
            }
            let base = match &object.pose {
                None => Isometry3::identity(),
                Some(p) => p.isometry().ok_or_else(|| {
                    err(format!("{name}: pose: expected a finite position and a non-zero quaternion"))
                })?,
            };
            let several = object.primitives.len() > 1;
            for (k, (prim, pose)) in object.primitives.iter().zip(&object.primitive_poses).enumerate() {
                let id = if several { format!("{}[{k}]", object.id) } else { object.id.clone() };
                let local = pose.isometry().ok_or_else(|| {
                    err(format!("{name}: primitive_poses[{k}]: expected a finite position and a non-zero quaternion"))
                })?;
                let primitive = primitive(prim).map_err(|m| err(format!("{name}: primitives[{k}]: {m}")))?;
                scene.push(id, primitive, &(base * local));
            }
        }
        Ok(scene)
    }

    /// Adds a primitive at `pose` (base frame). A cylinder's axis is the pose's z axis.
    pub fn push(&mut self, id: impl Into<String>, primitive: Primitive, pose: &Isometry3<f64>) {
        let pose = match primitive {
            Primitive::Cylinder(_) => {
                pose * UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
            }
            _ => *pose,
        };
        self.push_parry(id, primitive, to_parry_pose(&pose));
    }

    /// Adds a primitive at `pose` (base frame) as `parry3d` places it: a cylinder's axis is
    /// the pose's y axis.
    pub(crate) fn push_parry(&mut self, id: impl Into<String>, primitive: Primitive, pose: Pose) {
        self.boxes.push(&primitive.shape().compute_aabb(&pose));
        self.placed.push(Placed::new(&primitive, &pose));
        self.obstacles.push(Obstacle { id: id.into(), primitive, pose });
    }

    /// Adds a box of full side lengths `size_m` at `pose`.
    pub fn push_box(&mut self, id: impl Into<String>, size_m: [f64; 3], pose: &Isometry3<f64>) {
        let half = Vector::new(size_m[0] as f32 / 2.0, size_m[1] as f32 / 2.0, size_m[2] as f32 / 2.0);
        self.push(id, Primitive::Box(Cuboid::new(half)), pose);
    }

    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Appends to `out` the obstacles whose bounding box overlaps the box `[lo, hi]` (base
    /// frame, m): the candidates for every ball inside it.
    #[inline(always)]
    pub fn overlapping(&self, lo: [f32; 3], hi: [f32; 3], out: &mut Vec<u32>) {
        self.boxes.overlapping(lo, hi, out);
    }

    /// The clearance of a sphere (centre, radius, base frame) among the `candidates`
    /// obstacles: its distance to the nearest, capped at `cap_m` (obstacles farther than that
    /// are not measured), or the first it penetrates. Touching (clearance 0) is not a
    /// collision. This is the scalar reference, `parry3d`'s point queries one by one, that
    /// [`clearances`](Self::clearances) agrees with.
    pub fn sphere_clearance(
        &self,
        centre: Vector,
        radius_m: f32,
        cap_m: f32,
        candidates: &[u32],
    ) -> Result<f32, usize> {
        let reach = radius_m + cap_m;
        let mut best = cap_m;
        for &i in candidates {
            let i = i as usize;
            if self.boxes.distance2(i, centre) >= reach * reach {
                continue;
            }
            let c = self.exact_clearance(i, centre, radius_m);
            if c < 0.0 {
                return Err(i);
            }
            best = best.min(c);
        }
        Ok(best)
    }

    fn exact_clearance(&self, obstacle: usize, centre: Vector, radius_m: f32) -> f32 {
        let o = &self.obstacles[obstacle];
        o.primitive.distance_to_point(&o.pose, centre) - radius_m
    }

    /// [`sphere_clearance`](Self::sphere_clearance) of many spheres at once, into
    /// `clearances_m` (as long as `spheres`; `scratch` too), with the distances of
    /// [`distance`](super::distance): the same decisions, and clearances at most the
    /// reference's and at most `2 FAST_ERROR_M` below it. A sphere whose fast clearance is
    /// within [`FAST_ERROR_M`] of touching, where rounding could decide, is measured by the
    /// reference; elsewhere the fast clearance less `FAST_ERROR_M` stands for it. The first
    /// penetration found is returned as (sphere, obstacle).
    #[inline(always)]
    pub(crate) fn clearances(
        &self,
        spheres: SphereSoa<'_>,
        cap_m: f32,
        candidates: &[u32],
        scratch: &mut [f32],
        clearances_m: &mut [f32],
    ) -> Result<(), (usize, usize)> {
        let n = spheres.len();
        let (scratch, out) = (&mut scratch[..n], &mut clearances_m[..n]);
        out.fill(cap_m);
        for &o in candidates {
            let o = o as usize;
            self.placed[o].clearances(spheres, scratch);
            for (i, (&fast, best)) in scratch.iter().zip(out.iter_mut()).enumerate() {
                // The reference is within FAST_ERROR_M of `fast`: it cannot lower `best`.
                if fast >= *best + FAST_ERROR_M {
                    continue;
                }
                let c = if fast > FAST_ERROR_M {
                    fast - FAST_ERROR_M
                } else if fast >= -FAST_ERROR_M {
                    let centre = Vector::new(spheres.x[i], spheres.y[i], spheres.z[i]);
                    self.exact_clearance(o, centre, spheres.radius_m[i])
                } else {
                    return Err((i, o));
                };
                if c < 0.0 {
                    return Err((i, o));
                }
                *best = best.min(c);
            }
        }
        Ok(())
    }

    /// All obstacles, as candidates.
    #[cfg(test)]
    fn all(&self) -> Vec<u32> {
        (0..self.obstacles.len() as u32).collect()
    }
}

fn primitive(p: &PrimitiveMsg) -> Result<Primitive, String> {
    let d = &p.dimensions;
    let expect = |n: usize, what: &str| -> Result<(), String> {
        if d.len() != n {
            return Err(format!("a {} needs {n} dimensions ({what}), got {}", p.kind, d.len()));
        }
        if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("{} dimensions must be positive metres, got {d:?}", p.kind));
        }
        Ok(())
    };
    match p.kind.as_str() {
        "box" => {
            expect(3, "x, y, z side lengths")?;
            Ok(Primitive::Box(Cuboid::new(Vector::new(d[0] as f32 / 2.0, d[1] as f32 / 2.0, d[2] as f32 / 2.0))))
        }
        "cylinder" => {
            expect(2, "height, radius")?;
            Ok(Primitive::Cylinder(Cylinder::new(d[0] as f32 / 2.0, d[1] as f32)))
        }
        "sphere" => {
            expect(1, "radius")?;
            Ok(Primitive::Sphere(Ball::new(d[0] as f32)))
        }
        other => Err(format!("unknown primitive type {other:?}: expected box, cylinder or sphere")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(objects: &str) -> Result<Scene, PlanError> {
        Scene::parse(&format!("world:\n  collision_objects:\n{objects}"), "test.yaml")
    }

    #[test]
    fn box_cylinder_sphere_hit_miss_and_touch() {
        let s = scene(
            "    - id: b\n      primitives: [{type: box, dimensions: [0.2, 0.4, 0.6]}]\n      primitive_poses: [{position: [1, 0, 0], orientation: [0, 0, 0, 1]}]\n\
             \x20   - id: c\n      primitives: [{type: cylinder, dimensions: [1.0, 0.1]}]\n      primitive_poses: [{position: [0, 2, 0], orientation: [0, 0, 0, 1]}]\n\
             \x20   - id: s\n      primitives: [{type: sphere, dimensions: [0.3]}]\n      primitive_poses: [{position: [0, 0, 3], orientation: [0, 0, 0, 1]}]\n",
        )
        .unwrap();
        assert_eq!(s.obstacles().len(), 3);
        let all = s.all();
        let hit = |x: f32, y: f32, z: f32, r: f32| {
            s.sphere_clearance(Vector::new(x, y, z), r, 0.0, &all).err().map(|i| s.obstacles[i].id.clone())
        };
        // Box face at x = 0.9: a sphere of 0.1 at x = 0.79 misses, at 0.81 hits.
        assert_eq!(hit(0.79, 0.0, 0.0, 0.1), None);
        assert_eq!(hit(0.81, 0.0, 0.0, 0.1).as_deref(), Some("b"));
        // The cylinder runs along z (MoveIt), half height 0.5, radius 0.1.
        assert_eq!(hit(0.0, 2.0, 0.55, 0.1).as_deref(), Some("c"));
        assert_eq!(hit(0.0, 2.0, 0.61, 0.1), None);
        assert_eq!(hit(0.0, 2.25, 0.0, 0.1), None);
        assert_eq!(hit(0.0, 2.15, 0.0, 0.1).as_deref(), Some("c"));
        assert_eq!(hit(0.0, 0.0, 3.35, 0.1).as_deref(), Some("s"));
        assert_eq!(hit(0.0, 0.0, 3.45, 0.1), None);
    }

    #[test]
    fn object_pose_composes_with_primitive_poses() {
        // Object turned a quarter about z and moved to y = 1: a box long in local x is long in y.
        let s = scene(
            "    - id: b\n      pose: {position: [0, 1, 0], orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}\n\
             \x20     primitives: [{type: box, dimensions: [1.0, 0.1, 0.1]}]\n      primitive_poses: [{position: [0.2, 0, 0], orientation: [0, 0, 0, 1]}]\n",
        )
        .unwrap();
        let all = s.all();
        assert!(s.sphere_clearance(Vector::new(0.0, 1.6, 0.0), 0.01, 0.0, &all).is_err());
        assert!(s.sphere_clearance(Vector::new(0.3, 1.2, 0.0), 0.01, 0.0, &all).is_ok());
        // Clearance: the box's long side runs along y at x = 0 +- 0.05; capped beyond the cap.
        let c = s.sphere_clearance(Vector::new(0.2, 1.2, 0.0), 0.01, 1.0, &all).unwrap();
        assert!((c - 0.14).abs() < 1e-5, "{c}");
        assert_eq!(s.sphere_clearance(Vector::new(0.2, 1.2, 0.0), 0.01, 0.1, &all), Ok(0.1));
        // Candidates: the box spans y in [0.7, 1.3] and x, z in [-0.05, 0.05].
        let mut near = Vec::new();
        s.overlapping([0.0, 1.2, -1.0], [0.3, 1.3, 1.0], &mut near);
        assert_eq!(near, [0]);
        near.clear();
        s.overlapping([0.06, 1.2, -1.0], [0.3, 1.3, 1.0], &mut near);
        assert!(near.is_empty());
    }

    #[test]
    fn bad_scenes_name_the_file_and_the_object() {
        let e = scene("    - id: cone1\n      primitives: [{type: cone, dimensions: [1, 1]}]\n      primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]\n").unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("test.yaml") && m.contains("\"cone1\"") && m.contains("unknown primitive type \"cone\""),
            "{m}"
        );
        let e = scene("    - id: b\n      primitives: [{type: box, dimensions: [1, 1]}]\n      primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]\n").unwrap_err();
        assert!(e.to_string().contains("needs 3 dimensions"), "{e}");
        let e =
            scene("    - id: b\n      primitives: [{type: box, dimensions: [1, 1, 1]}]\n      primitive_poses: []\n")
                .unwrap_err();
        assert!(e.to_string().contains("1 primitives but 0 primitive_poses"), "{e}");
        let e = scene("    - id: b\n      primitives: [{type: box, dimensions: [1, 1, 1]}]\n      primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 0]}]\n").unwrap_err();
        assert!(e.to_string().contains("non-zero quaternion"), "{e}");
        let e = Scene::parse("world: [1, 2", "x.yaml").unwrap_err();
        assert!(e.to_string().starts_with("x.yaml: not a planning scene"), "{e}");
    }

    #[test]
    fn every_benchmark_scene_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/benchmarks/mbm-ur5/problems");
        let mut n = 0;
        for fam in std::fs::read_dir(&dir).expect("datasets/benchmarks/mbm-ur5/problems") {
            let fam = fam.unwrap().path();
            for f in std::fs::read_dir(&fam).unwrap() {
                let f = f.unwrap().path();
                if f.file_name().unwrap().to_string_lossy().starts_with("scene") {
                    let s = Scene::load(&f).unwrap();
                    assert!(!s.obstacles().is_empty(), "{}", f.display());
                    n += 1;
                }
            }
        }
        assert_eq!(n, 700);
    }
}
