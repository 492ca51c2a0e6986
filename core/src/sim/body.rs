//! The simulated human's body: capsules for the torso, head, arms and legs, placed from where
//! the person stands, which way they face and what they reach for.
//!
//! Cell frame, metres; the floor is the plane `z = 0` of the cell frame.

use nalgebra::{Point3, Vector3};

use crate::safety::Capsule;

/// A person's size.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodySize {
    /// Standing height, m.
    pub height_m: f64,
    /// Shoulder width, m.
    pub width_m: f64,
}

impl Default for BodySize {
    fn default() -> Self {
        Self { height_m: 1.75, width_m: 0.45 }
    }
}

/// Where the body is and what it does with its arms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// The point between the feet, on the floor: x, y in the cell frame, m.
    pub at_m: [f64; 2],
    /// Heading: the direction the person faces, rad from the cell's x axis.
    pub yaw_rad: f64,
    /// Distance walked so far, m: sets the legs' stride phase.
    pub walked_m: f64,
    /// Whether the person is walking (the legs swing) or standing.
    pub walking: bool,
    /// A point both hands reach towards, cell frame; arms hang down when `None`.
    pub reach_m: Option<Point3<f64>>,
}

/// The body's capsules: torso, head, left and right upper and lower arms, left and right legs.
pub const CAPSULES: usize = 8;

impl BodySize {
    /// The body in `posture` as capsules, cell frame. Proportions are those of an average adult
    /// scaled by height (shoulders at 0.82 H, hips at 0.53 H, arm segments 0.17 H and 0.16 H).
    pub fn capsules(&self, posture: &Posture) -> [Capsule; CAPSULES] {
        let h = self.height_m;
        let w = self.width_m;
        let (s, c) = posture.yaw_rad.sin_cos();
        let forward = Vector3::new(c, s, 0.0);
        let left = Vector3::new(-s, c, 0.0);
        let base = Point3::new(posture.at_m[0], posture.at_m[1], 0.0);
        let at = |fwd: f64, side: f64, up: f64| base + forward * fwd + left * side + Vector3::z() * up;

        let torso_r = w / 3.0;
        let arm_r = 0.05 * h / 1.75;
        let leg_r = 0.075 * h / 1.75;
        let torso = Capsule::new(at(0.0, 0.0, 0.53 * h + torso_r * 0.5), at(0.0, 0.0, 0.82 * h - torso_r), torso_r);
        let head_r = 0.065 * h;
        let head = Capsule::sphere(at(0.0, 0.0, h - head_r), head_r);

        let (upper_m, lower_m) = (0.17 * h, 0.16 * h);
        let arm = |side: f64| -> [Capsule; 2] {
            let shoulder = at(0.0, side * (w / 2.0 - arm_r), 0.82 * h);
            let dir =
                posture.reach_m.map(|p| p - shoulder).and_then(|d| d.try_normalize(1e-9)).unwrap_or(-Vector3::z());
            let reach = posture.reach_m.map_or(f64::INFINITY, |p| (p - shoulder).norm());
            let elbow = shoulder + dir * upper_m.min(reach);
            let hand = shoulder + dir * (upper_m + lower_m).min(reach);
            [Capsule::new(shoulder, elbow, arm_r), Capsule::new(elbow, hand, arm_r)]
        };
        let [lu, ll] = arm(1.0);
        let [ru, rl] = arm(-1.0);

        // A stride of 0.7 m: each foot swings 0.2 m ahead and behind while walking.
        let phase = posture.walked_m / 0.7 * std::f64::consts::TAU;
        let swing = if posture.walking { 0.2 * phase.sin() } else { 0.0 };
        let hip_side = w / 2.0 - torso_r * 0.5;
        let leg = |side: f64, swing: f64| {
            Capsule::new(at(0.0, side * hip_side * 0.6, 0.53 * h), at(swing, side * hip_side * 0.6, leg_r), leg_r)
        };
        [torso, head, lu, ll, ru, rl, leg(1.0, swing), leg(-1.0, -swing)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing() -> Posture {
        Posture { at_m: [1.0, 2.0], yaw_rad: 0.3, walked_m: 0.0, walking: false, reach_m: None }
    }

    #[test]
    fn the_body_stands_on_the_floor_up_to_its_height_and_within_its_width() {
        let size = BodySize::default();
        let caps = size.capsules(&standing());
        let top = caps.iter().map(|c| c.a_m.z.max(c.b_m.z) + c.radius_m).fold(f64::MIN, f64::max);
        let bottom = caps.iter().map(|c| c.a_m.z.min(c.b_m.z) - c.radius_m).fold(f64::MAX, f64::min);
        assert!((top - size.height_m).abs() < 1e-9, "top {top}");
        assert!(bottom.abs() < 1e-9, "bottom {bottom}");
        for c in caps {
            for p in [c.a_m, c.b_m] {
                let r = ((p.x - 1.0).powi(2) + (p.y - 2.0).powi(2)).sqrt() + c.radius_m;
                assert!(r <= size.width_m / 2.0 + 1e-9, "{c:?} sticks out: {r}");
            }
        }
    }

    #[test]
    fn hands_reach_a_point_in_range_and_point_at_one_out_of_range() {
        let size = BodySize::default();
        let near = Point3::new(1.4, 2.0, 1.2);
        let caps = size.capsules(&Posture { reach_m: Some(near), ..standing() });
        for hand in [caps[3].b_m, caps[5].b_m] {
            assert!((hand - near).norm() < 1e-9, "{hand} should touch {near}");
        }
        let far = Point3::new(5.0, 2.0, 1.4);
        let caps = size.capsules(&Posture { reach_m: Some(far), ..standing() });
        let shoulder = caps[2].a_m;
        let arm = (caps[3].b_m - shoulder).norm();
        assert!((arm - 0.33 * size.height_m).abs() < 1e-9, "a full arm's length: {arm}");
        assert!((caps[3].b_m - shoulder).normalize().dot(&(far - shoulder).normalize()) > 0.999);
    }
}
