//! The solid primitives of a scene (`shape_msgs/SolidPrimitive`'s box, cylinder and sphere),
//! as `parry3d` shapes in the frame of their pose.

use parry3d::math::{Pose, Vector};
use parry3d::query::PointQuery;
use parry3d::shape::{Ball, Cuboid, Cylinder, Shape};

/// A solid primitive of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    Box(Cuboid),
    /// `parry3d` cylinders run along their local y axis; the pose of the obstacle includes the
    /// quarter turn that puts it along MoveIt's z.
    Cylinder(Cylinder),
    Sphere(Ball),
}

impl Primitive {
    pub(crate) fn shape(&self) -> &dyn Shape {
        match self {
            Primitive::Box(s) => s,
            Primitive::Cylinder(s) => s,
            Primitive::Sphere(s) => s,
        }
    }

    pub(crate) fn distance_to_point(&self, pose: &Pose, p: Vector) -> f32 {
        match self {
            Primitive::Box(s) => s.distance_to_point(pose, p, true),
            Primitive::Cylinder(s) => s.distance_to_point(pose, p, true),
            Primitive::Sphere(s) => s.distance_to_point(pose, p, true),
        }
    }
}
