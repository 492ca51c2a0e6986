//! Seeded random geometry shared by the planner's tests.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::RngExt;

/// A rotation of Euler angles (roll, pitch, yaw) each uniform in +-3 rad.
pub(crate) fn rotation(rng: &mut rand_chacha::ChaCha8Rng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
    )
}

/// A pose (base frame, m) at x and y uniform in +-`half_width_m`, z uniform in `z_m`, turned by
/// [`rotation`].
pub(crate) fn pose(rng: &mut rand_chacha::ChaCha8Rng, half_width_m: f64, z_m: std::ops::Range<f64>) -> Isometry3<f64> {
    let w = half_width_m;
    let at = Translation3::new(rng.random_range(-w..w), rng.random_range(-w..w), rng.random_range(z_m));
    Isometry3::from_parts(at, rotation(rng))
}
